"""Solving the swing NLP: warm start, the band schedule, then the exchange loop of a semi-infinite program.

1. Warm start (:meth:`SwingProblem.start`): the minimum-jerk spline through the key poses, then
   each family's start (the soles restored by Gauss-Newton, the torque rows screened).
2. One solve per band of ``offline.band_schedule`` looser than ``offline.sole_band_m``, then at
   the configured band (``offline.solver``); these and the restarts from the start swing run with
   :attr:`SwingProblem.from_start` (with ``offline.collision_screen_start: false``, paper_cwc's, the collision
   rows are not screened there: :class:`Collision`).
3. Exchange (``offline.refinements`` rounds at most; ``offline.max_failed_rounds`` re-solves in a row without success end
   it early): the dense check (``offline.verify_rate_hz``)
   finds, per family, the times where its margin uses more than ``offline.refine_trigger`` of its
   tolerance, the rows left out but violated, and the constraints a family checks outside the NLP
   (collision pairs beyond the listed ones); they join that family's grid / rows and
   ``offline.refine_solver`` re-solves from the current point (warm-started from the previous
   primal-dual point where the backend supports it; from the point alone where constraints joined,
   and from the start swing where the point goes through one of them: :attr:`Family.crossed`).

Failed solves (decision, docs/offline.md "Failed solves"): a backend that raises is a
:class:`~swingopt.pipeline.errors.SolverError` naming it (exit 2, no artefact). A solve that
reports no success is logged as a warning with its own backend's name and status, and the loop
goes on from its point; the stage then decides on the dense check (:func:`solution_warnings`).
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator
from dataclasses import dataclass, field, replace

import numpy as np
from tqdm import tqdm

from swingopt.pipeline import interrupt
from swingopt.pipeline.errors import SolverError, SwingoptError
from swingopt.stages.offline.backends.common import Backend, SolveOptions, SolveResult
from swingopt.stages.offline.families.sole import Sole
from swingopt.stages.offline.problem import SwingProblem
from swingopt.stages.offline.verify import discover, missing_rows, violation_times

PROGRESS_EVERY = 10
"""Log the solver's progress every this many iterations / evaluations."""


@dataclass
class Solution:
    """The solves of one swing.

    Attributes:
        x: (n_x,) the final point.
        start: (n_x,) the warm start of the first solve (an exchange round that finds the swing through a constraint
            it adds re-solves from here).
        results: every solve in order (bands, then exchange rounds).
        warnings: one line per solve that did not report success.
    """

    x: np.ndarray
    start: np.ndarray
    results: list[SolveResult] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    @property
    def last(self) -> SolveResult:
        """The final solve (its backend's name pairs with its status)."""
        return self.results[-1]


def run_backend(backend: Backend, problem: SwingProblem, options: SolveOptions, solution: Solution, log: logging.Logger,
                what: str, warm: bool = False, bar: bool = False) -> np.ndarray:
    """One solve from ``solution.x`` (``warm``: and from the last solve's primal-dual point, where the backend
    supports it), recorded in ``solution``; returns its point. ``bar``: a tqdm bar (stderr) over the solve's
    evaluations, with the speed at t_h and the worst violation.

    Raises:
        SolverError: the backend raised (naming it and the exception).
    """
    point = solution.last.warm_start if warm and backend.supports_warm_start and solution.results else None
    with tqdm(desc=f"offline {what}", unit="eval", disable=not bar, leave=False, dynamic_ncols=True) as progress:

        def advance(record: tuple[int, float, float, float]) -> None:
            count, _, speed, violation = record
            progress.update(max(0, count - progress.n))
            progress.set_postfix_str(f"{speed:.2f} m/s, violation {violation:.1e}")

        try:
            res = backend.solve(problem, solution.x, replace(options, on_progress=advance if bar else None), point)
        except SwingoptError:
            raise
        except Exception as e:  # a solver library's own error: one line naming the backend, not a traceback
            raise SolverError(backend.name, f"raised {type(e).__name__}", f"{what}: {e}") from e
    interrupt.check()  # IPOPT (CasADi) swallows Ctrl-C and returns with a status: end the run here, not after every round
    solution.results.append(res)
    if not res.success:
        line = f"{what}: {res.solver} ended with status '{res.status}' (no success); continuing from its point"
        solution.warnings.append(line)
        log.warning("offline: %s", line)
    return res.x


@contextlib.contextmanager
def from_start(problem: SwingProblem) -> Iterator[None]:
    """The solve inside starts from the start swing (or from a point no solve converged to): :attr:`SwingProblem.from_start`."""
    before, problem.from_start = problem.from_start, True
    try:
        yield
    finally:
        problem.from_start = before


