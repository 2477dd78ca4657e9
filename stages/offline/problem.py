"""The offline swing NLP of Sec. III: Eq. 9 subject to Eqs. 10-15, with exact torch derivatives.

Decision variables (Eq. 1): the control points P (m, K) of all K = 6 + n_joints DoF
(root first, see :mod:`swingopt.robots.model`) and the hitting time t_h. Eq. 10's
start and end conditions are eliminated (:mod:`.boundary`): the optimiser sees
``x = [vec(Z), t_h]`` with ``P = P_part + N Z``.

The constraints are families (:mod:`.families`, one object each; ``c(x) >= 0`` for
inequalities, ``c(x) = 0`` for equalities), built from the ``offline`` config:

==================  ============================================================  ==========  ==============================
family              meaning                                                       paper       code
==================  ============================================================  ==========  ==============================
``joint_position``  lower <= p_{j,i} <= upper (convex hull, holds for all t)      Eq. 12      ``families/limits.py``
``joint_velocity``  |q_{j,i}| <= velocity limit, q = Eq. 8 difference points      Eq. 12      ``families/limits.py``
``hit_pose``        theta(t_h) = theta_h for all K DoF (equality)                 Eq. 10      ``families/hit_pose.py``
``sole``            each sole's position and rotation within a band of its        Eq. 11      ``families/sole.py``
                    fixed pose at every grid time
``zmp``             ZMP (full dynamics): min over the support polygon's edges     Eqs. 14-15  ``families/zmp.py``
                    of its inward distance >= epsilon_b (one row per edge)
``collision``       pair distance (boxes or capsules) >= epsilon_c                Eq. 13      ``families/collision.py``
``torque``          fraction x peak torque - |tau_j| >= 0                         beyond      ``families/contact.py``
``friction``        mu f_z - |f_xy| >= 0 per sole                                 beyond      ``families/contact.py``
``yaw_moment``      mu f_z rho - |n_z| >= 0 per sole                              beyond      ``families/contact.py``
``contact_wrench``  ground wrench inside both soles' contact wrench cone          beyond      ``families/contact.py``
==================  ============================================================  ==========  ==============================

The objective (Eq. 9) is :meth:`SwingProblem.objective`; the B-spline (Eqs. 4-8) is
:class:`~swingopt.robots.bspline.UniformBSpline`.

Per-sample families depend on the state (q, q', q'') at one grid time only, so their
Jacobians come from one backward pass per output row over the whole grid (the
gradient of the sum of a row over the grid is the stack of per-sample gradients),
chained through the constant basis matrices: d c(t) / d Z = sum_o dc/dq^(o)(t) B_o(t) N.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, fields
from typing import TypeVar

import numpy as np
import torch

from swingopt.robots.assembly import SWEET_SPOT_FRAME
from swingopt.robots.bspline import UniformBSpline
from swingopt.robots.dynamics import RigidBodyTree
from swingopt.robots.loader import SwingModel
from swingopt.robots.support import SolePose, SupportPolygon
from swingopt.stages.offline.boundary import BoundaryElimination, eliminate_boundary
from swingopt.stages.offline.families import build_families
from swingopt.stages.offline.families.base import EQUALITY, LINEAR, BuildContext, DenseSwing, Family, FamilyEval

DT = torch.float64
F = TypeVar("F", bound=Family)


@dataclass(frozen=True)
class ProblemSettings:
    """The NLP's own settings: a mirror of ``offline`` config keys (same names, no defaults; :meth:`of`).

    Attributes:
        n_ctrl: m, control points per DoF.
        degree: n, spline degree.
        duration_s: t_f [s].
        weight: w of Eq. 9.
        grid_rate_hz: rate of the constraint grid of the per-sample families [Hz].
        hit_time_bounds_s: allowed range of t_h [s].
    """

    n_ctrl: int
    degree: int
    duration_s: float
    weight: float
    grid_rate_hz: float
    hit_time_bounds_s: tuple[float, float]

    @classmethod
    def of(cls, off) -> ProblemSettings:
        """The settings of the ``offline`` config group ``off``."""
        values = {f.name: getattr(off, f.name) for f in fields(cls)}
        return cls(**{**values, "hit_time_bounds_s": tuple(values["hit_time_bounds_s"])})


class SwingProblem:
    """Variables, grids, objective and the families' rows of one swing.

    Args:
        sm: the swing model.
        key_poses: (3, K) theta_0, theta_h, theta_f.
        settings: problem settings.

    The families are added by :meth:`add_families` (:func:`build_problem`).
    """

    def __init__(self, sm: SwingModel, key_poses: np.ndarray, settings: ProblemSettings) -> None:
        self.sm, self.km, self.settings = sm, sm.kinematics, settings
        self.key_poses = np.asarray(key_poses, float)
        self.K = self.km.n_dof
        self.spline = UniformBSpline(settings.n_ctrl, settings.degree, settings.duration_s)
        self.elim: BoundaryElimination = eliminate_boundary(self.spline, self.key_poses[0], self.key_poses[2])
        self.nz = self.elim.n_free * self.K
        self.n_x = self.nz + 1
        self.families: list[Family] = []
        self.from_start = False
        """True while a solve from the start swing runs (the band schedule, a restart): no solve of this problem
        converged near its point, so the families with ``screen_from_start`` False hold every row."""
        self.tree: RigidBodyTree | None = None  # full dynamics (:func:`build_problem`)
        self._dense_seen: tuple[np.ndarray, float, DenseSwing] | None = None
        n_grid = int(np.ceil(settings.duration_s * settings.grid_rate_hz)) + 1
        self.set_grid(torch.linspace(0.0, settings.duration_s, n_grid, dtype=DT))
        self.jerk_gram = self.spline.jerk_gram()

    def add_families(self, families: list[Family]) -> None:
        """Add constraint families (in NLP and verification order)."""
        self.families += families

    def family_of(self, cls: type[F]) -> F | None:
        """The family of class ``cls`` with rows in the NLP, or None."""
        return next((f for f in self.families if isinstance(f, cls) and f.in_nlp), None)

    # ------------------------------------------------------------------ grids
    def set_grid(self, times: torch.Tensor) -> None:
        """Use ``times`` (T,) [s] as the grid of every per-sample family; drops refinements."""
        self.grid = torch.unique(torch.as_tensor(times, dtype=DT))  # sorted
        self.basis_n = [self.spline.basis(self.grid, o) @ self.elim.null for o in range(3)]  # (T, m-6) each
        self.basis_part = [self.spline.basis(self.grid, o) @ self.elim.particular for o in range(3)]  # (T, K)
        self.refined: dict[str, torch.Tensor] = {}  # family -> times added by the exchange loop
        self._family_grids: dict[str, tuple] = {}

    def refine_grid(self, times, family: str | None = None) -> int:
        """Add ``times`` [s] to the grid of one family (or of all, ``family=None``): the exchange step of a
        semi-infinite program. Returns how many times were new."""
        new = torch.as_tensor(np.asarray(times, float), dtype=DT).reshape(-1)
        if family is None:
            before = len(self.grid)
            refined = self.refined
            self.set_grid(torch.cat([self.grid, new]))
            self.refined = refined
            return len(self.grid) - before
        before = len(self.family_grid(family)[0])
        self.refined[family] = torch.cat([self.refined.get(family, torch.zeros(0, dtype=DT)), new])
        self._family_grids.pop(family, None)
        return len(self.family_grid(family)[0]) - before

    def family_grid(self, family: str | None) -> tuple[torch.Tensor, list[torch.Tensor], list[torch.Tensor]]:
        """Times (T,) of one family's grid (the shared grid plus its refinements) and the basis
        matrices on it: null-space part (T, m-6) and particular part (T, K) for orders 0..2."""
        if family is None or family not in self.refined:
            return self.grid, self.basis_n, self.basis_part
        if family not in self._family_grids:
            t = torch.unique(torch.cat([self.grid, self.refined[family]]))
            self._family_grids[family] = (t, [self.spline.basis(t, o) @ self.elim.null for o in range(3)],
                                          [self.spline.basis(t, o) @ self.elim.particular for o in range(3)])
        return self._family_grids[family]

    def grid_size(self) -> int:
        """Number of distinct times over every family's grid."""
        return len(torch.unique(torch.cat([self.grid, *self.refined.values()])))

    def grid_state(self, z: torch.Tensor, family: str | None = None) -> list[torch.Tensor]:
        """q, q', q'' on the grid of ``family`` (None: the shared grid), each (T, K)."""
        _, bn, bp = self.family_grid(family)
        return [bp[o] + bn[o] @ z for o in range(3)]

    # ------------------------------------------------------------------ variables
    def unpack(self, x) -> tuple[torch.Tensor, torch.Tensor]:
        """Z (m-6, K) and t_h (scalar tensor) from x (n_x,)."""
        x = torch.as_tensor(x, dtype=DT)
        return x[: self.nz].reshape(self.elim.n_free, self.K), x[self.nz]

    def control_points(self, x) -> torch.Tensor:
        """P (m, K) of x."""
        z, _ = self.unpack(x)
        return self.elim.control_points(z)

    def pack(self, p: torch.Tensor, t_h: float) -> np.ndarray:
        """x of control points P (m, K) that meet Eq. 10's ends and a hitting time [s]."""
        return np.r_[self.elim.coordinates(torch.as_tensor(p, dtype=DT)).reshape(-1).numpy(), t_h]

    def dense_swing(self, x, rate_hz: float) -> DenseSwing:
        """The swing of x sampled at ``rate_hz`` [Hz] over [0, t_f], and theta(t_h).

        The same object for the same x and rate as the last call: the families cache their dense values per swing, so
        the final verification reads the last exchange round's check instead of redoing it."""
        key = torch.as_tensor(x, dtype=DT).detach().numpy().copy()
        seen = self._dense_seen
        if seen is not None and seen[1] == rate_hz and np.array_equal(seen[0], key):
            return seen[2]
        p = self.control_points(x)
        t = self.spline.sample_times(rate_hz)
        _, t_h = self.unpack(x)
        q_hit = self.spline.basis(t_h.reshape(1), 0)[0] @ p
        swing = DenseSwing(t, *(self.spline.evaluate(p, t, o) for o in range(3)), float(t_h), q_hit)
        self._dense_seen = (key, float(rate_hz), swing)
        return swing

    # ------------------------------------------------------------------ objective (Eq. 9)
    def racket_normal_speed(self, p: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        """n^T J(theta(t)) theta'(t) [m/s] at times t (T,)."""
        q = self.spline.evaluate(p, t.reshape(-1))
        qd = self.spline.evaluate(p, t.reshape(-1), 1)
        poses = self.km.link_poses(q, self.km.jacobian_frames([SWEET_SPOT_FRAME]))
        jac = self.km.jacobian(q, SWEET_SPOT_FRAME, poses=poses)
        n = poses[SWEET_SPOT_FRAME][:, :3, 2]
        return torch.einsum("bi,bij,bj->b", n, jac[:, :3], qd)

    def speed_at_hit(self, x) -> float:
        """The racket normal speed at t_h [m/s] of x."""
        z, t_h = self.unpack(x)
        with torch.no_grad():
            return float(self.racket_normal_speed(self.elim.control_points(z), t_h.reshape(1))[0])

    def _objective(self, x: torch.Tensor) -> torch.Tensor:
        z, t_h = self.unpack(x)
        p = self.elim.control_points(z)
        speed = self.racket_normal_speed(p, t_h.reshape(1))[0]
        jerk = torch.einsum("ik,ij,jk->", p, self.jerk_gram, p)
        return -self.settings.weight * speed + (1 - self.settings.weight) * jerk

    def objective(self, x) -> tuple[float, np.ndarray]:
        """f(x) of Eq. 9 and its gradient."""
        xt = torch.tensor(np.asarray(x, float), dtype=DT, requires_grad=True)
        f = self._objective(xt)
        (g,) = torch.autograd.grad(f, xt)
        return float(f.detach()), g.numpy()

    def objective_value(self, x) -> float:
        """f(x) of Eq. 9 without its gradient."""
        with torch.no_grad():
            return float(self._objective(torch.as_tensor(np.asarray(x, float), dtype=DT)))

    # ------------------------------------------------------------------ the families' rows
    def _nlp_families(self, kind: str | None = None) -> list[Family]:
        return [f for f in self.families if f.active and (f.kind == kind if kind else f.kind != EQUALITY)]

    def equalities(self, x) -> FamilyEval:
        """The equality rows (Eq. 10 at t_h) and their Jacobian."""
        (fam,) = self._nlp_families(EQUALITY)
        return fam.rows(x)

    def linear(self, x) -> list[FamilyEval]:
        """The linear inequality families (Eq. 12) at x."""
        return [f.rows(x) for f in self._nlp_families(LINEAR)]

    def inequalities(self, x, needed: dict[str, np.ndarray] | None = None) -> list[FamilyEval]:
        """Every inequality family with rows in the NLP, at x (linear ones first, in registry order).

        Args:
            needed: per family name, (n_rows,) bool of the rows a solve uses (:meth:`Family.needed_rows`: the
                others may be skipped); None, or a family not named: every row.
        """
        needed = needed or {}
        return [f.rows(x) if f.name not in needed else f.needed_rows(x, needed[f.name]) for f in self._nlp_families()]

    def inequality_values(self, x) -> np.ndarray:
        """Values of :meth:`inequalities` (same order) without any derivative (for finite-difference baselines)."""
        return np.concatenate([f.values(x) for f in self._nlp_families()])

    def structural_pattern(self, fams: list[FamilyEval]) -> np.ndarray:
        """(n_rows, n_x) structural non-zeros of the nonlinear families in ``fams`` (linear ones skipped), as far
        as they are not seen in sampled Jacobians (:meth:`Family.structural_mask`)."""
        by_name = {f.name: f for f in self.families}
        blocks = []
        for fam in fams:
            if fam.linear:
                continue
            mask = by_name[fam.name].structural_mask(fam)
            blocks.append(np.zeros((len(fam.values), self.n_x), bool) if mask is None else mask)
        return np.concatenate(blocks, 0) if blocks else np.zeros((0, self.n_x), bool)

    # ------------------------------------------------------------------ warm start
    def warm_start(self, t_h: float) -> np.ndarray:
        """Minimum-jerk B-spline through the three key poses (hit at ``t_h``), as x."""
        null, part = self.elim.null, self.elim.particular
        g = null.T @ self.jerk_gram @ null  # (m-6, m-6)
        b = self.spline.basis(torch.tensor([t_h], dtype=DT), 0)[0] @ null  # (m-6,)
        kkt = torch.zeros(self.elim.n_free + 1, self.elim.n_free + 1, dtype=DT)
        kkt[:-1, :-1] = 2 * g
        kkt[:-1, -1] = b
        kkt[-1, :-1] = b
        z = torch.zeros(self.elim.n_free, self.K, dtype=DT)
        b0p = self.spline.basis(torch.tensor([t_h], dtype=DT), 0)[0] @ part  # (K,)
        for k in range(self.K):
            rhs = torch.zeros(self.elim.n_free + 1, dtype=DT)
            rhs[:-1] = -2 * (null.T @ self.jerk_gram @ part[:, k])
            rhs[-1] = self.key_poses[1, k] - b0p[k]
            z[:, k] = torch.linalg.solve(kkt, rhs)[:-1]
        return np.r_[z.reshape(-1).numpy(), t_h]

    def start(self, t_h: float, log: logging.Logger, x0: np.ndarray | None = None) -> np.ndarray:
        """The warm start: ``x0`` or :meth:`warm_start` at ``t_h``, then each family's :meth:`Family.start` (sole
        restoration, torque rows)."""
        x = self.warm_start(t_h) if x0 is None else np.array(x0, float)
        for fam in self.families:
            x = fam.start(x, log)
        return x


def build_problem(sm: SwingModel, key_poses: np.ndarray, soles: dict[str, SolePose], off) -> SwingProblem:
    """The NLP of the ``offline`` config ``off`` for key poses (3, K) and fixed soles, with the families it switches on."""
    problem = SwingProblem(sm, key_poses, ProblemSettings.of(off))
    polygon = SupportPolygon.of(soles["left"], soles["right"], sm.desc.soles["left"], sm.desc.soles["right"])
    problem.tree = RigidBodyTree(sm.kinematics, sm.urdf)
    problem.add_families(build_families(BuildContext(problem, off, sm, problem.tree, soles, polygon)))
    return problem
