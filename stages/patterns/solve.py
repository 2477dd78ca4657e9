"""The offline optimisation of one cell (``offline.*``, the offline stage's own steps), cold or warm-started.

A cell's problem is the base swing's with the hitting key pose replaced (theta_0, theta_f, the soles and every
setting stay), so the start and end conditions that :mod:`~swingopt.stages.offline.boundary` eliminates are the
same for every cell and a neighbour's swing is a valid start. :func:`solve_cell` runs the offline stage's steps:
:func:`~swingopt.stages.offline.problem.build_problem` with :func:`~swingopt.stages.offline.stage.check_feasible`,
:func:`~swingopt.stages.offline.starts.solve_offline` (its starts, solves and dense check) and
:func:`~swingopt.stages.offline.stage.accept`.

* cold: the minimum-jerk start and ``offline.solver`` for the main solve (as the offline stage);
* warm: the neighbour's swing as the first start (:func:`~swingopt.stages.offline.starts.spline_start`: projected onto
  this problem's Eq. 10 ends and moved onto this cell's hitting key pose by the least-jerk change; then each family's
  start, the soles restored onto the floor), with ``patterns.warm_exchange`` (default off: :func:`cell_exchange`) its
  problem in the state the neighbour's exchange loop ended in (the grid times, rows and pairs it added), and
  ``patterns.warm_solver`` for the main solve (IPOPT by default: on a +5 cm neighbour of paper_cwc SNOPT's main solve
  hit its iteration limit, docs/solver_choice.md); the exchange loop with ``offline.refine_solver``. With
  ``patterns.warm_collision_screen`` (default) a warm cell's solves from its start screen the collision rows there too
  (``offline.collision_screen_start`` true for the cell): paper_cwc holds every collision row in its solves from the
  minimum-jerk start, whose arms are decimetres from the optimum's, but a neighbour's swing is centimetres from this
  cell's optimum (measured: :func:`cell_settings`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import numpy as np

from swingopt.stages.offline.artefact import spline_message
from swingopt.stages.offline.exchange import Solution
from swingopt.stages.offline.messages import BSplineMessage, ExchangeGrid, FamilyMargin, StartsLog
from swingopt.stages.offline.problem import SwingProblem, build_problem
from swingopt.stages.offline.stage import OfflineInputs, accept, check_feasible
from swingopt.stages.offline.starts import solve_offline
from swingopt.stages.offline.verify import margin_table


@dataclass(frozen=True)
class Start:
    """A solved swing that a neighbouring cell starts from.

    Attributes:
        index: the cell whose swing it is.
        spline: its swing.
        exchange: the state its exchange loop ended in (the grid times, rows and pairs it added; None: unknown).
    """

    index: int
    spline: BSplineMessage
    exchange: ExchangeGrid | None = None


@dataclass(frozen=True)
class CellSolve:
    """A verified swing of one cell: the problem, its solves, the dense check and the spread of its starts."""

    problem: SwingProblem
    solution: Solution
    margins: list[FamilyMargin]
    starts: StartsLog

    @property
    def spline(self) -> BSplineMessage:
        """The swing as ``offline.mcap`` stores it."""
        return spline_message(self.problem, self.solution.x)


def cell_settings(off, patterns, warm: bool):
    """The offline settings of a cell's solve: ``off`` without its progress bar (the cells run in joblib workers: their
    solves log, and the grid has its own bar) and with ``patterns.max_failed_rounds`` (a failed cell is a result: it need
    not run every exchange round at the iteration limit) and ``patterns.stall_iterations`` (a dithering re-solve ends at its
    best feasible iterate: cell (4,3) of the 2026-12-25 grid from its neighbour, 1127 -> 517 IPOPT iterations, 13.02 ->
    13.03 m/s; paper_cwc alone, side by side: 468 -> 448 iterations, 340 -> 337 s, 14.43 -> 14.40 m/s, so the offline
    stage keeps null); warm (``warm``): the main solve with ``patterns.warm_solver``,
    and the collision rows screened at the start with ``patterns.warm_collision_screen``.

    Measured (2026-12-25, the 5 x 5 grid's cells next to paper_cwc's base swing at 14.40 m/s, each pair side by side
    on 2 cores, validation off): +0.05 m in x, screened at the start 180 s (1822 NLP rows in the main solve: 133
    iterations, 57 s), every row 249 s (2981 rows: 183 iterations, 110 s), the same optimum (13.759 m/s at t_h
    1.400 s); -0.17 m in z, screened 173 s (main solve 37 s, 4 exchange rounds) to 13.67 m/s at t_h 1.273 s, every row 390 s
    (main solve 72 s, 8 rounds) to 13.75 m/s at 1.250 s (both restarted once: the racket through the left hand).
    """
    rounds = off.max_failed_rounds if patterns.max_failed_rounds is None else patterns.max_failed_rounds
    stall = off.stall_iterations if patterns.stall_iterations is None else patterns.stall_iterations
    cell = replace(off, progress=False, max_failed_rounds=rounds, stall_iterations=stall)
    if not warm:
        return cell
    screen = bool(off.collision_screen_start or patterns.warm_collision_screen)
    return replace(cell, solver=patterns.warm_solver, collision_screen_start=screen)


def cell_exchange(start: Start | None, patterns) -> ExchangeGrid | None:
    """The exchange state a cell's problem starts in: its neighbour's with ``patterns.warm_exchange`` (None: cold, the
    option off, or a neighbour without one).

    Measured (2026-12-25, the +0.05 m x neighbour of paper_cwc's 14.43 m/s swing, from its swing and the state of the centre
    solved from that swing, the two side by side beside a 2-job grid, validation off): 597 -> 414 IPOPT iterations
    (5 -> 3 exchange rounds), 208 -> 154 s, 13.57 -> 13.61 m/s. On the 3 x 3 grid from the offline stage's own state
    (RUN/g3n, with ``stall_iterations`` 30) against the same cells of the 5 x 5 grid without either (RUN/g5i): (-0.05, 0)
    878 -> 427 iterations at the same 14.67 m/s, (+0.05, 0) 595 -> 1228 (its main solve took the racket through the left
    hand, pairs outside the NLP: a restart from the start swing, 13.68 -> 12.81 m/s), (0, -0.17) success -> failed (8
    rounds, 3.3 mm left): the state changes each cell's path, not always for the better, so it is off by default."""
    return start.exchange if start is not None and patterns.warm_exchange else None


def solve_cell(inputs: OfflineInputs, hit_pose: np.ndarray, off, start: Start | None, patterns, log: logging.Logger) -> CellSolve:
    """The verified optimal swing through ``hit_pose`` (n_dof,), cold (``start`` None) or from ``start`` (module docstring),
    with :func:`cell_settings` (``patterns``: the ``patterns`` config group).

    Raises:
        InfeasibleError: a family cannot be met at all with this key pose (e.g. a collision pair closer than epsilon_c).
        SolverError: a backend raised, or the swing violates a hard family on the dense grid (naming the last solve).
    """
    key_poses = np.array(inputs.key_poses, float)
    key_poses[1] = hit_pose
    check_feasible(build_problem(inputs.model, key_poses, inputs.soles, off))
    settings = cell_settings(off, patterns, warm=start is not None)
    exchange = cell_exchange(start, patterns)
    result = solve_offline(inputs.model, key_poses, inputs.soles, settings, log, None if start is None else start.spline, exchange)
    log.info("patterns: verification on a %.0f Hz grid\n%s", off.verify_rate_hz, margin_table(result.margins))
    accept(result.solution, result.margins, off.verify_rate_hz, log)
    return CellSolve(result.problem, result.solution, list(result.margins), result.starts)