def solve_bands(problem: SwingProblem, off, log: logging.Logger, backend: Backend, solution: Solution) -> None:
    """The main solves: each band of ``offline.band_schedule`` looser than ``offline.sole_band_m``, then that band."""
    sole = problem.family_of(Sole)
    bands = [b for b in off.band_schedule if b > off.sole_band_m] + [off.sole_band_m] if sole is not None else [off.sole_band_m]
    options = SolveOptions(off.max_iterations, off.tolerance, off.optimality_tolerance, PROGRESS_EVERY,
                           stall_iterations=off.stall_iterations, stall_tolerance=off.stall_tolerance)
    for k, band in enumerate(bands, 1):
        if sole is not None:
            sole.set_band(band)
            log.info("offline: band %d/%d: soles within %.1e m / %.1e rad (%s)", k, len(bands), band, sole.sole_band_rad, backend.name)
        else:
            log.warning("offline: the sole constraint (Eq. 11) is OFF (offline.soles=false): the feet may move (%s)", backend.name)
        with from_start(problem):
            solution.x = run_backend(backend, problem, options, solution, log, f"band {k}/{len(bands)}", bar=off.progress)
        res = solution.last
        log.info("offline: band %d/%d: %s, %d iterations, %d evaluations, %.1f s", k, len(bands), res.status, res.iterations, res.n_jac,
                 res.wall_time_s)


def exchange_round(problem: SwingProblem, off, log: logging.Logger, backend: Backend, solution: Solution, r: int) -> bool:
    """One exchange round (``r`` from 1): add the dense check's violation times and rows, re-solve.
    Returns False when the dense check found nothing to add."""
    swing = problem.dense_swing(solution.x, off.verify_rate_hz)
    found = violation_times(problem.families, swing, off.refine_trigger)
    rows = missing_rows(problem.families, swing, off.refine_trigger)
    # a solve that ended without success can leave a point far from any optimum (through many pairs at once): the
    # pool's pairs join from points a solve converged to (measured: the 5 x 5 grid's cell (3, 1), 20 pairs from an
    # iteration-limit point, then a re-solve at 4.3 m/s)
    joined = discover(problem.families, swing, off.refine_trigger) if solution.last.success else {}
    if not found and not rows and not joined:
        return False
    added = {fam: problem.refine_grid(times, fam) for fam, times in found.items()}
    by_name = {f.name: f for f in problem.families}
    for name, labels in joined.items():
        log.info("offline: refinement %d: the %.0f Hz check found %s beyond the NLP's, now in it: %s", r, off.verify_rate_hz, name,
                 ", ".join(labels))
    for name, new in rows.items():
        log.info("offline: refinement %d: %s rows added where the %.0f Hz check found violations: %s", r, name, off.verify_rate_hz,
                 ", ".join(by_name[name].add_rows(new)))
    log.info("offline: refinement %d: the %.0f Hz check found violations; grid times added per family: %s (%d distinct times now)",
             r, off.verify_rate_hz, ", ".join(f"{k} +{v}" for k, v in added.items()) or "none", problem.grid_size())
    # feasibility one decade tighter than the main solve: SNOPT's is relative to the row scale, and the 1 kHz check
    # holds the hit pose (Eq. 10) to 1e-6 absolute; optimality stays at refine_optimality_tolerance
    options = SolveOptions(off.max_iterations, 0.1 * off.tolerance, off.refine_optimality_tolerance, PROGRESS_EVERY,
                           stall_iterations=off.stall_iterations, stall_tolerance=off.stall_tolerance)
    # constraints that joined violated make the previous multipliers (and IPOPT's small warm-start mu) a poor start:
    # that re-solve starts from the point alone; where the point goes through one of them (links overlapping), it
    # starts from the start swing (measured: paper_cwc's main solve crossed the left forearm with the racket arm, 8.7 cm
    # deep; from that point two rounds hit their 300 iterations and the stage ended 6.2 cm inside RACKET-BODY)
    crossed = [name for name in joined if by_name[name].crossed]
    if crossed:
        log.info("offline: refinement %d: the swing goes through %s constraints that just joined: re-solving from the start swing",
                 r, ", ".join(crossed))
        solution.x = solution.start
    with from_start(problem) if crossed else contextlib.nullcontext():
        solution.x = run_backend(backend, problem, options, solution, log, f"refinement {r}", warm=not joined, bar=off.progress)
    res = solution.last
    log.info("offline: refinement %d: %s, %d iterations, %d evaluations, %.1f s (%s)", r, res.status, res.iterations, res.n_jac,
             res.wall_time_s, res.solver)
    return True


def solve_with_exchange(problem: SwingProblem, off, log: logging.Logger, main: Backend, refine: Backend,
                        x0: np.ndarray | None = None) -> Solution:
    """Warm start (``x0``, or the minimum-jerk spline; then each family's start), the band schedule with ``main``, then
    at most ``offline.refinements`` exchange rounds with ``refine``."""
    start = problem.start(off.hit_time_init_s, log, x0)
    solution = Solution(start, start.copy())
    solve_bands(problem, off, log, main, solution)
    failed = 0
    for r in range(1, off.refinements + 1):
        if not exchange_round(problem, off, log, refine, solution, r):
            break
        failed = 0 if solution.last.success else failed + 1
        if off.max_failed_rounds is not None and failed >= off.max_failed_rounds and r < off.refinements:
            log.warning("offline: refinement %d: %d re-solves in a row without success (offline.max_failed_rounds): the exchange "
                        "ends here, the dense check decides", r, failed)
            break
    return solution
