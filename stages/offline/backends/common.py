"""The backend interface and what every backend shares: options, result, warm start, per-x cache, progress."""

from __future__ import annotations

import logging
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from swingopt.stages.offline.families.base import FamilyEval
from swingopt.stages.offline.problem import SwingProblem

log = logging.getLogger("swingopt")


@dataclass(frozen=True)
class SolveOptions:
    """What a solve is asked for (the same for every backend).

    Attributes:
        max_iterations: iteration cap (SLSQP / IPOPT iterations, SNOPT major iterations).
        tolerance: feasibility tolerance (and optimality, unless ``optimality_tolerance`` is set; SLSQP's ftol).
        optimality_tolerance: a separate optimality tolerance (None: ``tolerance``; SLSQP has none).
        progress_every: log progress every this many iterations / evaluations.
        on_progress: called with each progress record (count, objective, speed at t_h [m/s], worst violation), as
            often as the log line (None: not called); the exchange loop's progress bar.
        stall_iterations: end a solve whose objective has stayed within ``stall_tolerance`` over this many iterations
            at its best feasible iterate (:mod:`.stall`; None: never). Backends with ``supports_stall`` honour it.
        stall_tolerance: the relative objective band of ``stall_iterations``.
    """

    max_iterations: int
    tolerance: float
    optimality_tolerance: float | None
    progress_every: int
    on_progress: Callable[[tuple[int, float, float, float]], None] | None = None
    stall_iterations: int | None = None
    stall_tolerance: float = 1e-4


@dataclass(frozen=True)
class WarmStart:
    """A solve's primal-dual point, for a backend with ``supports_warm_start``.

    Attributes:
        keys: (m,) row keys (family, grid time, label), to map multipliers onto a re-solve whose grids differ.
        lam_g: (m,) constraint multipliers.
        lam_x: (n_x,) bound multipliers.
    """

    keys: list[tuple]
    lam_g: np.ndarray
    lam_x: np.ndarray


@dataclass
class SolveResult:
    """Outcome of one solve.

    Attributes:
        solver: the backend's name.
        x: (n_x,) solution.
        success: the solver's own success flag.
        status: the solver's message.
        iterations: iterations (-1: not reported).
        wall_time_s: total wall time [s].
        n_fun, n_jac: objective / constraint-Jacobian evaluations.
        fun_time_s, jac_time_s: time spent in them [s].
        history: per-iteration (iteration or evaluation, objective, speed [m/s], worst violation).
        warm_start: the primal-dual point where the backend gives one.
    """

    solver: str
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
    warm_start: WarmStart | None = None


class Backend(ABC):
    """An NLP solver for :class:`~swingopt.stages.offline.problem.SwingProblem`.

    Class attributes:
        name: the name in ``offline.solver`` / ``offline.refine_solver``.
        supports_warm_start: :meth:`solve` uses ``warm`` (a previous solve's primal-dual point).
        supports_stall: :meth:`solve` honours ``SolveOptions.stall_iterations`` (the others run to their own end).
    """

    name: ClassVar[str]
    supports_warm_start: ClassVar[bool] = False
    supports_stall: ClassVar[bool] = False

    @abstractmethod
    def solve(self, problem: SwingProblem, x0: np.ndarray, options: SolveOptions, warm: WarmStart | None = None) -> SolveResult:
        """Solve from ``x0`` (and ``warm`` where supported); never raises for a solve that merely fails
        (``success`` False and the solver's status)."""


class FamilyCache:
    """Evaluate every family once per x (solvers ask for values and Jacobians separately)."""

    def __init__(self, problem: SwingProblem) -> None:
        self.problem = problem
        self.x: np.ndarray | None = None
        self.eq: FamilyEval | None = None
        self.ineq: list[FamilyEval] = []
        self.n_jac, self.jac_time = 0, 0.0
        self.needed: dict[str, np.ndarray] | None = None
        """Per family, the rows the solve uses (the screened ones may be skipped: :meth:`SwingProblem.inequalities`)."""

    def get(self, x: np.ndarray) -> tuple[FamilyEval, list[FamilyEval]]:
        """The equality rows and the inequality families at x."""
        if self.x is None or not np.array_equal(x, self.x):
            t0 = time.perf_counter()
            self.eq = self.problem.equalities(x)
            self.ineq = self.problem.inequalities(x, self.needed)
            self.x = np.array(x, copy=True)
            self.n_jac += 1
            self.jac_time += time.perf_counter() - t0
        assert self.eq is not None
        return self.eq, self.ineq


def worst_violation(eq: FamilyEval, ineq: list[FamilyEval]) -> tuple[float, str]:
    """Largest violation and where it is (family, time, label)."""
    worst, where = float(np.max(np.abs(eq.values))), f"{eq.name} {eq.labels[int(np.argmax(np.abs(eq.values)))]}"
    for fam in ineq:
        if len(fam.values) == 0:
            continue
        i = int(np.argmin(fam.values))
        if -fam.values[i] > worst:
            worst = float(-fam.values[i])
            tt = "" if np.isnan(fam.times[i]) else f" at t = {fam.times[i]:.3f} s"
            where = f"{fam.name} {fam.labels[i]}{tt}"
    return worst, where


def progress(problem: SwingProblem, cache: FamilyCache, x: np.ndarray, count: int, tag: str,
             history: list[tuple[int, float, float, float]], show: bool = True,
             notify: Callable[[tuple[int, float, float, float]], None] | None = None) -> None:
    """Append (count, objective, speed at t_h, worst violation) at x to ``history`` and log it (when ``show``; then also
    ``notify`` it)."""
    eq, ineq = cache.get(x)
    viol, where = worst_violation(eq, ineq)
    speed = problem.speed_at_hit(x)
    f, _ = problem.objective(x)
    history.append((count, f, speed, viol))
    if show:
        log.info("offline %s  f %+.5f  speed %6.2f m/s  t_h %.3f s  worst violation %.2e (%s)",
                 tag, f, speed, float(problem.unpack(x)[1]), viol, where)
        if notify is not None:
            notify(history[-1])
