"""The balance-aware QP's constraint rows: the offline problem's families, linearised once around the offline plan.

The offline NLP (:class:`~swingopt.stages.offline.problem.SwingProblem`) is rebuilt around the plan: its spline
(n_ctrl, degree, t_f of ``/offline/spline``), Eq. 10's elimination ``P = P_part + N Z`` through the plan's own
theta(0) and theta(t_f), and the families of ``offline.*`` (:func:`~swingopt.stages.offline.problem.build_problem`)
with the online margins :data:`ONLINE_MARGINS`, on a grid of :data:`GRID_RATE_HZ` (the collision family's refined to
:data:`FAST_GRID_RATE_HZ` around t_h, where the racket is fastest). At x_0 = [vec(Z_0), t_h] (the
offline plan) each per-sample family's :meth:`~swingopt.stages.offline.families.base.Family.rows` gives its values
c_0 and exact Jacobian, of which the columns of the changed DoF are kept, so that for a plan Z = Z_0 + D

    c(Z) ~= c_0 + J vec(D)                                    (first order; :meth:`SampleRows.predict`)

with vec over (changed DoF, free coefficient) (:class:`SampleRows`, sorted by time). The soles (Eq. 11), ZMP
(Eq. 14), collision (Eq. 13), floor (the racket above the floor, always on here: :data:`ONLINE_MARGINS`), contact wrench
and torque / friction rows are the families' own; a family whose rows do not depend on the changed DoF (the soles, when
neither the root nor a leg changes) contributes none.

Joint limits (Eq. 12, :class:`LimitRows`): the offline optimum has control points exactly on their position and
velocity limits around t_h (on the paper_cwc swing CHEST_JOINT0..2 and RARM_JOINT0 points 7-8 at their upper position
limits, 30 velocity points at +-limit), so the plain hull rows of ``joint_position`` / ``joint_velocity`` leave the
modification no room in those directions although the curve itself is away from the limits. The rows here are the
Bernstein coefficients of every piece (:func:`~swingopt.robots.spline_hull.bernstein_rows`, :data:`LIMIT_SUBDIVISIONS`
sub-pieces): the same for-all-t guarantee, a superset of the plain hull's feasible set, and linear (exact). They are
the same functionals for every DoF, so they are kept as one (R, n_free) matrix and per-DoF bounds.

An update at t_c in knot interval s_c uses the per-sample rows after t_c and the limit rows of pieces >= s_c (the past
is not planned any more; C^2 continuity at t_c leaves the rows at t_c themselves unchanged).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from swingopt.robots.loader import SwingModel
from swingopt.robots.spline_hull import bernstein_rows
from swingopt.robots.support import SolePose
from swingopt.stages.offline.families.base import EQUALITY, LINEAR, Family
from swingopt.stages.offline.problem import SwingProblem, build_problem
from swingopt.stages.online.plan import SwingPlan

ONLINE_MARGINS = {"zmp_margin_m": 0.01, "collision_margin_m": 0.02, "floor_clearance_m": 0.01}
"""``offline.*`` margins the online rows use instead of the plan's: epsilon_b of Eq. 14 [m], epsilon_c of Eq. 13 [m] and
epsilon_f of the floor rows (:mod:`~swingopt.stages.offline.families.floor`, the boxes of ``offline.floor_links``, on
whatever the plan had: without them paper_cwc's -z sweep put the racket head on the floor at 0.28 m/s,
``non_sole_contact``; with 3 cm that case missed by 2.8 cm, with 1 cm it hits, and -z reaches 0.28 m/s).
The offline optimum sits on its own margins (the ZMP 2 cm from edge 0 from 2.45 s on: the final pose's COM; collision
pairs at 3 cm), so the offline values would forbid every change that moves those rows. Half the ZMP margin stays for
the tracking error in PyBullet; 2 cm of the collision margin for that and the first-order model's error (the box
distances' soft minimum bends sharply: at 1 cm, RACKET-LARM_LINK4 ended 0.8 cm deeper than its linearisation, a
contact in PyBullet at +z 0.16 m/s)."""
EXTRA_COLLISION_PAIRS = (("RACKET", "CHEST_LINK1"),)
"""Eq. 13 pairs beside ``offline.extra_collision_pairs`` and robot.yaml's: the racket met CHEST_LINK1 in PyBullet at
+z 0.30 m/s (a pair the offline swing never comes near)."""
GRID_RATE_HZ = 20.0
"""Rate of the per-sample rows' grid over [0, t_f] [Hz]: the offline NLP's (at 40 Hz: the same planned outcomes on
paper_cwc, the QP part's p99 3.6 times longer)."""
FAST_FAMILIES = ("collision", "floor")
"""Families whose grid is refined around t_h (:data:`FAST_WINDOW_S`, :data:`FAST_GRID_RATE_HZ`)."""
FAST_WINDOW_S = (-0.1, 0.4)
"""The window around t_h [s] where the racket moves fastest (up to 16 m/s): on the 20 Hz grid alone the modified swing
of +z 0.30 m/s passed RACKET through LARM_LINK4 at 1.462 s, between two grid times that both kept 3 cm."""
FAST_GRID_RATE_HZ = 250.0
"""Rate of the refined times in the window [Hz]."""
LIMIT_SUBDIVISIONS = 2
"""Sub-pieces per knot interval of the Bernstein limit rows."""


DT = torch.float64


@dataclass(frozen=True, eq=False)
class SampleRows:
    """The per-sample families' rows, ``value >= 0`` holds, sorted by time, linearised at the plan Z_0 + ``at``.

    Attributes:
        values: (R,) the rows' values at the linearisation point [each family's unit].
        jacobian: (R, n_cols * n_free) d c / d vec(Z) over (changed DoF, free coefficient) there.
        times: (R,) grid time [s], increasing.
        family: (R,) the family's name.
        labels: (R,) ``family: label @ time``.
        at: (n_cols * n_free,) vec(Z - Z_0) of the linearisation point (0: the offline plan).
    """

    values: np.ndarray
    jacobian: np.ndarray
    times: np.ndarray
    family: np.ndarray
    labels: np.ndarray
    at: np.ndarray

    def first_after(self, t: float) -> int:
        """Index of the first row after time ``t`` [s] (the rows from there on are a view, not a copy)."""
        return int(np.searchsorted(self.times, t, side="right"))

    def predict(self, d: np.ndarray, first: int = 0) -> np.ndarray:
        """c + J (d - at) of the rows from ``first`` on, at Z_0 + d."""
        return self.values[first:] + self.jacobian[first:] @ (d - self.at)


@dataclass(frozen=True, eq=False)
class LimitRows:
    """Bounds lower_j <= matrix @ p_j <= upper_j on the Bernstein coefficients of every changed DoF j.

    Attributes:
        name: ``joint_position`` or ``joint_velocity``.
        matrix: (R, n_ctrl) the Bernstein coefficients of one DoF's curve (or velocity) from its control points.
        zmatrix: (R, n_free) the same on its free coefficients: matrix @ N.
        interval: (R,) the knot interval of each coefficient.
        times: (R,) where each coefficient sits [s] (for labels).
        lower, upper: (n_cols, R) the limits [rad, rad/s plan time].
        beta0: (n_cols, R) the coefficients of the offline plan.
        dof_names: (n_cols,) the changed DoF.
    """

    name: str
    matrix: np.ndarray
    zmatrix: np.ndarray
    interval: np.ndarray
    times: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    beta0: np.ndarray
    dof_names: tuple[str, ...]

    def values(self, beta: np.ndarray, pieces: np.ndarray) -> np.ndarray:
        """(2, n_cols, r) the upper and lower rows, upper - beta and beta - lower, of the coefficients ``pieces`` (r,)
        with values beta (n_cols, r)."""
        return np.stack([self.upper[:, pieces] - beta, beta - self.lower[:, pieces]])

    def predict(self, d: np.ndarray, pieces: np.ndarray) -> np.ndarray:
        """(2, n_cols, r) the rows of the coefficients ``pieces`` (r,) at Z_0 + d (exact: the rows are linear)."""
        return self.values(self.beta0[:, pieces] + d.reshape(len(self.dof_names), -1) @ self.zmatrix[pieces].T, pieces)

    def exact(self, ctrl: np.ndarray, columns: np.ndarray) -> np.ndarray:
        """(2, n_cols, R) the rows of the plan ``ctrl`` (n_ctrl, K) from its control points directly."""
        return self.values((self.matrix @ np.asarray(ctrl)[:, columns]).T, np.arange(len(self.interval)))

    def label(self, side: int, column: int, piece: int) -> str:
        """What the row (upper 0 / lower 1, DoF position, coefficient) bounds."""
        return (f"{self.name}: {self.dof_names[column]} piece {self.interval[piece]} {('upper', 'lower')[side]} "
                f"@ {self.times[piece]:.3f} s")


def plan_problem(plan: SwingPlan, sm: SwingModel, soles: dict[str, SolePose], off: Any) -> SwingProblem:
    """The offline NLP around ``plan``: its spline's settings, its own end poses, the online margins, the row grid.

    Args:
        plan: the offline plan.
        sm: the swing model.
        soles: the plan's fixed soles.
        off: the ``offline`` config group (the families' settings; :data:`ONLINE_MARGINS` replace its margins,
            :data:`EXTRA_COLLISION_PAIRS` and the plan's own joined pairs, :attr:`SwingPlan.collision_pairs`, join its
            pairs; no pool: the online rows are those pairs', ``collision_scope: listed``).
    """
    msg = plan.message
    pairs = [list(p) for p in off.extra_collision_pairs] + [list(p) for p in EXTRA_COLLISION_PAIRS]
    pairs += [list(p) for p in plan.collision_pairs if list(p) not in pairs and list(p)[::-1] not in pairs]
    settings = {"n_ctrl": msg.n_ctrl, "degree": msg.degree, "duration_s": msg.duration_s, "extra_collision_pairs": pairs,
                "collision_scope": "listed", **ONLINE_MARGINS}
    online_off = dataclasses.replace(off, **settings)
    ctrl = torch.as_tensor(np.array(plan.ctrl))
    ends = torch.tensor([0.0, plan.hit_time, plan.spline.duration], dtype=DT)
    key_poses = plan.spline.evaluate(ctrl, ends).numpy()  # theta(0), theta(t_h), theta(t_f): Eq. 10 through the plan itself
    problem = build_problem(sm, key_poses, soles, online_off)
    problem.set_grid(plan.spline.sample_times(GRID_RATE_HZ))
    lo, hi = (min(max(plan.hit_time + w, 0.0), plan.spline.duration) for w in FAST_WINDOW_S)
    fast = np.arange(lo, hi, 1.0 / FAST_GRID_RATE_HZ)
    grid = problem.grid.numpy()
    fast = fast[np.abs(fast[:, None] - grid[None, :]).min(1) > 1e-9]  # not the grid's own times again (duplicate rows)
    for fam in problem.families:
        if fam.name in FAST_FAMILIES:
            problem.refine_grid(fast, family=fam.name)
    return problem


class LinearisedRows:
    """The rows around the offline plan and their first-order model.

    Args:
        plan: the offline plan.
        sm: the swing model.
        soles: the plan's fixed soles.
        off: the ``offline`` config group.
        columns: the DoF columns the method changes.

    Attributes:
        problem: the NLP around the plan (:func:`plan_problem`).
        x0: [vec(Z_0), t_h] of the plan.
        null: (n_ctrl, n_free) N of P = P_part + N Z.
        columns: (n_cols,) the changed DoF.
        samples: the per-sample families' rows.
        limits: the position and velocity limit rows.
    """

    def __init__(self, plan: SwingPlan, sm: SwingModel, soles: dict[str, SolePose], off: Any, columns: list[int]) -> None:
        self.plan = plan
        self.problem = plan_problem(plan, sm, soles, off)
        p = self.problem
        self.x0 = p.pack(torch.as_tensor(np.array(plan.ctrl)), plan.hit_time)
        self._z0 = self.x0[: p.nz].reshape(p.elim.n_free, p.K)
        self.null = p.elim.null.numpy()
        self.columns = np.asarray(columns, int)
        self.n_free = p.elim.n_free
        self._index = (np.arange(self.n_free)[None, :] * p.K + self.columns[:, None]).reshape(-1)  # (column, free)
        self._kept: list[tuple[Family, np.ndarray]] = []  # (family, rows kept), the per-sample families
        self.samples = self._sample_rows(self.x0)
        self.limits = tuple(self._limit_rows(sm, name, derivative) for name, derivative in (("joint_position", 0), ("joint_velocity", 1)))

    @property
    def n_vars(self) -> int:
        """Entries of vec(Z) over the changed columns."""
        return len(self._index)

    @property
    def n_ids(self) -> int:
        """Rows of every update time together (the range of :attr:`CandidateRows.ids`)."""
        return len(self.samples.values) + sum(2 * len(self.columns) * len(lim.interval) for lim in self.limits)

    def _sample_rows(self, x: np.ndarray) -> SampleRows:
        """The per-sample families' rows at x = [vec(Z_0), t_h]: the rows that move with the changed DoF, by time."""
        parts = []
        for fam in self.problem.families:
            if fam.kind in (EQUALITY, LINEAR) or not fam.active:
                continue  # the hitting pose is the task's; the limits are the Bernstein rows
            ev = fam.rows(x)
            jac = ev.jac[:, self._index]
            keep = np.abs(jac).max(1) > 0.0
            self._kept.append((fam, keep))
            labels = np.array([f"{fam.name}: {lab} @ {t:.3f} s" for lab, t in zip(ev.labels, ev.times)], dtype=object)
            parts.append((ev.values[keep], jac[keep], ev.times[keep], np.full(int(keep.sum()), fam.name, dtype=object), labels[keep]))
        values, jac, times, family, labels = (np.concatenate([p[i] for p in parts]) for i in range(5))
        self._order = np.argsort(times, kind="stable")
        o = self._order
        return SampleRows(values[o], np.ascontiguousarray(jac[o]), times[o], family[o], labels[o], np.zeros(self.n_vars))

    def linearise(self, ctrl: np.ndarray) -> SampleRows:
        """The same per-sample rows linearised at the plan ``ctrl`` (n_ctrl, K) that meets Eq. 10's ends (~0.2 s)."""
        x = self.problem.pack(torch.as_tensor(np.asarray(ctrl), dtype=DT), self.plan.hit_time)
        values, jacs = [], []
        for fam, keep in self._kept:
            ev = fam.rows(x)
            values.append(ev.values[keep])
            jacs.append(ev.jac[keep][:, self._index])
        o, base = self._order, self.samples
        return SampleRows(np.concatenate(values)[o], np.ascontiguousarray(np.concatenate(jacs)[o]), base.times, base.family,
                          base.labels, self.coordinates(ctrl))

    def _limit_rows(self, sm: SwingModel, name: str, derivative: int) -> LimitRows:
        km, sp = sm.kinematics, self.plan.spline
        rows = bernstein_rows(sp, derivative, LIMIT_SUBDIVISIONS)
        joints = self.columns - 6
        if derivative == 0:
            lower, upper = np.asarray(km.limits.lower, float)[joints], np.asarray(km.limits.upper, float)[joints]
        else:  # plan time: the model's limits over validate.time_scale
            upper = np.asarray(km.limits.velocity, float)[joints] / self.plan.time_scale
            lower = -upper
        beta = (rows.matrix @ np.array(self.plan.ctrl)[:, self.columns]).T  # (n_cols, R)
        shape = beta.shape
        return LimitRows(name, rows.matrix, rows.matrix @ self.null, rows.interval, rows.times, np.broadcast_to(lower[:, None], shape),
                         np.broadcast_to(upper[:, None], shape), beta, tuple(km.dof_names[c] for c in self.columns))

    # ------------------------------------------------------------------ the model
    def coordinates(self, ctrl: np.ndarray) -> np.ndarray:
        """vec(Z - Z_0) over the changed columns of a plan ``ctrl`` (n_ctrl, K) that meets Eq. 10's ends."""
        z = self.problem.elim.coordinates(torch.as_tensor(np.asarray(ctrl), dtype=DT)).numpy()
        return (z - self._z0)[:, self.columns].T.reshape(-1)

    def exact_samples(self, ctrl: np.ndarray) -> np.ndarray:
        """(R,) the per-sample families' own values (:meth:`~swingopt.stages.offline.families.base.Family.values`) at the
        plan ``ctrl`` (n_ctrl, K) that meets Eq. 10's ends, in the order of :attr:`samples`."""
        x = self.problem.pack(torch.as_tensor(np.asarray(ctrl), dtype=DT), self.plan.hit_time)
        return np.concatenate([fam.values(x)[keep] for fam, keep in self._kept])[self._order]


class CandidateRows:
    """The rows one update at t_c may use, as one flat vector: the per-sample rows after t_c, then for each
    :class:`LimitRows` the upper and lower rows of every changed DoF on the pieces from t_c's knot interval on.

    Args:
        rows: the linearised rows.
        current_time: t_c [s, plan time].
        kernel: (n_free, f) the reduced coordinates' basis K(t_c) of one DoF.

    Attributes:
        ids: (R',) each row's id among every row of every update time (the working set carries ids over updates).
        family: (R',) each row's family.
        size: R'.
    """

    def __init__(self, rows: LinearisedRows, current_time: float, kernel: np.ndarray) -> None:
        self.rows, self.kernel = rows, kernel
        self.first = rows.samples.first_after(current_time)
        s_c = min(max(int(np.floor(current_time / rows.plan.spline.spacing)), 0), rows.plan.spline.n_intervals - 1)
        n_cols = len(rows.columns)
        self.pieces = [np.flatnonzero(lim.interval >= s_c) for lim in rows.limits]
        self.reduced_limits = [lim.zmatrix[p] @ kernel for lim, p in zip(rows.limits, self.pieces)]  # (r, f) per family
        ids = [np.arange(self.first, len(rows.samples.values))]
        offset = len(rows.samples.values)
        for lim, p in zip(rows.limits, self.pieces):
            full = len(lim.interval)
            grid = np.arange(2)[:, None, None] * n_cols * full + np.arange(n_cols)[None, :, None] * full + p[None, None, :]
            ids.append(offset + grid.reshape(-1))
            offset += 2 * n_cols * full
        self.ids = np.concatenate(ids)
        self.family = np.concatenate([rows.samples.family[self.first:]] + [np.full(2 * n_cols * len(p), lim.name, dtype=object)
                                                                             for lim, p in zip(rows.limits, self.pieces)])
        self.size = len(self.ids)
        self._n_samples = len(rows.samples.values) - self.first
        self._reduced: list[tuple[SampleRows, np.ndarray]] = []  # the last two linearisations' J K

    @property
    def n_samples(self) -> int:
        """R'_s: the per-sample rows after t_c (the first entries of every candidate vector)."""
        return self._n_samples

    def reduced(self, samples: SampleRows) -> np.ndarray:
        """(R'_s, n_cols f) the per-sample rows after t_c in the reduced coordinates: J K (per DoF), so that a step y
        changes them by ``reduced(samples) @ y``. Computed once per linearisation ``samples`` and kept for the last two
        (the one in use and a pending one: :meth:`~swingopt.stages.online.balance.BalanceModifier.prepare` and the
        background job compute it before an update needs it)."""
        for held, matrix in self._reduced:
            if held is samples:
                return matrix
        n_cols, (n_free, f) = len(self.rows.columns), self.kernel.shape
        jac = samples.jacobian[self.first:].reshape(self._n_samples, n_cols, n_free) @ self.kernel
        matrix = np.ascontiguousarray(jac.reshape(self._n_samples, n_cols * f))  # (0 rows: no per-sample family)
        self._reduced = [*self._reduced[-1:], (samples, matrix)]
        return matrix

    def values(self, d: np.ndarray, samples: SampleRows, sample_values: np.ndarray | None = None) -> np.ndarray:
        """(R',) every candidate row's first-order value at Z_0 + d, the per-sample rows from their linearisation
        ``samples`` (the rows' own, or one at a more recent plan), or taken from ``sample_values`` (R,) when given
        (``samples.predict(d)``, kept current by the caller)."""
        parts = [samples.predict(d, self.first) if sample_values is None else sample_values[self.first:]]
        parts += [lim.predict(d, p).reshape(-1) for lim, p in zip(self.rows.limits, self.pieces)]
        return np.concatenate(parts)

    def change(self, y: np.ndarray, samples: SampleRows) -> np.ndarray:
        """(R',) the change of every candidate row for a step of the reduced coordinates ``y`` (n_cols f) (linear)."""
        out = np.empty(self.size)
        n = self._n_samples
        np.matmul(self.reduced(samples), y, out=out[:n])
        ys = y.reshape(len(self.rows.columns), -1)
        for red in self.reduced_limits:
            k = ys.shape[0] * red.shape[0]
            c = out[n + k:n + 2 * k].reshape(ys.shape[0], -1)
            np.matmul(ys, red.T, out=c)  # the lower rows: + the coefficients' change
            np.negative(c, out=out[n:n + k].reshape(c.shape))  # the upper rows: - it
            n += 2 * k
        return out

    def matrix(self, selected: np.ndarray, samples: SampleRows) -> np.ndarray:
        """The rows ``selected`` (sorted indices into the candidates) in the reduced coordinates y (n_cols f), dense
        (len(selected), n_cols f): row a of a candidate is its change a y for the step y (the limit rows: f entries
        each)."""
        n_cols, f = len(self.rows.columns), self.kernel.shape[1]
        sel = np.asarray(selected, int)
        out = np.zeros((len(sel), n_cols * f))
        dense = sel < self._n_samples
        n_dense = int(dense.sum())
        if n_dense:
            out[dense] = self.reduced(samples)[sel[dense]]
        start = self._n_samples
        for red, p in zip(self.reduced_limits, self.pieces):
            stop = start + 2 * n_cols * len(p)
            at = np.flatnonzero((sel >= start) & (sel < stop))
            if not len(at):
                start = stop
                continue
            side, rest = np.divmod(sel[at] - start, n_cols * len(p))
            col, piece = np.divmod(rest, len(p))
            block = out[at].reshape(len(at), n_cols, f)
            block[np.arange(len(at)), col] = np.where(side == 0, -1.0, 1.0)[:, None] * red[piece]
            out[at] = block.reshape(len(at), -1)
            start = stop
        return out

    def labels(self, selected: np.ndarray) -> list[str]:
        """What each of the rows ``selected`` bounds."""
        n_cols = len(self.rows.columns)
        out = []
        for i in np.asarray(selected, int):
            if i < self._n_samples:
                out.append(str(self.rows.samples.labels[self.first + i]))
                continue
            j = i - self._n_samples
            for lim, p in zip(self.rows.limits, self.pieces):
                if j < 2 * n_cols * len(p):
                    side, rest = divmod(j, n_cols * len(p))
                    col, piece = divmod(rest, len(p))
                    out.append(lim.label(side, col, int(p[piece])))
                    break
                j -= 2 * n_cols * len(p)
        return out
