"""NLP backends for the swing problem: SLSQP (dense, SciPy), SNOPT / IPOPT through Drake, IPOPT through CasADi.

Measured choice: see docs/solver_choice.md (``DEFAULT_BACKEND``).

Every backend has the signature of :func:`~swingopt.stages.offline.solver.solve_swing`
``(problem, x0, max_iterations, tolerance, progress_every) -> SolveResult`` and is fed
the problem's exact torch gradients and Jacobians (no finite differences).

The sparse backends (``snopt``, ``ipopt``, ``casadi_ipopt``) share :class:`_SparseNLP`
(Drake: one ``MathematicalProgram``; CasADi: ``nlpsol`` with ``Callback``s that declare
their Jacobian sparsity):

* the joint position / velocity limits (Eq. 12, linear in x) become one sparse
  ``LinearConstraint`` (the solvers never re-evaluate them);
* the hit-pose equality (Eq. 10) and the remaining nonlinear inequality families (the sole
  band of Eq. 11, and ZMP / collision when switched on) are two Python constraints on all
  of x, each with its *gradient sparsity pattern* set, so that the solver stores and
  factorises only the structurally non-zero Jacobian entries (a sole row touches the
  root and one leg, and only the spline coefficients whose basis is non-zero at its grid
  time; a hit row touches one DoF and t_h). The pattern is the union of the non-zeros at
  x0 and at two perturbed points; an entry outside it at a later iterate is reported
  once in the log (it would be dropped);
* the objective (Eq. 9) is a Python cost; the bound on t_h a bounding box.

All families are evaluated once per x (:class:`~swingopt.stages.offline.solver._Cache`).
Progress (evaluation count, objective, racket speed, worst violation) is logged every
``progress_every`` evaluations, since Drake exposes no per-iteration callback for SNOPT;
the iteration count is read from the solver's print / output file afterwards.
"""

from __future__ import annotations

import logging
import os
import re
import tempfile
import time
from collections.abc import Callable

import numpy as np

from swingopt.stages.offline.problem import SwingProblem
from swingopt.stages.offline.solver import SolveResult, _Cache, solve_swing, worst_violation

log = logging.getLogger("swingopt")

LINEAR_FAMILIES = ("joint_position", "joint_velocity")


