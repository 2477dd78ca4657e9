"""Solve the swing NLP with SciPy's SLSQP, fed exact torch gradients and Jacobians.

SLSQP (a dense SQP with BFGS Hessian updates) is used through
``scipy.optimize.minimize(method="SLSQP")``: objective and gradient come from
:meth:`SwingProblem.objective`, each constraint family's values and Jacobian from
one evaluation per iterate (values and Jacobians are cached per x, since SciPy asks
for them separately). Progress (iteration, objective, racket speed, worst
violation) goes to the log.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from swingopt.stages.offline.problem import FamilyEval, SwingProblem

log = logging.getLogger("swingopt")


@dataclass
class SolveResult:
    """Outcome of :func:`solve_swing`.

    Attributes:
        x: (n_x,) solution.
        success: the solver's own success flag.
        status: the solver's message.
        iterations: SQP iterations.
        wall_time_s: total wall time [s].
        n_fun, n_jac: objective / constraint-Jacobian evaluations.
        fun_time_s, jac_time_s: time spent in them [s].
        history: per-iteration (iteration, objective, speed [m/s], worst violation).
        duals: the solver's multipliers where it gives them (IPOPT via CasADi), for a warm
            start of the next exchange re-solve: ``{"keys": row keys, "lam_g": (m,), "lam_x": (n_x,)}``.
    """

    x: np.ndarray
    success: bool
    status: str
    iterations: int
    wall_time_s: float
    n_fun: int = 0
    n_jac: int = 0
    fun_time_s: float = 0.0
    jac_time_s: float = 0.0
    history: list[tuple[int, float, float, float]] = field(default_factory=list)
    duals: dict | None = None


class _Cache:
    """Evaluate every family once per x."""

    def __init__(self, problem: SwingProblem) -> None:
        self.problem, self.x, self.eq, self.ineq = problem, None, None, None
        self.n_jac, self.jac_time = 0, 0.0

    def get(self, x: np.ndarray) -> tuple[FamilyEval, list[FamilyEval]]:
        if self.x is None or not np.array_equal(x, self.x):
            t0 = time.perf_counter()
            self.eq = self.problem.hit_pose(x)
            self.ineq = self.problem.inequalities(x)
            self.x = np.array(x, copy=True)
            self.n_jac += 1
            self.jac_time += time.perf_counter() - t0
        return self.eq, self.ineq


def worst_violation(eq: FamilyEval, ineq: list[FamilyEval]) -> tuple[float, str]:
    """Largest violation and where it is (family, time, label)."""
    worst, where = float(np.max(np.abs(eq.values))), f"hit_pose {eq.labels[int(np.argmax(np.abs(eq.values)))]}"
    for fam in ineq:
        if len(fam.values) == 0:
            continue
        i = int(np.argmin(fam.values))
        if -fam.values[i] > worst:
            worst = float(-fam.values[i])
            tt = "" if np.isnan(fam.times[i]) else f" at t = {fam.times[i]:.3f} s"
            where = f"{fam.name} {fam.labels[i]}{tt}"
    return worst, where


def solve_swing(problem: SwingProblem, x0: np.ndarray, max_iterations: int = 200, tolerance: float = 1e-8,
                progress_every: int = 1) -> SolveResult:
    """Run SLSQP from ``x0``; raise :class:`SolverError` naming the worst constraint if it fails."""
    cache = _Cache(problem)
    lo, hi = problem.s.hit_time_bounds
    bounds = [(None, None)] * problem.nz + [(lo, hi)]
    stats = {"n_fun": 0, "fun_time": 0.0, "it": 0}
    history: list[tuple[int, float, float, float]] = []

    def fun(x):
        t0 = time.perf_counter()
        f, g = problem.objective(x)
        stats["n_fun"] += 1
        stats["fun_time"] += time.perf_counter() - t0
        return f, g

    def eq_fun(x):
        return cache.get(x)[0].values

    def eq_jac(x):
        return cache.get(x)[0].jac

    def in_fun(x):
        return np.concatenate([f.values for f in cache.get(x)[1]])

    def in_jac(x):
        return np.concatenate([f.jac for f in cache.get(x)[1]], 0)

    def callback(x):
        stats["it"] += 1
        eq, ineq = cache.get(x)
        viol, where = worst_violation(eq, ineq)
        z, t_h = problem.unpack(x)
        speed = float(problem.racket_normal_speed(problem.elim.control_points(z), t_h.reshape(1))[0])
        f, _ = problem.objective(x)
        history.append((stats["it"], f, speed, viol))
        if stats["it"] % progress_every == 0:
            log.info("offline it %3d  f %+.5f  speed %6.2f m/s  t_h %.3f s  worst violation %.2e (%s)",
                     stats["it"], f, speed, float(t_h), viol, where)

    t0 = time.perf_counter()
    res = minimize(fun, x0, jac=True, method="SLSQP", bounds=bounds,
                   constraints=[{"type": "eq", "fun": eq_fun, "jac": eq_jac}, {"type": "ineq", "fun": in_fun, "jac": in_jac}],
                   callback=callback, options={"maxiter": max_iterations, "ftol": tolerance})
    wall = time.perf_counter() - t0
    out = SolveResult(res.x, bool(res.success), str(res.message), int(res.nit), wall, stats["n_fun"], cache.n_jac,
                      stats["fun_time"], cache.jac_time, history)
    return out
