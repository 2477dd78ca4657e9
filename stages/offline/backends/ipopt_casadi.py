"""IPOPT (interior point, L-BFGS Hessian, MUMPS) through CasADi's ``nlpsol`` with Python callbacks: backend
``casadi_ipopt``, the default (docs/solver_choice.md). It supports a warm start from a previous solve's
primal-dual point."""

from __future__ import annotations

import time
from collections.abc import Callable

import casadi as ca
import numpy as np
from scipy.sparse import csc_matrix

from swingopt.stages.offline.backends.common import Backend, SolveOptions, SolveResult, WarmStart
from swingopt.stages.offline.backends.sparse import SparseNLP, key_id
from swingopt.stages.offline.backends.stall import StallMonitor
from swingopt.stages.offline.problem import SwingProblem

IPOPT_WARM_START = {"warm_start_init_point": "yes", "mu_init": 1e-6, "warm_start_bound_push": 1e-9,
                    "warm_start_slack_bound_push": 1e-9, "warm_start_mult_bound_push": 1e-9}
"""IPOPT options for a re-solve that starts from the previous solve's primal and dual point."""


class _Jacobian(ca.Callback):
    """The Jacobian callback of :func:`casadi_function`: fn(x)[1] on the pattern ``sp``, written straight into
    CasADi's output buffer (``eval_buffer``: no DM is built per call)."""

    def __init__(self, name: str, opts: dict, fn: Callable, n: int, m: int, sp, mask_t: np.ndarray) -> None:
        ca.Callback.__init__(self)
        self.fn, self.n, self.m, self.sp, self.mask_t = fn, n, m, sp, mask_t
        self.construct(name, opts)

    def get_n_in(self):
        return 2

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self.n, 1) if i == 0 else ca.Sparsity.dense(self.m, 1)

    def get_sparsity_out(self, i):
        return self.sp

    def has_eval_buffer(self):
        return True

    def eval_buffer(self, arg, res):
        _, j = self.fn(np.frombuffer(arg[0], dtype=np.float64).copy())
        np.frombuffer(res[0], dtype=np.float64)[:] = j.T[self.mask_t]
        return 0


class _Function(ca.Callback):
    """A ``casadi.Callback`` x (n,) -> fn(x)[0] (m,) whose Jacobian is fn(x)[1] on a sparsity pattern."""

    def __init__(self, name: str, fn: Callable, n: int, m: int, mask: np.ndarray) -> None:
        ca.Callback.__init__(self)
        pat = csc_matrix(mask.astype(float))
        pat.sort_indices()
        self.sp = ca.Sparsity(m, n, pat.indptr.tolist(), pat.indices.tolist())
        self.fn, self.n, self.m, self.mask_t = fn, n, m, mask.T  # CCS order of J = row-major order of J^T
        self.construct(name, {})

    def get_n_in(self):
        return 1

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self.n, 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(self.m, 1)

    def has_eval_buffer(self):
        return True

    def eval_buffer(self, arg, res):
        v, _ = self.fn(np.frombuffer(arg[0], dtype=np.float64).copy())
        np.frombuffer(res[0], dtype=np.float64)[:] = v
        return 0

    def has_jacobian(self):
        return True

    def has_jac_sparsity(self, oind, iind):
        return True

    def get_jac_sparsity(self, oind, iind, symmetric):
        return self.sp

    def get_jacobian(self, jname, inames, onames, opts):
        self._jac = _Jacobian(jname, opts, self.fn, self.n, self.m, self.sp, self.mask_t)  # keep a reference: casadi does not own it
        return self._jac


class _Iterates(ca.Callback):
    """IPOPT's per-iteration callback (``iteration_callback``): hands each accepted iterate to a
    :class:`~.stall.StallMonitor` and asks IPOPT to stop (``User_Requested_Stop``) once it has stalled."""

    def __init__(self, monitor: StallMonitor, n: int, m: int) -> None:
        ca.Callback.__init__(self)
        self.monitor, self.n, self.m = monitor, n, m
        self.construct("stall", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "stop"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.n)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.m)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        x, f, g, lam_x, lam_g = (np.asarray(arg[ca.nlpsol_out().index(k)], float).reshape(-1) for k in ("x", "f", "g", "lam_x", "lam_g"))
        return [1 if self.monitor.update(x, float(f[0]), g, lam_g, lam_x) else 0]