class _SparseNLP:
    """The swing problem as ``lb <= g(x) <= ub`` with sparse Jacobian patterns (solver-independent).

    Rows: the hit-pose equality (K), the nonlinear inequality families (two-sided bands
    merged into one ranged row), and the linear joint-limit rows ``lin_lo <= A x <= lin_hi``.
    """

    def __init__(self, problem: SwingProblem, x0: np.ndarray, progress_every: int) -> None:
        from scipy.sparse import csc_matrix

        self.problem, self.cache = problem, _Cache(problem)
        self.progress_every = max(1, int(progress_every))
        self.n_fun, self.fun_time, self.n_eval = 0, 0.0, 0
        self._f_x, self._f = None, None
        self.history: list[tuple[int, float, float, float]] = []
        self._warned = False
        n = problem.n_x
        self.t_bounds = problem.s.hit_time_bounds
        lo, hi = self.t_bounds

        # Linear families: A x + b >= 0; a band pair becomes -b_i <= a_i x <= b_j.
        lin = problem.linear(np.zeros(n))
        a = np.concatenate([f.jac for f in lin], 0)
        b = np.concatenate([f.values for f in lin])
        x_check = np.asarray(x0, float)
        lin0 = np.concatenate([f.values for f in problem.linear(x_check)])
        assert np.allclose(a @ x_check + b, lin0, atol=1e-9), "joint limit families are not linear"
        keep, width = _ranged_rows(a, [b])
        self.a_lin = csc_matrix(a[keep])
        self.lin_lo, self.lin_hi = -b[keep], -b[keep] + width

        # Sparsity patterns of the nonlinear families: union of the non-zeros at three points.
        rng = np.random.default_rng(0)
        points = [x_check]
        for _ in range(2):
            xp = x_check + 1e-2 * rng.standard_normal(n)
            xp[-1] = np.clip(x_check[-1] + 0.05 * rng.standard_normal(), lo, hi)
            points.append(xp)
        eq_mask, in_mask, in_vals, jn0 = None, None, [], None
        eq0, ineq0 = _Cache(problem).get(x_check)
        for xp in points:
            eq, ineq = _Cache(problem).get(xp)
            vn, jn = self._nonlinear(ineq)
            in_vals.append(vn)
            eq_mask = (eq.jac != 0) if eq_mask is None else eq_mask | (eq.jac != 0)
            in_mask = (jn != 0) if in_mask is None else in_mask | (jn != 0)
            jn0 = jn if jn0 is None else jn0
        if hasattr(problem, "structural_pattern") and in_mask is not None and in_mask.size:
            in_mask = in_mask | problem.structural_pattern(ineq0)  # rows that are zero at the sampled points (capped distances)
        # Two-sided bands: rows i, j with c_j = S - c_i (S constant) become one row 0 <= c_i <= S.
        self.in_keep, self.in_hi = _ranged_rows(jn0, in_vals)
        self.eq_mask, self.in_mask = eq_mask, in_mask[self.in_keep]
        # row keys (family, grid time, label): map multipliers between re-solves whose grids differ
        in_keys = [(f.name, round(float(t), 9), lab) for f in ineq0 if f.name not in LINEAR_FAMILIES for t, lab in zip(f.times, f.labels)]
        self.row_keys = ([("hit_pose", float("nan"), lab) for lab in eq0.labels] + [in_keys[i] for i in self.in_keep]
                         + [("linear", float("nan"), str(i)) for i in range(len(keep))])
        self.nnz = int(eq_mask.sum() + self.in_mask.sum() + self.a_lin.nnz)
        self.n_rows = eq_mask.shape[0] + len(self.in_keep) + len(keep)
        log.info("sparse NLP: %d variables, %d rows (%d hit, %d nonlinear, %d linear), %d Jacobian non-zeros (%.1f %%)",
                 n, self.n_rows, eq_mask.shape[0], len(self.in_keep), len(keep), self.nnz,
                 100.0 * self.nnz / (self.n_rows * n))

    # ------------------------------------------------------------------ evaluation
    @staticmethod
    def _nonlinear(ineq) -> tuple[np.ndarray, np.ndarray]:
        fams = [f for f in ineq if f.name not in LINEAR_FAMILIES]
        if not fams:
            return np.zeros(0), np.zeros((0, 0))
        return np.concatenate([f.values for f in fams]), np.concatenate([f.jac for f in fams], 0)

    def _families(self, x: np.ndarray):
        n_before = self.cache.n_jac
        eq, ineq = self.cache.get(x)
        if self.cache.n_jac != n_before:
            self.n_eval += 1
            if self.n_eval % self.progress_every == 0:
                self.report(x, f"eval {self.n_eval:4d}")
        return eq, ineq

    def _check(self, jac: np.ndarray, mask: np.ndarray, name: str) -> None:
        if not self._warned and np.any(np.abs(jac[~mask]) > 1e-12):
            self._warned = True
            log.warning("%s: Jacobian entry outside the sparsity pattern (max %.2e); it is dropped",
                        name, float(np.abs(jac[~mask]).max()))

    def eq_values(self, x):
        """Hit-pose values (K,) and dense Jacobian."""
        eq, _ = self._families(x)
        self._check(eq.jac, self.eq_mask, "hit_pose")
        return eq.values, eq.jac

    def in_values(self, x):
        """Kept nonlinear inequality rows (lower bound 0, upper bound ``in_hi``) and dense Jacobian."""
        v, j = self._nonlinear(self._families(x)[1])
        v, j = v[self.in_keep], j[self.in_keep]
        self._check(j, self.in_mask, "inequalities")
        return v, j

    def cost(self, x):
        """Objective (1,) and gradient (1, n_x), cached per x."""
        x = np.asarray(x, float)
        if self._f_x is None or not np.array_equal(x, self._f_x):
            t0 = time.perf_counter()
            f, g = self.problem.objective(x)
            self.n_fun += 1
            self.fun_time += time.perf_counter() - t0
            self._f_x, self._f = np.array(x, copy=True), (np.array([f]), g.reshape(1, -1))
        return self._f

    def report(self, x: np.ndarray, tag: str) -> tuple[float, float, float]:
        p = self.problem
        eq, ineq = self.cache.get(x)
        viol, where = worst_violation(eq, ineq)
        z, t_h = p.unpack(x)
        speed = float(p.racket_normal_speed(p.elim.control_points(z), t_h.reshape(1))[0])
        f, _ = p.objective(x)
        self.history.append((self.n_eval, f, speed, viol))
        log.info("offline %s  f %+.5f  speed %6.2f m/s  t_h %.3f s  worst violation %.2e (%s)",
                 tag, f, speed, float(t_h), viol, where)
        return f, speed, viol


