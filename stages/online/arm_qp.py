"""Online trajectory modification (Terasawa et al., Sec. IV-B, Eqs. 17-19): the per-joint QP.

When the reference hitting pose changes by Delta theta_h (Eq. 16, :mod:`.hit_pose`) at
the current time t_c < t_h, each racket-arm joint j gets a control-point change
Delta p_j on the k local control points whose basis is active at t_c or at t_h
(Eq. 6; the union of ``spline.active(t_c)`` and ``spline.active(t_h)``), from

    min  Delta p_j^T W Delta p_j,            W = diag(1, 2, ..., k)               (Eq. 17)
    s.t. Delta theta_j(t_c)     = Delta p_j . b(t_c)      = 0   (position continuity)
         Delta theta'_j(t_c)    = Delta p_j . b'(t_c)     = 0   (velocity continuity)
         Delta theta_j(t_h)     = Delta p_j . b(t_h)      = Delta theta_h,j          (Eq. 18)
         theta'_min - q_i <= Delta q_i <= theta'_max - q_i                          (Eq. 19)

for every difference control point ``q_i = (p_{i+1} - p_i) / h`` (Eq. 8) that involves a
modified point: by the convex-hull property (Eq. 5) the modified velocity then stays
within the limits at all times. W grows along the sorted active indices (the paper's
choice: points nearer t_h cost more). Points outside the active set do not change;
the acceleration at t_c is not constrained (the paper keeps C^1 at t_c), so the
reference acceleration jumps there by :attr:`ArmQPResult.acceleration_jump`.

The joints are independent QPs with the same matrices (only the right-hand sides
differ), so they can be solved one by one (``batching="per_joint"``) or stacked into
one block-diagonal QP (``batching="block"``): the same solution. Two backends solve
the same data:

* ``"clarabel"``: :class:`clarabel.DefaultSolver` called directly with scipy CSC
  matrices, built once per active set and re-solved after ``update`` of the changed
  values (presolve off, structural zeros kept);
* ``"cvxpy"``: a cvxpy problem per active set, compiled once with ``cp.Parameter`` s
  (DPP) and re-solved with Clarabel;
* ``"daqp"``: DAQP (Arnström et al., a dual active-set solver for small dense QPs), one
  :class:`daqp.Model` workspace per active set, updated in place: the fastest of the three
  (benchmarks/online_update.py), and its equalities hold to machine precision (they are
  in its working set).

Statuses (:attr:`ArmQPResult.status`): ``"optimal"`` (verified: Eq. 18 within
:attr:`ArmTrajectoryQP.feasibility_tolerance` and Eq. 19 on the true limits),
``"infeasible"`` (the velocity limits leave no Delta p: keep the previous plan),
``"inaccurate"`` (the solver stopped, but the check failed or it reports a reduced
accuracy), ``"max_iterations"``, ``"solver_error"``. Only ``"optimal"`` changes a plan;
every other result carries zeros and says so.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.sparse as sparse

from swingopt.robots.bspline import UniformBSpline, basis_matrix

__all__ = ["ArmQPResult", "ArmTrajectoryQP", "LocalBasis", "OnlineArmModifier", "QP_BACKENDS", "QP_BATCHING", "QP_STATUSES"]

QP_STATUSES = ("optimal", "infeasible", "inaccurate", "max_iterations", "solver_error")
"""Every value :attr:`ArmQPResult.status` takes."""

QP_BACKENDS = ("daqp", "clarabel", "cvxpy")
QP_BATCHING = ("block", "per_joint")

_DOMAIN_RTOL = 1e-12
"""Times within this (relative to ``max(1, t_f)``) outside ``[0, t_f]`` are accepted, as in
:class:`~swingopt.robots.bspline.UniformBSpline`."""

_CLARABEL_STATUS = {
    "Solved": "optimal",
    "AlmostSolved": "inaccurate",
    "PrimalInfeasible": "infeasible",
    "AlmostPrimalInfeasible": "infeasible",
    "MaxIterations": "max_iterations",
    "MaxTime": "max_iterations",
}
_DAQP_STATUS = {1: "optimal", 2: "optimal", -1: "infeasible", -4: "max_iterations"}
"""DAQP exit flags (https://darnstrom.github.io/daqp/parameters): 1 optimal, 2 optimal with a soft constraint
(none here), -1 primal infeasible, -4 iteration limit; every other flag is a ``solver_error``."""
_DAQP_TEXT = {1: "optimal", 2: "soft optimal", -1: "infeasible", -2: "cycling", -3: "unbounded", -4: "iteration limit",
              -5: "nonconvex", -6: "overdetermined initial working set"}
_DAQP_SETTINGS = {"primal_tol": 1e-11, "iter_limit": 1000}
"""Eq. 19 to 1e-11 rad/s (the default 1e-6 would fail the result's 1e-9 check)."""
_CACHED_TIMES = 4096
"""Update times whose rows (and DAQP workspaces, ~0.1 MB each) are kept: a swing has 250 at 200 Hz."""

_CVXPY_STATUS = {
    "optimal": "optimal",
    "optimal_inaccurate": "inaccurate",
    "infeasible": "infeasible",
    "infeasible_inaccurate": "infeasible",
    "user_limit": "max_iterations",
}


@dataclass(frozen=True)
class ArmQPResult:
    """Outcome of one trajectory modification (Eqs. 17-19) for all arm joints.

    Attributes:
        status: one of :data:`QP_STATUSES`; only ``"optimal"`` may be applied.
        solver_status: the solver's own status text (per joint, ``;``-separated, when
            joints were solved one by one and disagree), or why no solver ran.
        delta_ctrl: (n_ctrl, n_joints) Delta p [rad], zero outside ``active_indices``;
            all zeros unless ``status == "optimal"``.
        active_indices: the modified control points i* (sorted union of the points
            active at t_c and at t_h).
        solve_time_s: time inside the solver(s) [s] (cvxpy: its reported solver time).
        total_time_s: wall time of the whole call, set-up and checks included [s].
        equality_residual: largest |Eq. 18 residual| of ``delta_ctrl`` [rad, rad/s].
        bound_violation: largest violation of Eq. 19 on the true limits [rad/s] (0 if none).
        acceleration_jump: (n_joints,) Delta theta''_j(t_c) [rad/s^2], the step in the
            reference acceleration at t_c that the modification introduces.
        failed_joints: positions (in the arm's joint order) of the joints whose QP failed (block
            batching finds them by solving each joint alone after the block QP failed: about
            n_joints more solves, on the failure path only, run when this attribute is first read:
            the update itself answers within its time, the diagnosis waits for whoever asks).
        failed: what ``failed_joints`` is read from: the joints, or the deferred diagnosis that finds them.
    """

    status: str
    solver_status: str
    delta_ctrl: np.ndarray
    active_indices: tuple[int, ...]
    solve_time_s: float
    total_time_s: float
    equality_residual: float
    bound_violation: float
    acceleration_jump: np.ndarray
    failed: tuple[int, ...] | Callable[[], tuple[int, ...]] = field(default=(), repr=False)

    @cached_property
    def failed_joints(self) -> tuple[int, ...]:
        """See the class docstring (found on first read)."""
        return self.failed() if callable(self.failed) else self.failed

    @property
    def ok(self) -> bool:
        """True when ``delta_ctrl`` solves Eqs. 17-19 and may be added to the plan."""
        return self.status == "optimal"


@dataclass(frozen=True)
class _Structure:
    """What depends only on the active set: indices, difference rows, weights."""

    active: tuple[int, ...]  # i*, (k,)
    rows: np.ndarray  # (r,) global indices i of the constrained difference points q_i
    diff: np.ndarray  # (r, k) Delta q = diff @ Delta p (Eq. 8 restricted to the active points)
    weights: np.ndarray  # (k,) diagonal of W


@dataclass(frozen=True)
class _TimeRows:
    """What depends only on (t_c, t_h): the structure and the rows of Eq. 18 and of theta''(t_c) on the active points."""

    structure: _Structure
    eq_rows: np.ndarray  # (3, k): b(t_c), b'(t_c), b(t_h)
    accel_row: np.ndarray  # (k,): b''(t_c)
    active: np.ndarray  # (k,) the structure's active indices as an array
    next_rows: np.ndarray  # (r,) the constrained rows' i + 1


@dataclass(frozen=True)
class _Data:
    """Numbers of one solve: Eq. 18 rows (3, k) and right-hand sides per joint."""

    structure: _Structure
    eq_rows: np.ndarray  # (3, k): b(t_c), b'(t_c), b(t_h) on the active points
    eq_rhs: np.ndarray  # (3, J)
    lower: np.ndarray  # (r, J) bounds on Delta q (margin applied)
    upper: np.ndarray  # (r, J)


@dataclass(frozen=True)
class _Solved:
    x: np.ndarray | None  # (k, J) or None when no solution
    status: str
    solver_status: str
    solve_time_s: float


class LocalBasis:
    """The n + 1 non-zero basis values (or derivatives) of a :class:`UniformBSpline` at one time, in numpy."""

    def __init__(self, spline: UniformBSpline) -> None:
        self.degree = spline.degree
        self.spacing = spline.spacing
        self.duration = spline.duration
        self.n_intervals = spline.n_intervals
        self._powers = np.arange(self.degree + 1)
        self._mats = [basis_matrix(self.degree, k).numpy().T / self.spacing**k for k in range(self.degree + 1)]

    def interval(self, t: float, name: str) -> int:
        tol = _DOMAIN_RTOL * max(1.0, self.duration)
        if not (-tol <= t <= self.duration + tol):  # also NaN
            raise ValueError(f"{name} = {t!r} s is outside the spline domain [0, {self.duration!r}] s")
        return min(max(int(math.floor(t / self.spacing)), 0), self.n_intervals - 1)

    def values(self, t: float, interval: int, derivative: int) -> np.ndarray:
        """(n + 1,) values d^k/dt^k B_{s+r}(t), r = 0..n, of knot interval s = ``interval``."""
        u = t / self.spacing - interval
        return (u ** self._powers) @ self._mats[derivative]


class _ClarabelBackend:
    """Clarabel called directly: one :class:`clarabel.DefaultSolver` per (active set, joints), updated in place."""

    name = "clarabel"

    def __init__(self, settings: dict) -> None:
        import clarabel  # only the backend that online.qp_backend picks imports its solver

        self._clarabel = clarabel
        self._settings = settings
        self._solvers: dict[tuple, tuple] = {}

    def _build(self, st: _Structure, n_cols: int):
        clarabel = self._clarabel
        k, r = len(st.active), len(st.rows)
        # CSC by hand: column (j, i) holds the 3 Eq. 18 rows of joint j (always structural, even
        # where a basis value is 0, so that updates keep the pattern), then +D and -D rows.
        d_rows = [np.flatnonzero(st.diff[:, i]) for i in range(k)]
        indptr, indices, data = [0], [], []
        for j in range(n_cols):
            for i in range(k):
                indices += [3 * j, 3 * j + 1, 3 * j + 2]
                data += [1.0, 1.0, 1.0]
                indices += (3 * n_cols + j * r + d_rows[i]).tolist()
                data += st.diff[d_rows[i], i].tolist()
                indices += (3 * n_cols + r * n_cols + j * r + d_rows[i]).tolist()
                data += (-st.diff[d_rows[i], i]).tolist()
                indptr.append(len(indices))
        a = sparse.csc_matrix((np.array(data), np.array(indices), np.array(indptr)),
                              shape=(3 * n_cols + 2 * r * n_cols, k * n_cols))
        eq_slots = (np.asarray(indptr[:-1]).reshape(n_cols, k)[:, :, None] + np.arange(3)).reshape(-1)
        p = sparse.diags(np.tile(2.0 * st.weights, n_cols), format="csc")
        settings = clarabel.DefaultSettings()
        for key, value in self._settings.items():
            setattr(settings, key, value)
        cones = [clarabel.ZeroConeT(3 * n_cols), clarabel.NonnegativeConeT(2 * r * n_cols)]
        b = np.zeros(a.shape[0])
        b[3 * n_cols:] = 1.0
        solver = clarabel.DefaultSolver(p, np.zeros(k * n_cols), a, b, cones, settings)
        return solver, a.data.copy(), eq_slots

    def prepare(self, st: _Structure, n_cols: int, eq_rows: np.ndarray | None = None) -> None:
        key = (st.active, n_cols)
        if key not in self._solvers:
            self._solvers[key] = self._build(st, n_cols)

    def solve(self, data: _Data) -> _Solved:
        st = data.structure
        n_cols = data.eq_rhs.shape[1]
        self.prepare(st, n_cols)
        solver, a_data, eq_slots = self._solvers[(st.active, n_cols)]
        k = len(st.active)
        a_data[eq_slots] = np.broadcast_to(data.eq_rows.T, (n_cols, k, 3)).reshape(-1)
        b = np.concatenate((data.eq_rhs.T.reshape(-1), data.upper.T.reshape(-1), -data.lower.T.reshape(-1)))
        solver.update(A=a_data, b=b)
        sol = solver.solve()
        text = str(sol.status)
        status = _CLARABEL_STATUS.get(text, "solver_error")
        x = np.asarray(sol.x, dtype=np.float64).reshape(n_cols, k).T if status in ("optimal", "inaccurate") else None
        return _Solved(x, status, text, float(sol.solve_time))


class _CvxpyBackend:
    """cvxpy + Clarabel: one DPP problem per (active set, joints), compiled once and re-solved."""

    name = "cvxpy"

    def __init__(self, settings: dict) -> None:
        import cvxpy as cp  # heavy (~0.3 s), and only when online.qp_backend picks it

        self._cp = cp
        self._settings = settings
        self._problems: dict[tuple, tuple] = {}

    def prepare(self, st: _Structure, n_cols: int, eq_rows: np.ndarray | None = None) -> None:
        key = (st.active, n_cols)
        if key in self._problems:
            return
        cp = self._cp
        k, r = len(st.active), len(st.rows)
        x = cp.Variable((k, n_cols))
        eq_rows = cp.Parameter((3, k))
        eq_rhs = cp.Parameter((3, n_cols))
        lower = cp.Parameter((r, n_cols))
        upper = cp.Parameter((r, n_cols))
        objective = cp.Minimize(cp.sum_squares(cp.multiply(np.sqrt(st.weights)[:, None], x)))
        dq = st.diff @ x
        problem = cp.Problem(objective, [eq_rows @ x == eq_rhs, dq <= upper, dq >= lower])
        if not problem.is_dpp():  # pragma: no cover - a modelling error, not a runtime condition
            raise RuntimeError("the trajectory QP is not DPP")
        self._problems[key] = (problem, x, eq_rows, eq_rhs, lower, upper)
        # compile now (the first solve canonicalises; later solves only substitute parameters)
        eq_rows.value = np.ones((3, k))
        eq_rhs.value = np.zeros((3, n_cols))
        lower.value = -np.ones((r, n_cols))
        upper.value = np.ones((r, n_cols))
        self._run(problem)

    def _run(self, problem) -> str | None:
        try:
            problem.solve(solver=self._cp.CLARABEL, **self._settings)
        except self._cp.error.SolverError as exc:
            return f"cvxpy SolverError: {exc}"
        return None

    def solve(self, data: _Data) -> _Solved:
        st = data.structure
        n_cols = data.eq_rhs.shape[1]
        self.prepare(st, n_cols)
        problem, x, eq_rows, eq_rhs, lower, upper = self._problems[(st.active, n_cols)]
        eq_rows.value = data.eq_rows
        eq_rhs.value = data.eq_rhs
        lower.value = data.lower
        upper.value = data.upper
        error = self._run(problem)
        stats = problem.solver_stats
        solve_time = float(stats.solve_time) if stats is not None and stats.solve_time is not None else math.nan
        if error is not None:
            return _Solved(None, "solver_error", error, solve_time)
        text = str(problem.status)
        status = _CVXPY_STATUS.get(text, "solver_error")
        value = None if x.value is None or status not in ("optimal", "inaccurate") else np.array(x.value, dtype=np.float64)
        return _Solved(value, status, f"cvxpy {text}", solve_time)


class _DaqpBackend:
    """DAQP: one :class:`daqp.Model` per (active set, joints, Eq. 18 rows), so that a solve only updates the bounds
    (the rows depend on t_c alone: :meth:`ArmTrajectoryQP.prepare` builds those of a swing's update times); each
    model warm-starts from its last working set. At most :data:`_CACHED_TIMES` are kept (the oldest go first)."""

    name = "daqp"

    def __init__(self, settings: dict) -> None:
        import daqp  # only the backend that online.qp_backend picks imports its solver

        self._daqp = daqp
        self._settings = dict(_DAQP_SETTINGS)
        self._models: dict[tuple, tuple] = {}

    @staticmethod
    def _matrix(st: _Structure, eq_rows: np.ndarray, n_cols: int) -> np.ndarray:
        """The dense constraint matrix: per joint its 3 Eq. 18 rows, then its r difference rows (Eq. 19)."""
        k, r = len(st.active), len(st.rows)
        a = np.zeros((n_cols * (3 + r), n_cols * k))
        for j in range(n_cols):
            a[j * (3 + r):j * (3 + r) + 3, j * k:(j + 1) * k] = eq_rows
            a[j * (3 + r) + 3:(j + 1) * (3 + r), j * k:(j + 1) * k] = st.diff
        return a

    def _model(self, st: _Structure, eq_rows: np.ndarray, n_cols: int):
        key = (st.active, n_cols, eq_rows.tobytes())
        model = self._models.get(key)
        if model is None:
            k, r = len(st.active), len(st.rows)
            sense = np.zeros((n_cols, 3 + r), dtype=np.int32)
            sense[:, :3] = 5  # equality
            model = self._daqp.Model()
            bounds = np.ones(sense.size)
            model.setup(np.diag(np.tile(2.0 * st.weights, n_cols)), np.zeros(n_cols * k), self._matrix(st, eq_rows, n_cols),
                        bounds, -bounds, sense.reshape(-1))
            model.settings = self._settings
            if len(self._models) >= _CACHED_TIMES:
                del self._models[next(iter(self._models))]
            self._models[key] = model
        return model

    def prepare(self, st: _Structure, n_cols: int, eq_rows: np.ndarray | None = None) -> None:
        if eq_rows is not None:
            self._model(st, eq_rows, n_cols)

    def solve(self, data: _Data) -> _Solved:
        st = data.structure
        n_cols = data.eq_rhs.shape[1]
        model = self._model(st, data.eq_rows, n_cols)
        upper = np.concatenate((data.eq_rhs, data.upper)).T.reshape(-1)  # per joint: 3 equalities, then r rows
        lower = np.concatenate((data.eq_rhs, data.lower)).T.reshape(-1)
        model.update(bupper=upper, blower=lower)
        x, _, flag, info = model.solve()
        status = _DAQP_STATUS.get(int(flag), "solver_error")
        out = np.asarray(x, dtype=np.float64).reshape(n_cols, len(st.active)).T if status == "optimal" else None
        text = f"DAQP {_DAQP_TEXT.get(int(flag), 'error')} (exit flag {int(flag)}, {int(info['iterations'])} iterations)"
        return _Solved(out, status, text, float(info["solve_time"]))


_BACKENDS = {"daqp": _DaqpBackend, "clarabel": _ClarabelBackend, "cvxpy": _CvxpyBackend}


class ArmTrajectoryQP:
    """The QP of Eqs. 17-19 for the racket-arm joints, set up once and re-solved online.

    Args:
        spline: the swing's uniform B-spline (degree n, m control points, knot spacing h).
        velocity_limits: (n_joints,) |joint velocity| limits [rad/s]: theta'_max = -theta'_min
            of Eq. 19 for each arm joint.
        backend: ``"daqp"`` (dense dual active set), ``"clarabel"`` (direct) or ``"cvxpy"`` (DPP, Clarabel underneath).
        batching: ``"block"`` (one block-diagonal QP for all joints) or ``"per_joint"``.
        bound_margin: the QP's velocity bounds are shrunk by this much [rad/s], so that the
            solver's tolerance cannot leave a difference point above the true limit.
        feasibility_tolerance: a solution counts as ``"optimal"`` only if Eq. 18 holds to
            this [rad, rad/s] and Eq. 19 on the true limits to this [rad/s].
        solver_settings: Clarabel settings (``DefaultSettings`` attribute names) that
            override the tight defaults of :meth:`default_solver_settings`.

    Raises:
        ValueError: on an unknown backend or batching, limits that are not positive and
            finite, or a negative margin / tolerance.
    """

    def __init__(self, spline: UniformBSpline, velocity_limits: Sequence[float], *, backend: str = "clarabel",
                 batching: str = "block", bound_margin: float = 1e-10, feasibility_tolerance: float = 1e-9,
                 solver_settings: dict | None = None) -> None:
        if backend not in QP_BACKENDS:
            raise ValueError(f"backend must be one of {QP_BACKENDS}, got {backend!r}")
        if batching not in QP_BATCHING:
            raise ValueError(f"batching must be one of {QP_BATCHING}, got {batching!r}")
        vmax = np.array(velocity_limits, dtype=np.float64)
        if vmax.ndim != 1 or vmax.size == 0 or not np.all(np.isfinite(vmax)) or np.any(vmax <= 0):
            raise ValueError(f"velocity_limits must be a non-empty (n_joints,) array of finite values > 0 [rad/s], "
                             f"got {velocity_limits!r}")
        for name, value in (("bound_margin", bound_margin), ("feasibility_tolerance", feasibility_tolerance)):
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        if spline.degree < 2:
            raise ValueError(f"the spline needs degree >= 2 (Eq. 18 uses b'(t_c)), got degree {spline.degree}")
        vmax.setflags(write=False)
        self.spline = spline
        self.velocity_limits = vmax
        self.n_joints = int(vmax.size)
        self.backend = backend
        self.batching = batching
        self.bound_margin = float(bound_margin)
        self.feasibility_tolerance = float(feasibility_tolerance)
        settings = self.default_solver_settings()
        settings.update(solver_settings or {})
        self._basis = LocalBasis(spline)
        self._structures: dict[tuple[int, ...], _Structure] = {}
        self._time_rows: dict[tuple[float, float], _TimeRows] = {}
        self._solver = _BACKENDS[backend](settings)

    @staticmethod
    def default_solver_settings() -> dict:
        """Clarabel settings used unless overridden: quiet, no presolve (needed for data updates),
        tight tolerances so that Eq. 18 holds to about 1e-12."""
        return {"verbose": False, "presolve_enable": False, "tol_feas": 1e-12, "tol_gap_abs": 1e-12,
                "tol_gap_rel": 1e-12, "tol_infeas_abs": 1e-10, "tol_infeas_rel": 1e-10, "max_iter": 100}

    # ------------------------------------------------------------------ structure
    def active_indices(self, current_time: float, hit_time: float) -> tuple[int, ...]:
        """The modified control points i*: those active at t_c or at t_h (Eq. 6), sorted."""
        return self._structure(*self._intervals(current_time, hit_time)).active

    def _intervals(self, current_time: float, hit_time: float) -> tuple[int, int]:
        tc, th = _finite(current_time, "current_time"), _finite(hit_time, "hit_time")
        sc, sh = self._basis.interval(tc, "current_time"), self._basis.interval(th, "hit_time")
        if not tc < th:
            raise ValueError(f"current_time must be before hit_time, got t_c = {tc!r} s >= t_h = {th!r} s")
        return sc, sh

    def _structure(self, sc: int, sh: int) -> _Structure:
        n = self.spline.degree
        active = tuple(sorted(set(range(sc, sc + n + 1)) | set(range(sh, sh + n + 1))))
        st = self._structures.get(active)
        if st is None:
            m, h = self.spline.n_ctrl, self.spline.spacing
            local = {i: c for c, i in enumerate(active)}
            rows = np.array([i for i in range(m - 1) if i in local or i + 1 in local])
            diff = np.zeros((len(rows), len(active)))
            for rho, i in enumerate(rows):
                if i + 1 in local:
                    diff[rho, local[i + 1]] = 1.0 / h
                if i in local:
                    diff[rho, local[i]] = -1.0 / h
            weights = np.arange(1.0, len(active) + 1.0)  # W = diag(1, 2, ..., k)
            for a in (rows, diff, weights):
                a.setflags(write=False)
            st = _Structure(active, rows, diff, weights)
            self._structures[active] = st
        return st

    def prepare(self, hit_time: float, current_times: Iterable[float] | None = None) -> int:
        """Build (and, for cvxpy, compile) the problems of every active set a swing will meet.

        Call it before the swing: the first solve of an active set otherwise pays the set-up
        (cvxpy: tens of milliseconds of compilation).

        Args:
            hit_time: t_h [s].
            current_times: the t_c [s] to prepare for; default one per knot interval before t_h.

        Returns:
            The number of distinct active sets prepared.

        Raises:
            ValueError: on times outside the spline or ``t_c >= t_h``.
        """
        th = _finite(hit_time, "hit_time")
        if current_times is None:
            sh = self._basis.interval(th, "hit_time")
            current_times = [min(s * self.spline.spacing, th) for s in range(sh + 1)]
            current_times = [t for t in current_times if t < th]
        # block mode also prepares the one-joint problems that name the failing joints of an infeasible update
        cols = [self.n_joints, 1] if self.batching == "block" else [1]
        seen = set()
        for tc in current_times:
            rows = self._rows(float(tc), th)
            for c in cols:
                self._solver.prepare(rows.structure, c, rows.eq_rows)
            seen.add(rows.structure.active)
        return len(seen)

    def _rows(self, tc: float, th: float) -> _TimeRows:
        """The structure and the Eq. 18 / acceleration rows of (t_c, t_h), built once per pair of times."""
        key = (tc, th)
        rows = self._time_rows.get(key)
        if rows is None:
            sc, sh = self._intervals(tc, th)
            st = self._structure(sc, sh)
            k, n1, lb = len(st.active), self.spline.degree + 1, self._basis
            eq_rows = np.zeros((3, k))
            for row, (t, s, order) in enumerate(((tc, sc, 0), (tc, sc, 1), (th, sh, 0))):
                first = st.active.index(s)
                eq_rows[row, first:first + n1] = lb.values(t, s, order)
            accel_row = np.zeros(k)
            first = st.active.index(sc)
            accel_row[first:first + n1] = lb.values(tc, sc, 2)
            for a in (eq_rows, accel_row):
                a.setflags(write=False)
            rows = _TimeRows(st, eq_rows, accel_row, np.asarray(st.active), st.rows + 1)
            if len(self._time_rows) >= _CACHED_TIMES:
                del self._time_rows[next(iter(self._time_rows))]
            self._time_rows[key] = rows
        return rows

    # ------------------------------------------------------------------ solve
    def solve(self, arm_ctrl, current_time: float, hit_time: float, delta_theta_h) -> ArmQPResult:
        """Delta p of all arm joints for a hitting-pose change Delta theta_h at t_c.

        Args:
            arm_ctrl: (n_ctrl, n_joints) the arm joints' current control points p [rad].
            current_time: t_c [s], in ``[0, t_h)``.
            hit_time: t_h [s], in ``(t_c, t_f]``.
            delta_theta_h: (n_joints,) Delta theta_h = theta_h^ref - theta(t_h) [rad] (Eq. 16).

        Returns:
            The :class:`ArmQPResult`; add ``delta_ctrl`` to ``arm_ctrl`` only if ``ok``.

        Raises:
            ValueError: on wrong shapes, non-finite values, or times outside the domain or
                not ordered ``t_c < t_h``.
        """
        t0 = time.perf_counter()
        m, nj = self.spline.n_ctrl, self.n_joints
        ctrl = np.asarray(arm_ctrl, dtype=np.float64)
        if ctrl.shape != (m, nj) or not np.all(np.isfinite(ctrl)):
            raise ValueError(f"arm_ctrl must be a finite ({m}, {nj}) array [rad], got shape {ctrl.shape}")
        delta = np.asarray(delta_theta_h, dtype=np.float64)
        if delta.shape != (nj,) or not np.all(np.isfinite(delta)):
            raise ValueError(f"delta_theta_h must be a finite ({nj},) array [rad], got {delta_theta_h!r}")
        tc, th = _finite(current_time, "current_time"), _finite(hit_time, "hit_time")
        rows = self._rows(tc, th)
        st, eq_rows, accel_row = rows.structure, rows.eq_rows, rows.accel_row
        k = len(st.active)

        # current difference points q_i (Eq. 8) on the constrained rows, and Eq. 19's bounds on Delta q
        q = (ctrl[rows.next_rows] - ctrl[st.rows]) / self.spline.spacing  # (r, J)
        vmax = self.velocity_limits
        lower_true, upper_true = -vmax - q, vmax - q
        # a joint whose Delta theta_h is exactly 0 on a plan within its limits keeps Delta p = 0 exactly
        keep = (delta == 0.0) & np.all((lower_true <= 0.0) & (upper_true >= 0.0), axis=0)
        solve = np.flatnonzero(~keep)
        delta_p = np.zeros((k, nj))
        status, solver_status, solve_time, failed = "optimal", "no QP: Delta theta_h = 0", 0.0, ()
        eq_rhs = np.zeros((3, nj))
        eq_rhs[2] = delta
        if solve.size:
            data = _Data(st, eq_rows, eq_rhs, lower_true + self.bound_margin, upper_true - self.bound_margin)
            status, solver_status, solve_time, x, failed = self._solve(data, solve)
            if x is not None:
                delta_p[:, solve] = x[:, solve]
        eq_res = float(np.abs(eq_rows @ delta_p - eq_rhs).max()) if status != "infeasible" else math.nan
        dq = st.diff @ delta_p
        violation = float(max(0.0, np.max(lower_true - dq), np.max(dq - upper_true)))
        tol = self.feasibility_tolerance
        if status == "optimal" and (eq_res > tol or violation > tol):
            status = "inaccurate"
            solver_status += f" (check: Eq. 18 residual {eq_res:.3g}, Eq. 19 violation {violation:.3g})"
        full = np.zeros((m, nj))
        if status == "optimal":
            full[rows.active] = delta_p
        full.setflags(write=False)
        jump = accel_row @ delta_p if status == "optimal" else np.zeros(nj)
        jump.setflags(write=False)
        return ArmQPResult(status, solver_status, full, st.active, solve_time, time.perf_counter() - t0,
                           eq_res, violation, jump, failed)

    def _solve(self, data: _Data, joints: np.ndarray):
        """(status, solver text, solver time, x (k, J) or (k, n_solved) or None, failed joints)."""
        if self.batching == "block":
            out = self._solver.solve(data)
            if out.status == "optimal":
                return out.status, out.solver_status, out.solve_time_s, out.x, ()
            # which joints fail? their own QPs tell (only on this failure path, and only when asked)
            def failed() -> tuple[int, ...]:
                return tuple(int(j) for j in joints if self._solver.solve(_column(data, j)).status != "optimal")

            return out.status, out.solver_status, out.solve_time_s, None, failed
        x = np.zeros((len(data.structure.active), self.n_joints))
        texts: list[str] = []
        statuses: list[str] = []
        failing: list[int] = []
        total = 0.0
        for j in joints:
            one = self._solver.solve(_column(data, int(j)))
            total += one.solve_time_s
            texts.append(one.solver_status)
            statuses.append(one.status)
            if one.status == "optimal" and one.x is not None:
                x[:, j] = one.x[:, 0]
            else:
                failing.append(int(j))
        status = _worst(statuses)
        text = texts[0] if len(set(texts)) == 1 else "; ".join(texts)
        return status, text, total, (x if not failing else None), tuple(failing)


class OnlineArmModifier:
    """Keeps the current swing plan and applies Eqs. 17-19 to it update after update.

    Each successful :meth:`update` adds Delta p to the racket-arm columns of the control
    points, so the modified spline is the current one for the next update (the
    modifications accumulate, as in the paper's sweep). A failed update leaves the plan
    unchanged and says so in its result.

    Args:
        spline: the swing's B-spline (m control points).
        ctrl: (n_ctrl, n_dof) control points of all DoF (copied).
        arm_joint_indices: (n_joints,) columns of ``ctrl`` that are the racket-arm joints,
            in the order of ``delta_theta_h``.
        velocity_limits: (n_joints,) |velocity| limits of those joints [rad/s].
        backend, batching, **options: see :class:`ArmTrajectoryQP`.

    Raises:
        ValueError: on shapes that do not match, repeated or out-of-range columns.
    """

    def __init__(self, spline: UniformBSpline, ctrl, arm_joint_indices: Sequence[int], velocity_limits: Sequence[float],
                 *, backend: str = "clarabel", batching: str = "block", **options) -> None:
        c = np.array(ctrl, dtype=np.float64)
        if c.ndim != 2 or c.shape[0] != spline.n_ctrl or not np.all(np.isfinite(c)):
            raise ValueError(f"ctrl must be a finite ({spline.n_ctrl}, n_dof) array, got shape {c.shape}")
        idx = np.array(arm_joint_indices, dtype=int).reshape(-1)
        if idx.size == 0 or len(set(idx.tolist())) != idx.size or idx.min() < 0 or idx.max() >= c.shape[1]:
            raise ValueError(f"arm_joint_indices must be distinct columns in 0..{c.shape[1] - 1}, got {arm_joint_indices!r}")
        if len(velocity_limits) != idx.size:
            raise ValueError(f"velocity_limits needs one value per arm joint ({idx.size}), got {len(velocity_limits)}")
        self.qp = ArmTrajectoryQP(spline, velocity_limits, backend=backend, batching=batching, **options)
        self.spline = spline
        self.arm_joint_indices = tuple(int(i) for i in idx)
        self._idx = idx
        self._ctrl = c
        self._basis = LocalBasis(spline)
        self.updates_applied = 0
        self.updates_rejected = 0

    @property
    def ctrl(self) -> np.ndarray:
        """(n_ctrl, n_dof) the current plan's control points (a read-only view)."""
        view = self._ctrl.view()
        view.setflags(write=False)
        return view

    def arm_pose(self, t: float, derivative: int = 0) -> np.ndarray:
        """(n_joints,) the arm joints' planned angle (or derivative) at time t [rad/s^k]."""
        tt = _finite(t, "t")
        s = self._basis.interval(tt, "t")
        if isinstance(derivative, bool) or derivative not in range(self.spline.degree + 1):
            raise ValueError(f"derivative must be an integer in 0..{self.spline.degree}, got {derivative!r}")
        vals = self._basis.values(tt, s, derivative)
        return vals @ self._ctrl[s:s + self.spline.degree + 1][:, self._idx]

    def prepare(self, hit_time: float, current_times: Iterable[float] | None = None) -> int:
        """See :meth:`ArmTrajectoryQP.prepare`."""
        return self.qp.prepare(hit_time, current_times)

    def update(self, current_time: float, hit_time: float, delta_theta_h) -> ArmQPResult:
        """Solve Eqs. 17-19 for Delta theta_h at t_c and add Delta p to the plan if optimal.

        Args:
            current_time: t_c [s].
            hit_time: t_h [s] (> t_c).
            delta_theta_h: (n_joints,) theta_h^ref - theta(t_h) of the current plan [rad].

        Returns:
            The QP's result; the plan changed only if ``result.ok``.
        """
        result = self.qp.solve(self._ctrl[:, self._idx], current_time, hit_time, delta_theta_h)
        if result.ok:
            self._ctrl[:, self._idx] += result.delta_ctrl
            self.updates_applied += 1
        else:
            self.updates_rejected += 1
        return result


def _column(data: _Data, j: int) -> _Data:
    return _Data(data.structure, data.eq_rows, data.eq_rhs[:, j:j + 1], data.lower[:, j:j + 1], data.upper[:, j:j + 1])


def _worst(statuses: list[str]) -> str:
    for s in ("infeasible", "solver_error", "max_iterations", "inaccurate"):
        if s in statuses:
            return s
    return "optimal"


def _finite(value, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number [s], got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite [s], got {value!r}")
    return v