class CasadiIpoptBackend(Backend):
    """``tolerance`` sets ``tol`` and ``constr_viol_tol`` (``tol``: ``optimality_tolerance`` where given).

    ``warm``: a previous solve's point on another grid. Its multipliers are mapped onto this
    problem's rows by key (rows new to this grid start at 0) and IPOPT starts from them
    (:data:`IPOPT_WARM_START`: ``warm_start_init_point``, small ``mu_init``).
    """

    name = "casadi_ipopt"
    supports_warm_start = True
    supports_stall = True

    def solve(self, problem: SwingProblem, x0: np.ndarray, options: SolveOptions, warm: WarmStart | None = None) -> SolveResult:
        t0 = time.perf_counter()
        nlp = SparseNLP(problem, x0, options.progress_every, options.on_progress)
        graph, callbacks = self._graph(nlp)
        args = self._arguments(nlp, x0, warm)
        opts = self._options(options, warm)
        monitor = None
        if options.stall_iterations is not None:
            monitor = StallMonitor(options.stall_iterations, options.stall_tolerance, options.tolerance, args["lbg"], args["ubg"],
                                   args["lbx"], args["ubx"])
            opts["iteration_callback"] = _Iterates(monitor, len(x0), len(args["lbg"]))  # held by opts until the return
        solver = ca.nlpsol("swing", "ipopt", graph, opts)
        sol = solver(**args)
        del callbacks  # held until here: casadi does not own Python callbacks
        wall = time.perf_counter() - t0
        stats = solver.stats()
        x, lam_g, lam_x, success, status = outcome(sol, stats, monitor)
        nlp.report(x, "final")
        point = WarmStart(nlp.row_keys, lam_g, lam_x)
        return SolveResult(self.name, x, success, status, int(stats["iter_count"]),
                           wall, nlp.n_fun, nlp.cache.n_jac, nlp.fun_time, nlp.cache.jac_time, nlp.history, point)

    @staticmethod
    def _graph(nlp: SparseNLP) -> tuple[dict, tuple[_Function, _Function]]:
        """{x, f, g}: the callbacks (equalities and nonlinear rows, objective) and the linear block; and the callbacks."""
        n = nlp.problem.n_x
        n_eq, n_in = nlp.eq_mask.shape[0], len(nlp.in_keep)

        def nonlinear(x):
            ve, je = nlp.eq_values(x)
            if not n_in:
                return ve, je
            vi, ji = nlp.in_values(x)
            return np.r_[ve, vi], np.vstack([je, ji])

        g_nl = _Function("g_nl", nonlinear, n, n_eq + n_in, np.vstack([nlp.eq_mask, nlp.in_mask]) if n_in else nlp.eq_mask)
        f_cb = _Function("f", nlp.cost, n, 1, np.ones((1, n), bool))
        a = nlp.a_lin.tocsc()
        a.sort_indices()
        a_dm = ca.DM(ca.Sparsity(a.shape[0], n, a.indptr.tolist(), a.indices.tolist()), a.data)
        xs = ca.MX.sym("x", n)
        return {"x": xs, "f": f_cb(xs), "g": ca.vertcat(g_nl(xs), ca.mtimes(a_dm, xs))}, (g_nl, f_cb)

    @staticmethod
    def _options(options: SolveOptions, warm: WarmStart | None) -> dict:
        ipopt = {**(IPOPT_WARM_START if warm is not None else {})}
        if options.optimality_tolerance is not None:
            ipopt["tol"] = float(options.optimality_tolerance)
        return {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": options.tolerance,
                "ipopt.constr_viol_tol": options.tolerance, "ipopt.acceptable_tol": 10 * options.tolerance,
                "ipopt.max_iter": int(options.max_iterations), "ipopt.hessian_approximation": "limited-memory",
                "ipopt.linear_solver": "mumps", **{f"ipopt.{k}": v for k, v in ipopt.items()}}

    @staticmethod
    def _arguments(nlp: SparseNLP, x0: np.ndarray, warm: WarmStart | None) -> dict:
        n = nlp.problem.n_x
        n_eq, n_in = nlp.eq_mask.shape[0], len(nlp.in_keep)
        lbx, ubx = np.full(n, -np.inf), np.full(n, np.inf)
        lbx[-1], ubx[-1] = nlp.t_bounds
        args = {"x0": np.asarray(x0, float), "lbx": lbx, "ubx": ubx, "lbg": np.r_[np.zeros(n_eq + n_in), nlp.lin_lo],
                "ubg": np.r_[np.zeros(n_eq), nlp.in_hi, nlp.lin_hi]}
        if warm is not None:
            old = dict(zip(map(key_id, warm.keys), warm.lam_g))
            args["lam_g0"] = np.array([old.get(key_id(k), 0.0) for k in nlp.row_keys])
            args["lam_x0"] = np.asarray(warm.lam_x, float)
        return args


def outcome(sol: dict, stats: dict, monitor: StallMonitor | None) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool, str]:
    """(x, lam_g, lam_x, success, status) of a solve: IPOPT's own point and verdict, or, where ``monitor`` stopped it
    (:mod:`.stall`), the best feasible iterate, with success and a status that says so."""
    if monitor is not None and monitor.stalled and monitor.best is not None:
        best = monitor.best
        return best.x, best.lam_g, best.lam_x, True, (
            f"IPOPT (casadi) stalled: the objective within {monitor.tolerance:.0e} over {monitor.window} iterations, "
            f"the best feasible iterate ({best.iteration}, violation {best.violation:.1e}) returned")
    flat = [np.asarray(sol[k], float).reshape(-1) for k in ("x", "lam_g", "lam_x")]
    return flat[0], flat[1], flat[2], bool(stats["success"]), f"IPOPT (casadi) {stats['return_status']}"


BACKEND = CasadiIpoptBackend()