def _drake_program(nlp: _SparseNLP, x0: np.ndarray):
    """A Drake ``MathematicalProgram`` of ``nlp``: Python constraints with sparsity patterns."""
    from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
    from pydrake.solvers import MathematicalProgram

    n = nlp.problem.n_x
    eye = np.eye(n)

    def wrap(fn: Callable, scalar: bool = False) -> Callable:
        def f(xa):
            if xa.dtype == object:
                xv = ExtractValue(xa).reshape(-1)
                dx = ExtractGradient(xa)
                v, j = fn(xv)
                if not (dx.shape == eye.shape and np.array_equal(dx, eye)):
                    j = j @ dx
                out = InitializeAutoDiff(v, j).reshape(-1)
                return out[0] if scalar else out
            v, _ = fn(np.asarray(xa, float))
            return v[0] if scalar else v

        return f

    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(n, "x")
    prog.AddBoundingBoxConstraint(*nlp.t_bounds, x[-1])
    prog.AddLinearConstraint(nlp.a_lin, nlp.lin_lo, nlp.lin_hi, x)
    k = nlp.eq_mask.shape[0]
    c_eq = prog.AddConstraint(wrap(nlp.eq_values), np.zeros(k), np.zeros(k), x, "hit_pose")
    c_eq.evaluator().SetGradientSparsityPattern(_pattern(nlp.eq_mask))
    if len(nlp.in_keep):
        c_in = prog.AddConstraint(wrap(nlp.in_values), np.zeros(len(nlp.in_keep)), nlp.in_hi, x, "nonlinear_inequalities")
        c_in.evaluator().SetGradientSparsityPattern(_pattern(nlp.in_mask))
    prog.AddCost(wrap(nlp.cost, scalar=True), x)
    prog.SetInitialGuess(x, np.asarray(x0, float))
    return prog, x


def _pattern(mask: np.ndarray) -> list[tuple[int, int]]:
    rows, cols = np.nonzero(mask)
    return list(zip(rows.tolist(), cols.tolist()))


