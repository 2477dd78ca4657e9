"""One QP of the balance-aware modification, solved by DAQP, by Clarabel directly or by cvxpy + Clarabel (compiled once).

    min  1/2 y^T H y + c^T y
    s.t. E y = e                      (the task rows: sweet spot and face normal at t_h)
         G y >= g                     (the screened constraint rows and the speed row)
         -radius <= R y <= radius     (a trust region around the current plan, H = R^T R)

y are the reduced coordinates of :mod:`.balance` (f per DoF). The trust region is a box on the step in the objective's
own coordinates u = R y (R the upper-triangular Cholesky factor of H, block by block: |u|^2 is the objective's measure
of the step), so that DAQP, which solves in u, holds it as simple bounds (the box on y itself is n dense rows in u):
on the paper_cwc swing that took DAQP's own time 52 -> 36 ms over ``benchmarks/online_balance.py``'s 6 cases, their
whole-update CPU p99 at 200 Hz 5.4-5.5 -> 4.3-4.4 ms, and over a whole balance sweep's 28 cases
(``benchmarks/online_update.py --cases``, the first-order reference) 10.0 -> 6.3 ms at 200 Hz. Statuses (:data:`QP_STATUSES`): ``optimal``,
``infeasible``, ``inaccurate`` (reduced accuracy), ``max_iterations``, ``solver_error``.

Backends (``benchmarks/online_balance.py`` measures them on the same QPs):

* :class:`DaqpQP` (the default): DAQP's dual active set on the dense QP, warm-started from :attr:`QPData.ineq_hint` /
  :attr:`QPData.box_hint` (the rows and bounds that bound the last optimum);
* :class:`ClarabelQP`: :class:`clarabel.DefaultSolver` with scipy CSC matrices, built per solve (the screened rows
  change from update to update, and so does the sparsity);
* :class:`CvxpyQP`: one DPP problem per (f, row budget) with ``cp.Parameter`` s for every matrix, compiled once
  (:meth:`CvxpyQP.prepare`); unused rows are padded as ``0 >= -1``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import clarabel
import cvxpy as cp
import numpy as np
import scipy.linalg
import scipy.sparse as sparse

QP_STATUSES = ("optimal", "infeasible", "inaccurate", "max_iterations", "solver_error")
"""Every value :attr:`QPSolution.status` takes."""

_CLARABEL_STATUS = {"Solved": "optimal", "AlmostSolved": "inaccurate", "PrimalInfeasible": "infeasible",
                    "AlmostPrimalInfeasible": "infeasible", "MaxIterations": "max_iterations", "MaxTime": "max_iterations"}
_CVXPY_STATUS = {"optimal": "optimal", "optimal_inaccurate": "inaccurate", "infeasible": "infeasible",
                 "infeasible_inaccurate": "infeasible", "user_limit": "max_iterations"}
SETTINGS = {"verbose": False, "presolve_enable": False, "tol_feas": 1e-9, "tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9,
            "tol_infeas_abs": 1e-9, "tol_infeas_rel": 1e-9, "max_iter": 60}
"""Clarabel settings of both backends."""
_CVXPY_SETTINGS = {k: v for k, v in SETTINGS.items() if k != "presolve_enable"}


@dataclass(frozen=True)
class QPData:
    """One QP (see the module docstring).

    Attributes:
        hessian: (n, n) H (positive definite).
        linear: (n,) c.
        eq_matrix, eq_rhs: (n_eq, n) E, (n_eq,) e (n_eq may be 0).
        ineq_matrix, ineq_rhs: (n_in, n) G (dense), (n_in,) g.
        radius: the trust region's half width on every (R y)_i (:meth:`trust_matrix`): one for all, or (n,) one each;
            None: no trust region.
        ineq_hint: (n_in,) bool, the rows of G likely to bind (e.g. those that bound the last update's optimum): a
            warm start for :class:`DaqpQP` (the other backends ignore it; it never changes the optimum).
        box_hint: (n,) int, +1 / -1 where (R y)_i likely ends at +radius / -radius (the same kind of warm start).
        penalty: (n_eq,) w, or None: E y = e is then not a constraint but the cost 1/2 sum_i w_i (E y - e)_i^2 (the
            closest step when the task cannot be met); its entries of :attr:`QPSolution.dual` are w (e - E y).
        root_blocks: (b, f, f) R_j^-1 of a block-diagonal H = blockdiag(R_j^T R_j) (n = b f), where the caller has
            them (a Hessian fixed per update time): :class:`DaqpQP` solves in u = R y with them (its own Cholesky
            otherwise); the other backends ignore them.
        trust: (n, n) the trust region's R, where it is not the Cholesky factor of :attr:`hessian` (a
            :meth:`folded` QP keeps its original's); None: that factor.
    """

    hessian: np.ndarray
    linear: np.ndarray
    eq_matrix: np.ndarray
    eq_rhs: np.ndarray
    ineq_matrix: np.ndarray
    ineq_rhs: np.ndarray
    radius: float | np.ndarray | None
    ineq_hint: np.ndarray | None = None
    box_hint: np.ndarray | None = None
    penalty: np.ndarray | None = None
    root_blocks: np.ndarray | None = None
    trust: np.ndarray | None = None

    @property
    def n(self) -> int:
        """Variables."""
        return self.eq_matrix.shape[1]

    def half_widths(self) -> np.ndarray:
        """(n,) the trust region's half width on each (R y)_i (inf without one)."""
        return np.full(self.n, np.inf) if self.radius is None else np.broadcast_to(np.asarray(self.radius, np.float64), (self.n,))

    def trust_matrix(self) -> np.ndarray:
        """(n, n) R of the trust region's rows R y: :attr:`trust`, or the upper-triangular Cholesky factor of H (from
        :attr:`root_blocks` where given)."""
        if self.trust is not None:
            return self.trust
        if self.root_blocks is not None:
            return _block_diagonal(np.linalg.inv(self.root_blocks))
        return np.linalg.cholesky(self.hessian).T

    def folded(self) -> QPData:
        """The same QP with the :attr:`penalty` in H and c (H + E^T W E, c - E^T W e) and no E rows; itself without one."""
        if self.penalty is None:
            return self
        w = self.penalty[:, None]
        return replace(self, hessian=self.hessian + self.eq_matrix.T @ (w * self.eq_matrix),
                       linear=self.linear - self.eq_matrix.T @ (self.penalty * self.eq_rhs), eq_matrix=self.eq_matrix[:0],
                       eq_rhs=self.eq_rhs[:0], penalty=None, root_blocks=None, trust=self.trust_matrix())

    def penalty_dual(self, y: np.ndarray | None) -> np.ndarray:
        """(n_eq,) the :attr:`penalty` rows' entries of the dual at ``y``: w (e - E y) (none without a penalty)."""
        if self.penalty is None:
            return np.zeros(0)
        return np.zeros(len(self.eq_rhs)) if y is None else self.penalty * (self.eq_rhs - self.eq_matrix @ y)


def _unfold(qp: QPData, sol: QPSolution) -> QPSolution:
    """``sol`` of ``qp.folded()`` with the penalty rows' entries put in front of its dual (:meth:`QPData.penalty_dual`)."""
    if qp.penalty is None or sol.dual is None:
        return sol
    return replace(sol, dual=np.concatenate([qp.penalty_dual(sol.y), sol.dual]))


@dataclass(frozen=True)
class QPSolution:
    """A QP's outcome: ``y`` (n,) when optimal (or inaccurate), else None; ``dual`` the multipliers of the rows
    [E; G; box] (an infeasible QP: Clarabel's certificate, its large entries name the rows that conflict), or None."""

    status: str
    solver_status: str
    y: np.ndarray | None
    iterations: int
    solve_time_s: float
    dual: np.ndarray | None = None


def stack_rows(blocks: list[sparse.csr_matrix], width: int) -> sparse.csc_matrix:
    """The CSR blocks (each ``width`` wide) one below the other, as CSC (their arrays joined: no scipy vstack)."""
    data = np.concatenate([b.data for b in blocks])
    indices = np.concatenate([b.indices for b in blocks])
    offsets = np.cumsum([0] + [b.nnz for b in blocks[:-1]])
    indptr = np.concatenate([[0]] + [b.indptr[1:] + o for b, o in zip(blocks, offsets)])
    return sparse.csr_matrix((data, indices, indptr), shape=(len(indptr) - 1, width)).tocsc()


class ClarabelQP:
    """Clarabel called directly (see the module docstring)."""

    name = "clarabel"

    def __init__(self) -> None:
        self.settings = clarabel.DefaultSettings()
        for key, value in SETTINGS.items():
            setattr(self.settings, key, value)

    def prepare(self, n: int, n_eq: int, rows: int) -> None:
        """Nothing to compile (the solver is built per solve)."""

    def solve(self, qp: QPData) -> QPSolution:
        return _unfold(qp, self._solve(qp.folded()))

    def _solve(self, qp: QPData) -> QPSolution:
        n = qp.n
        trust = sparse.csr_matrix(qp.trust_matrix()) if qp.radius is not None else None
        box = [] if trust is None else [trust, -trust]
        a = stack_rows([sparse.csr_matrix(qp.eq_matrix), sparse.csr_matrix(-qp.ineq_matrix), *box], n)
        b = np.concatenate([qp.eq_rhs, -qp.ineq_rhs, *([qp.half_widths()] * len(box))])
        cones = [clarabel.ZeroConeT(len(qp.eq_rhs)), clarabel.NonnegativeConeT(len(qp.ineq_rhs) + len(box) * n)]
        upper = np.triu(qp.hessian)
        t0 = time.perf_counter()
        try:
            solver = clarabel.DefaultSolver(sparse.csc_matrix(upper), qp.linear, a, b, cones, self.settings)
            sol = solver.solve()
        except Exception as exc:  # a solver failure is a status, never an exception
            return QPSolution("solver_error", f"clarabel: {exc}", None, 0, time.perf_counter() - t0)
        text = str(sol.status)
        status = _CLARABEL_STATUS.get(text, "solver_error")
        y = np.asarray(sol.x, np.float64) if status in ("optimal", "inaccurate") else None
        return QPSolution(status, text, y, int(sol.iterations), time.perf_counter() - t0, np.asarray(sol.z, np.float64))


class CvxpyQP:
    """cvxpy + Clarabel with parameters, one compiled problem per (variables, equalities, row budget) (see the module
    docstring).

    Args:
        row_budget: inequality rows of a compiled problem; a QP with more rows gets the next multiple.
    """

    name = "cvxpy"

    def __init__(self, row_budget: int = 160) -> None:
        self.row_budget = row_budget
        self._problems: dict[tuple[int, int, int], tuple] = {}

    def _size(self, rows: int) -> int:
        """The row budget a QP of ``rows`` inequality rows is compiled for."""
        return self.row_budget * max(1, -(-rows // self.row_budget))

    def prepare(self, n: int, n_eq: int, rows: int) -> None:
        """Compile the problem of this size (the first solve canonicalises it)."""
        key = (n, n_eq, self._size(rows))
        if key in self._problems:
            return
        r = key[2]
        y = cp.Variable(n)
        root, linear = cp.Parameter((n, n)), cp.Parameter(n)  # H = root^T root
        g_mat, g_rhs = cp.Parameter((r, n)), cp.Parameter(r)
        radius, trust = cp.Parameter(n, nonneg=True), cp.Parameter((n, n))
        constraints = [g_mat @ y >= g_rhs, cp.abs(trust @ y) <= radius]
        e_mat, e_rhs = (cp.Parameter((n_eq, n)), cp.Parameter(n_eq)) if n_eq else (None, None)
        if e_mat is not None and e_rhs is not None:
            constraints.append(e_mat @ y == e_rhs)
            e_mat.value, e_rhs.value = np.zeros((n_eq, n)), np.zeros(n_eq)
        problem = cp.Problem(cp.Minimize(0.5 * cp.sum_squares(root @ y) + linear @ y), constraints)
        self._problems[key] = (problem, y, root, linear, e_mat, e_rhs, g_mat, g_rhs, radius, trust)
        root.value, linear.value, trust.value = np.eye(n), np.zeros(n), np.eye(n)
        g_mat.value, g_rhs.value, radius.value = np.zeros((r, n)), -np.ones(r), np.ones(n)
        problem.solve(solver=cp.CLARABEL, **_CVXPY_SETTINGS)

    def solve(self, qp: QPData) -> QPSolution:
        return _unfold(qp, self._solve(qp.folded()))

    def _solve(self, qp: QPData) -> QPSolution:
        rows, n_eq = len(qp.ineq_rhs), len(qp.eq_rhs)
        self.prepare(qp.n, n_eq, rows)
        problem, y, root, linear, e_mat, e_rhs, g_mat, g_rhs, radius, trust = self._problems[(qp.n, n_eq, self._size(rows))]
        size = g_mat.shape[0]
        t0 = time.perf_counter()
        root.value, linear.value = np.linalg.cholesky(qp.hessian).T, qp.linear
        if e_mat is not None:
            e_mat.value, e_rhs.value = qp.eq_matrix, qp.eq_rhs
        g = np.zeros((size, qp.n))
        g[:rows] = qp.ineq_matrix
        h = -np.ones(size)
        h[:rows] = qp.ineq_rhs
        g_mat.value, g_rhs.value, radius.value, trust.value = g, h, qp.half_widths(), qp.trust_matrix()
        try:
            problem.solve(solver=cp.CLARABEL, **_CVXPY_SETTINGS)
        except cp.error.SolverError as exc:
            return QPSolution("solver_error", f"cvxpy SolverError: {exc}", None, 0, time.perf_counter() - t0)
        text = str(problem.status)
        status = _CVXPY_STATUS.get(text, "solver_error")
        stats = problem.solver_stats
        its = int(stats.num_iters) if stats is not None and stats.num_iters is not None else -1
        value = None if y.value is None or status not in ("optimal", "inaccurate") else np.array(y.value, np.float64)
        return QPSolution(status, f"cvxpy {text}", value, its, time.perf_counter() - t0)


_DAQP_STATUS = {1: "optimal", 2: "optimal", -1: "infeasible", -4: "max_iterations"}
_CYCLING = -2
"""DAQP's exit flag for a cycling active set: the QP is solved again by :class:`ClarabelQP` (once in the 8829 solves
of paper_cwc's balance sweep at 200 Hz, on an infeasible QP, cold or warm: Clarabel names it infeasible in 17
iterations, so the update falls back to its penalty QP instead of failing with ``qp_solver_error``)."""
_DAQP_SETTINGS = {"primal_tol": 1e-9, "iter_limit": 2000}
_OVERDETERMINED_START = -6
"""DAQP's exit flag for a starting working set it cannot factor; an infeasible QP (-1) is not retried."""
_ACTIVE, _ACTIVE_AT_LOWER = 1, 3
"""DAQP's sense flags ACTIVE (1) and ACTIVE | LOWER (2): a row in the starting working set at its upper / lower bound."""
"""The rows to 1e-9, as Clarabel's ``tol_feas`` in :data:`SETTINGS`."""


class DaqpQP:
    """DAQP (a dual active-set solver for dense QPs, in C) called directly, the QP given densely: its cost grows with
    the rows that become active, not with the rows it is given, and its equalities hold to machine precision.

    Solved in whitened coordinates u = R y (H = R^T R, block by block: :attr:`QPData.root_blocks`, or one Cholesky
    here): the cost 1/2 |u|^2 + (R^-T c)^T u, every row A R^-1 u, the trust region simple bounds on u (rows
    T R^-1 u where the QP's trust region is another R: :attr:`QPData.trust`); a :attr:`QPData.penalty` as slacks
    s = E y - e with the cost 1/2 w s^2. The Hessian DAQP is given is then diagonal: it skips its own factorisation of
    H and of every row through it, which cost 0.4 ms of each warm-started call (median, n = 95; the whole call 0.5 ms)
    on the balance method's QPs. The rows' values, and so the multipliers, are those of y.

    The multipliers in :attr:`QPSolution.dual` follow :class:`ClarabelQP`'s rows [E; G; T; -T] (T the trust region's
    R), each >= 0 where its row binds (DAQP's own sign says which bound binds)."""

    name = "daqp"

    def __init__(self) -> None:
        import daqp  # the C extension, only when this backend is picked

        self._daqp = daqp

    def prepare(self, n: int, n_eq: int, rows: int) -> None:
        """Nothing to compile (the rows differ from solve to solve)."""

    @staticmethod
    def _root(qp: QPData) -> np.ndarray:
        """(b, f, f) the blocks of R^-1 (:attr:`QPData.root_blocks`, or one block from the Cholesky factor of H)."""
        return inverse_root(qp.hessian)[None] if qp.root_blocks is None else qp.root_blocks

    def solve(self, qp: QPData) -> QPSolution:
        n, n_eq, n_in = qp.n, len(qp.eq_rhs), len(qp.ineq_rhs)
        t0 = time.perf_counter()
        try:
            blocks = self._root(qp)
            b, f = blocks.shape[0], blocks.shape[2]

            def whiten(m: np.ndarray) -> np.ndarray:  # M R^-1, block by block
                return np.matmul(m.reshape(len(m), b, f).transpose(1, 0, 2), blocks).transpose(1, 0, 2).reshape(len(m), n)

            n_s = n_eq if qp.penalty is not None else 0  # slack variables
            general = 0 if qp.trust is None else n  # the trust region as rows T R^-1 u; else simple bounds on u
            a = np.zeros((general + n_eq + n_in, n + n_s))  # DAQP: the first n - general constraints are bounds on u
            if general:
                a[:n, :n] = qp.trust @ _block_diagonal(blocks)  # T R^-1
            a[general:general + n_eq, :n], a[general + n_eq:, :n] = whiten(qp.eq_matrix), whiten(qp.ineq_matrix)
            if n_s:
                a[general:general + n_eq, n:] = -np.eye(n_eq)
            diagonal = np.ones(n) if qp.penalty is None else np.concatenate((np.ones(n), qp.penalty))
            linear = whiten(qp.linear[None])[0] if not n_s else np.concatenate((whiten(qp.linear[None])[0], np.zeros(n_s)))
            radius = qp.half_widths()
            upper = np.concatenate([radius, qp.eq_rhs, np.full(n_in, np.inf)])
            lower = np.concatenate([-radius, qp.eq_rhs, qp.ineq_rhs])
            sense = np.zeros(n + n_eq + n_in, dtype=np.int32)
            sense[n:n + n_eq] = 5  # equality (E R^-1 u - s = e with a penalty)
            warm = sense.copy()
            if qp.ineq_hint is not None:
                warm[n + n_eq:][qp.ineq_hint] = _ACTIVE_AT_LOWER  # G y >= g binds at its lower bound
            if qp.box_hint is not None:
                warm[:n][qp.box_hint > 0] = _ACTIVE
                warm[:n][qp.box_hint < 0] = _ACTIVE_AT_LOWER
            hessian = np.diag(diagonal)
            u, _, flag, info = self._daqp.solve(hessian, linear, a, upper, lower, warm, **_DAQP_SETTINGS)
            if int(flag) == _OVERDETERMINED_START:  # a hint DAQP cannot start from (dependent rows): from scratch
                u, _, flag, info = self._daqp.solve(hessian, linear, a, upper, lower, sense, **_DAQP_SETTINGS)
        except Exception as exc:  # a solver failure is a status, never an exception
            return QPSolution("solver_error", f"daqp: {exc}", None, 0, time.perf_counter() - t0)
        if int(flag) == _CYCLING:
            peer = ClarabelQP().solve(qp)
            return replace(peer, solver_status=f"DAQP exit flag {_CYCLING} (cycling) after {int(info['iterations'])} iterations; "
                                               f"{peer.solver_status} by clarabel", solve_time_s=time.perf_counter() - t0)
        status = _DAQP_STATUS.get(int(flag), "solver_error")
        lam = np.asarray(info["lam"], np.float64)
        box = lam[:n]
        y = _apply_blocks(blocks, np.asarray(u, np.float64)[:n]) if status == "optimal" else None
        eq_dual = qp.penalty_dual(y) if n_s else lam[n:n + n_eq]
        dual = np.concatenate([eq_dual, -lam[n + n_eq:], np.maximum(box, 0.0), np.maximum(-box, 0.0)])
        return QPSolution(status, f"DAQP exit flag {int(flag)}", y, int(info["iterations"]), time.perf_counter() - t0, dual)


def _block_diagonal(blocks: np.ndarray) -> np.ndarray:
    """(b f, b f) the block-diagonal matrix of ``blocks`` (b, f, f) (scipy's block_diag takes 0.8 ms for 19 blocks)."""
    b, f = blocks.shape[0], blocks.shape[2]
    out = np.zeros((b, f, b, f))
    out[np.arange(b), :, np.arange(b), :] = blocks
    return out.reshape(b * f, b * f)


def _apply_blocks(blocks: np.ndarray, u: np.ndarray) -> np.ndarray:
    """(n,) R^-1 u of the block-diagonal R^-1 with ``blocks`` (b, f, f)."""
    b, f = blocks.shape[0], blocks.shape[2]
    return np.matmul(blocks, u.reshape(b, f, 1)).reshape(-1)


def inverse_root(hessian: np.ndarray) -> np.ndarray:
    """(n, n) R^-1, upper triangular, of the positive definite ``hessian`` = R^T R."""
    lower = np.linalg.cholesky(hessian)  # H = L L^T: R = L^T
    return scipy.linalg.solve_triangular(lower, np.eye(len(hessian)), lower=True).T


BACKENDS = {"daqp": DaqpQP, "clarabel": ClarabelQP, "cvxpy": CvxpyQP}
"""QP backends by name."""
