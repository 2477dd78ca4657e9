"""The ``patterns`` config group's schema (defaults: ``conf/patterns/default.yaml``): the grid of precomputed swings, Sec. V.

The grid covers the hitting plane (world XZ through the base swing's sweet spot at t_h) with ``shape`` = [n_x, n_z]
cells of ``cell_m`` = [x, z] metres, the base swing's hitting point at the centre of the middle cell (so both counts
are odd). ``cell_from`` derives the cell from a measured online sweep instead: 2 x the worst-case rate x t_end per
axis (the paper's 0.05 x 0.17 m from its rates). Each cell: whole-body IK for its hitting key pose, the offline
optimisation (``offline.*``) warm-started from its nearest solved neighbour, validation in PyBullet (``validate.*``).
"""

from __future__ import annotations

from dataclasses import dataclass

from swingopt.pipeline.errors import ConfigError
from swingopt.pipeline.schema import choice, flag, integer, number, numbers, text

METHODS = ("paper", "balance")
"""Online methods whose measured sweep may give the cell (``cell_from_method``)."""
MAX_CELLS = 15
"""Most cells per axis."""


@dataclass
class PatternsConf:
    """The pattern grid (``patterns``; stages/patterns/)."""

    cell_m: list[float] = numbers(length=2, gt=0.0, le=1.0, doc="cell size [x, z] on the hitting plane [m] (paper: 0.05 x 0.17)")
    shape: list[int] = numbers(
        length=2, ge=1, le=MAX_CELLS, integers=True, doc="cells [n_x, n_z], each odd (the base swing's hitting point is the centre cell's)"
    )
    cell_from: str | None = text(
        nullable=True, doc="an online.mcap whose sweep gives the cell: 2 x worst-case rate x t_end per axis (null: cell_m)"
    )
    cell_from_method: str = choice(*METHODS, doc="the method of cell_from's sweep whose rates give the cell")
    warm_start: bool = flag("each cell's solve starts from its nearest solved neighbour (false: every cell cold)")
    warm_solver: str = text(doc="NLP backend of a warm-started cell's main solve (an offline backend name, e.g. casadi_ipopt, snopt)")
    warm_collision_screen: bool = flag(
        "a warm-started cell's solves screen the collision rows at their start too (offline.collision_screen_start true for "
        "the cell: the neighbour's swing is near this cell's optimum); false: offline.collision_screen_start as configured"
    )
    warm_exchange: bool = flag(
        "a warm-started cell's problem starts in the state its neighbour's exchange loop ended in (the grid times, rows and "
        "pairs it added); false (default): the problem as built, the exchange finds them again"
    )
    max_failed_rounds: int | None = integer(
        ge=1, le=100, nullable=True,
        doc="a cell's exchange ends after this many re-solves in a row without success (offline.max_failed_rounds for the cells; "
            "null: offline.max_failed_rounds as configured)",
    )
    stall_iterations: int | None = integer(
        ge=2, le=100000, nullable=True,
        doc="a cell's IPOPT solves end at their best feasible iterate once the objective stayed within offline.stall_tolerance "
            "over this many iterations (offline.stall_iterations for the cells; null: offline.stall_iterations as configured)",
    )
    validate: bool = flag("run each solved pattern in PyBullet (validate.* settings)")
    ball: bool = flag("validate with the tennis ball coming to the cell's target at t_h (validate.ball settings)")
    ik_tolerance: float = number(gt=0.0, le=1e-3, doc="hitting key pose IK residual tolerance [m, rad]")
    ik_max_iterations: int = integer(ge=1, le=1000, doc="hitting key pose IK iterations")
    n_jobs: int = integer(ge=1, le=64, doc="joblib worker processes over the cells of one wave")
    progress: bool = flag("a tqdm progress bar over the patterns (stderr)", display=True)

    def check(self, prefix: str) -> None:
        """Both cell counts odd."""
        if any(int(n) % 2 == 0 for n in self.shape):
            raise ConfigError(
                f"{prefix}shape",
                list(self.shape),
                f"odd integers [n_x, n_z] with 1 <= n <= {MAX_CELLS} (e.g. [5, 5]): the base swing's hitting point is the centre cell's",
            )