def _ranged_rows(jac: np.ndarray, values: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Pair rows i < j with jac_j = -jac_i and c_i + c_j the same at every sample (one band).

    Returns the rows to keep and, per kept row, the constant upper bound S = c_i + c_j of
    c_i (inf for unpaired rows), so that ``c_i >= 0, c_j >= 0`` is ``0 <= c_i <= S``.
    """
    first: dict[bytes, int] = {}
    partner = np.full(jac.shape[0], -1)
    for i, row in enumerate(jac + 0.0):  # + 0.0 maps -0.0 to 0.0
        key = row.tobytes()
        neg = (-row + 0.0).tobytes()
        if neg in first and partner[first[neg]] < 0 and np.any(row != 0):
            partner[first[neg]] = i
            partner[i] = first.pop(neg)
        else:
            first.setdefault(key, i)
    keep, width = [], []
    for i in range(jac.shape[0]):
        j = partner[i]
        if j >= 0 and j < i:
            continue
        if j >= 0:
            sums = [v[i] + v[j] for v in values]
            if max(sums) - min(sums) <= 1e-12 * max(1.0, abs(sums[0])) and sums[0] >= 0:
                keep.append(i)
                width.append(sums[0])
                continue
            keep.append(j)
            width.append(np.inf)
        keep.append(i)
        width.append(np.inf)
    order = np.argsort(keep)
    return np.asarray(keep)[order], np.asarray(width, float)[order]


def _solve_drake(problem: SwingProblem, x0: np.ndarray, solver, options: dict, log_key: str, progress_every: int):
    """Build the sparse program, solve it with a Drake solver and the given options.

    ``log_key`` names the option that takes the solver's output file; its text is returned
    (for the iteration count) and the file removed.

    Returns:
        (nlp, result, x, wall time [s], output-file text).
    """
    from pydrake.solvers import SolverOptions

    t0 = time.perf_counter()
    nlp = _SparseNLP(problem, x0, progress_every)
    prog, xvar = _drake_program(nlp, x0)
    opts = SolverOptions()
    fd, out_file = tempfile.mkstemp(suffix=".solver.txt")
    os.close(fd)
    sid = solver.solver_id()
    for key, val in {**options, log_key: out_file}.items():
        opts.SetOption(sid, key, val)
    try:
        res = solver.Solve(prog, np.asarray(x0, float), opts)
        wall = time.perf_counter() - t0
        with open(out_file, errors="replace") as fh:
            text = fh.read()
    finally:
        os.unlink(out_file)
    x = np.asarray(res.GetSolution(xvar), float)
    nlp.report(x, "final")
    return nlp, res, x, wall, text


def _last_int(text: str, pattern: str) -> int:
    found = re.findall(pattern, text)
    return int(found[-1]) if found else -1


def solve_swing_snopt(problem: SwingProblem, x0: np.ndarray, max_iterations: int = 200, tolerance: float = 1e-6,
                      progress_every: int = 10, options: dict | None = None) -> SolveResult:
    """SNOPT (sparse SQP, quasi-Newton Hessian) through Drake; ``tolerance`` sets the major
    feasibility and optimality tolerances."""
    from pydrake.solvers import SnoptSolver

    opts = {"Major feasibility tolerance": tolerance, "Major optimality tolerance": tolerance,
            "Major iterations limit": int(max_iterations), "Iterations limit": 100000,
            "Superbasics limit": problem.n_x + 1, **(options or {})}
    nlp, res, x, wall, text = _solve_drake(problem, x0, SnoptSolver(), opts, "Print file", progress_every)
    its = _last_int(text, r"No\. of major iterations\s+(\d+)")
    info = res.get_solver_details().info
    # SNOPT info 1: optimality conditions satisfied; 3: requested accuracy could not be achieved.
    return SolveResult(x, bool(res.is_success()), f"SNOPT info {info} ({res.get_solution_result()})", its, wall,
                       nlp.n_fun, nlp.cache.n_jac, nlp.fun_time, nlp.cache.jac_time, nlp.history)


def solve_swing_ipopt(problem: SwingProblem, x0: np.ndarray, max_iterations: int = 200, tolerance: float = 1e-6,
                      progress_every: int = 10, options: dict | None = None) -> SolveResult:
    """IPOPT (interior point, L-BFGS Hessian) through Drake; ``tolerance`` sets ``tol`` and
    ``constr_viol_tol``."""
    from pydrake.solvers import IpoptSolver

    opts = {"tol": tolerance, "constr_viol_tol": tolerance, "acceptable_tol": 10 * tolerance,
            "max_iter": int(max_iterations), "hessian_approximation": "limited-memory",
            "print_level": 0, "file_print_level": 3, **(options or {})}
    nlp, res, x, wall, text = _solve_drake(problem, x0, IpoptSolver(), opts, "output_file", progress_every)
    its = _last_int(text, r"Number of Iterations\.+:\s+(\d+)")
    return SolveResult(x, bool(res.is_success()), f"IPOPT status {res.get_solver_details().status} ({res.get_solution_result()})",
                       its, wall, nlp.n_fun, nlp.cache.n_jac, nlp.fun_time, nlp.cache.jac_time, nlp.history)


def _casadi_function(name: str, fn: Callable, n: int, m: int, mask: np.ndarray):
    """A ``casadi.Callback`` x (n,) -> fn(x)[0] (m,) whose Jacobian is fn(x)[1] on the pattern ``mask``."""
    import casadi as ca
    from scipy.sparse import csc_matrix

    pat = csc_matrix(mask.astype(float))
    pat.sort_indices()
    sp = ca.Sparsity(m, n, pat.indptr.tolist(), pat.indices.tolist())
    mask_t = mask.T  # CCS order of J = row-major order of J^T

    class Jac(ca.Callback):
        def __init__(self, jname, opts):
            ca.Callback.__init__(self)
            self.construct(jname, opts)

        def get_n_in(self):
            return 2

        def get_n_out(self):
            return 1

        def get_sparsity_in(self, i):
            return ca.Sparsity.dense(n, 1) if i == 0 else ca.Sparsity.dense(m, 1)

        def get_sparsity_out(self, i):
            return sp

        def eval(self, arg):
            _, j = fn(np.asarray(arg[0], float).reshape(-1))
            return [ca.DM(sp, j.T[mask_t])]

    class Fun(ca.Callback):
        def __init__(self):
            ca.Callback.__init__(self)
            self.construct(name, {})

        def get_n_in(self):
            return 1

        def get_n_out(self):
            return 1

        def get_sparsity_in(self, i):
            return ca.Sparsity.dense(n, 1)

        def get_sparsity_out(self, i):
            return ca.Sparsity.dense(m, 1)

        def eval(self, arg):
            v, _ = fn(np.asarray(arg[0], float).reshape(-1))
            return [ca.DM(v)]

        def has_jacobian(self):
            return True

        def has_jac_sparsity(self, oind, iind):
            return True

        def get_jac_sparsity(self, oind, iind, symmetric):
            return sp

        def get_jacobian(self, jname, inames, onames, opts):
            self._jac = Jac(jname, opts)  # keep a reference: casadi does not own Python callbacks
            return self._jac

    return Fun()


def solve_swing_casadi_ipopt(problem: SwingProblem, x0: np.ndarray, max_iterations: int = 200, tolerance: float = 1e-6,
                             progress_every: int = 10, options: dict | None = None, warm: dict | None = None) -> SolveResult:
    """IPOPT (interior point, L-BFGS Hessian, MUMPS) through CasADi's ``nlpsol`` with Python callbacks.

    ``warm``: the :attr:`SolveResult.duals` of a previous solve of the same problem on another
    grid. Its multipliers are mapped onto this problem's rows by key (rows new to this grid
    start at 0) and IPOPT starts from them (``warm_start_init_point``, small ``mu_init``).
    """
    import casadi as ca

    t0 = time.perf_counter()
    nlp = _SparseNLP(problem, x0, progress_every)
    n = problem.n_x
    n_eq, n_in = nlp.eq_mask.shape[0], len(nlp.in_keep)

    def nonlinear(x):
        ve, je = nlp.eq_values(x)
        if not n_in:
            return ve, je
        vi, ji = nlp.in_values(x)
        return np.r_[ve, vi], np.vstack([je, ji])

    g_nl = _casadi_function("g_nl", nonlinear, n, n_eq + n_in, np.vstack([nlp.eq_mask, nlp.in_mask]) if n_in else nlp.eq_mask)
    f_cb = _casadi_function("f", nlp.cost, n, 1, np.ones((1, n), bool))
    a = nlp.a_lin.tocsc()
    a.sort_indices()
    a_dm = ca.DM(ca.Sparsity(a.shape[0], n, a.indptr.tolist(), a.indices.tolist()), a.data)
    xs = ca.MX.sym("x", n)
    g = ca.vertcat(g_nl(xs), ca.mtimes(a_dm, xs))
    opts = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": tolerance,
            "ipopt.constr_viol_tol": tolerance, "ipopt.acceptable_tol": 10 * tolerance,
            "ipopt.max_iter": int(max_iterations), "ipopt.hessian_approximation": "limited-memory",
            "ipopt.linear_solver": "mumps", **{f"ipopt.{k}": v for k, v in (options or {}).items()}}
    solver = ca.nlpsol("swing", "ipopt", {"x": xs, "f": f_cb(xs), "g": g}, opts)
    lbx, ubx = np.full(n, -np.inf), np.full(n, np.inf)
    lbx[-1], ubx[-1] = nlp.t_bounds
    lbg = np.r_[np.zeros(n_eq + n_in), nlp.lin_lo]
    ubg = np.r_[np.zeros(n_eq), nlp.in_hi, nlp.lin_hi]
    args = {"x0": np.asarray(x0, float), "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}
    if warm is not None:
        old = dict(zip(map(_key_id, warm["keys"]), warm["lam_g"]))
        args["lam_g0"] = np.array([old.get(_key_id(k), 0.0) for k in nlp.row_keys])
        args["lam_x0"] = np.asarray(warm["lam_x"], float)
    sol = solver(**args)
    wall = time.perf_counter() - t0
    stats = solver.stats()
    x = np.asarray(sol["x"], float).reshape(-1)
    nlp.report(x, "final")
    duals = {"keys": nlp.row_keys, "lam_g": np.asarray(sol["lam_g"], float).reshape(-1), "lam_x": np.asarray(sol["lam_x"], float).reshape(-1)}
    return SolveResult(x, bool(stats["success"]), f"IPOPT (casadi) {stats['return_status']}", int(stats["iter_count"]),
                       wall, nlp.n_fun, nlp.cache.n_jac, nlp.fun_time, nlp.cache.jac_time, nlp.history, duals)


def _key_id(key: tuple) -> tuple:
    """A hashable row key with NaN times made comparable."""
    name, t, label = key
    return (name, None if t != t else t, label)


#: IPOPT options for a re-solve that starts from the previous solve's primal and dual point.
IPOPT_WARM_START = {"warm_start_init_point": "yes", "mu_init": 1e-6, "warm_start_bound_push": 1e-9,
                    "warm_start_slack_bound_push": 1e-9, "warm_start_mult_bound_push": 1e-9}


BACKENDS: dict[str, Callable[..., SolveResult]] = {
    "slsqp": solve_swing,
    "snopt": solve_swing_snopt,
    "ipopt": solve_swing_ipopt,
    "casadi_ipopt": solve_swing_casadi_ipopt,
}

#: The backend chosen by measurement (docs/solver_choice.md, benchmarks/solver_choice.py).
DEFAULT_BACKEND = "casadi_ipopt"

_OPTIMALITY_OPTION = {"snopt": "Major optimality tolerance", "ipopt": "tol", "casadi_ipopt": "tol"}


def optimality_options(backend: str, tolerance: float | None) -> dict:
    """Keyword arguments that set ``backend``'s optimality tolerance alone (feasibility unchanged);
    empty for ``tolerance=None`` or a backend without a separate one (SLSQP)."""
    if tolerance is None or backend not in _OPTIMALITY_OPTION:
        return {}
    return {"options": {_OPTIMALITY_OPTION[backend]: float(tolerance)}}
