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
  start, the soles restored onto the floor) and ``patterns.warm_solver`` for the main solve (IPOPT by default: on a
  +5 cm neighbour of paper_cwc SNOPT's main solve hit its iteration limit, docs/solver_choice.md); the exchange loop
  with ``offline.refine_solver``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import numpy as np

from swingopt.stages.offline.artefact import spline_message
from swingopt.stages.offline.exchange import Solution
from swingopt.stages.offline.messages import BSplineMessage, FamilyMargin, StartsLog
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
    """

    index: int
    spline: BSplineMessage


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


def solve_cell(inputs: OfflineInputs, hit_pose: np.ndarray, off, start: Start | None, warm_solver: str, log: logging.Logger) -> CellSolve:
    """The verified optimal swing through ``hit_pose`` (n_dof,), cold (``start`` None) or from ``start`` (module docstring).

    Raises:
        InfeasibleError: a family cannot be met at all with this key pose (e.g. a collision pair closer than epsilon_c).
        SolverError: a backend raised, or the swing violates a hard family on the dense grid (naming the last solve).
    """
    key_poses = np.array(inputs.key_poses, float)
    key_poses[1] = hit_pose
    check_feasible(build_problem(inputs.model, key_poses, inputs.soles, off))
    # the cells run in joblib workers: their solves log, and the grid has its own progress bar
    settings = replace(off, progress=False) if start is None else replace(off, solver=warm_solver, progress=False)
    result = solve_offline(inputs.model, key_poses, inputs.soles, settings, log, None if start is None else start.spline)
    log.info("patterns: verification on a %.0f Hz grid\n%s", off.verify_rate_hz, margin_table(result.margins))
    accept(result.solution, result.margins, off.verify_rate_hz, log)
    return CellSolve(result.problem, result.solution, list(result.margins), result.starts)
