"""SciPy's SLSQP (a dense SQP with BFGS Hessian updates): backend ``slsqp``.

Objective and gradient come from :meth:`SwingProblem.objective`, each constraint family's
values and Jacobian from one evaluation per iterate (:class:`~.common.FamilyCache`: SciPy asks
for them separately). Progress (iteration, objective, racket speed, worst violation) goes to the log.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.optimize import minimize

from swingopt.stages.offline.backends.common import Backend, FamilyCache, SolveOptions, SolveResult, WarmStart, progress
from swingopt.stages.offline.problem import SwingProblem


class SlsqpBackend(Backend):
    """``tolerance`` is SLSQP's ``ftol`` (it has no separate optimality tolerance)."""

    name = "slsqp"

    def solve(self, problem: SwingProblem, x0: np.ndarray, options: SolveOptions, warm: WarmStart | None = None) -> SolveResult:
        cache = FamilyCache(problem)
        lo, hi = problem.settings.hit_time_bounds_s
        stats = {"n_fun": 0, "fun_time": 0.0, "it": 0}
        history: list[tuple[int, float, float, float]] = []

        def fun(x):
            t0 = time.perf_counter()
            f, g = problem.objective(x)
            stats["n_fun"] += 1
            stats["fun_time"] += time.perf_counter() - t0
            return f, g

        def callback(x):
            stats["it"] += 1
            progress(problem, cache, x, stats["it"], f"it {stats['it']:3d}", history, show=stats["it"] % options.progress_every == 0,
                     notify=options.on_progress)

        constraints = [{"type": "eq", "fun": lambda x: cache.get(x)[0].values, "jac": lambda x: cache.get(x)[0].jac},
                       {"type": "ineq", "fun": lambda x: np.concatenate([f.values for f in cache.get(x)[1]]),
                        "jac": lambda x: np.concatenate([f.jac for f in cache.get(x)[1]], 0)}]
        t0 = time.perf_counter()
        res = minimize(fun, x0, jac=True, method="SLSQP", bounds=[(None, None)] * problem.nz + [(lo, hi)], constraints=constraints,
                       callback=callback, options={"maxiter": options.max_iterations, "ftol": options.tolerance})
        return SolveResult(self.name, res.x, bool(res.success), str(res.message), int(res.nit), time.perf_counter() - t0, stats["n_fun"],
                           cache.n_jac, stats["fun_time"], cache.jac_time, history)


BACKEND = SlsqpBackend()
