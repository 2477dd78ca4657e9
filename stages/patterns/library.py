"""The pattern library as the selection reads it (``patterns.mcap``): which pattern a predicted target picks.

At t = 0 the robot has a predicted target p on the hitting plane; it picks the pattern whose cell holds p
(:meth:`PatternGrid.cell_of`, clamped to the grid: a prediction beyond the grid takes the edge cell). A cell whose
pattern cannot be used (its IK, solve or validation failed) hands over to the nearest usable pattern in metres;
:class:`Selection` says so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swingopt.pipeline.artefacts import Artefact
from swingopt.pipeline.errors import ArtefactError
from swingopt.stages.patterns.grid import PatternGrid
from swingopt.stages.patterns.messages import GRID_TOPIC, PATTERN_TOPIC, Pattern, PatternGridMessage


@dataclass(frozen=True)
class Selection:
    """The pattern a prediction picks.

    Attributes:
        index: the pattern chosen.
        cell: the cell holding the prediction (clamped to the grid).
        inside: the prediction lies within the grid.
        fallback: the cell's own pattern is not usable: ``index`` is the nearest usable one.
    """

    index: int
    cell: int
    inside: bool
    fallback: bool


@dataclass(frozen=True)
class PatternLibrary:
    """The grid and its patterns.

    Attributes:
        grid: the targets.
        message: the ``/patterns/grid`` message.
        patterns: index -> pattern.
    """

    grid: PatternGrid
    message: PatternGridMessage
    patterns: dict[int, Pattern]

    @classmethod
    def read(cls, art: Artefact) -> PatternLibrary:
        """The library of a ``patterns.mcap``.

        Raises:
            ArtefactError: it has no grid, or not one pattern per cell.
        """
        if GRID_TOPIC not in art.channels or PATTERN_TOPIC not in art.channels:
            raise ArtefactError(art.path, f"has no pattern grid ({GRID_TOPIC}, {PATTERN_TOPIC})")
        g = art.read_first(GRID_TOPIC, PatternGridMessage)
        grid = PatternGrid(
            np.asarray(g.origin_m, float),
            np.asarray(g.normal, float),
            (float(g.cell_m[0]), float(g.cell_m[1])),
            (int(g.shape[0]), int(g.shape[1])),
        )
        patterns = {p.index: p for _, p in art.read(PATTERN_TOPIC, Pattern)}
        if sorted(patterns) != list(range(grid.size)):
            raise ArtefactError(art.path, f"holds patterns {sorted(patterns)} of a grid of {grid.size} cells: one per cell expected")
        return cls(grid, g, patterns)

    @staticmethod
    def selectable(p: Pattern) -> bool:
        """A pattern the robot may run: solved and validated (or solved, with validation off)."""
        return p.spline is not None and p.status in ("success", "not_validated")

    def usable(self) -> list[int]:
        """Indices of the patterns the robot may run."""
        return [i for i, p in self.patterns.items() if self.selectable(p)]

    def select(self, offset_xz: np.ndarray) -> Selection:
        """The pattern of a prediction at ``offset_xz`` [x, z] from r_0 [m] (module docstring).

        Raises:
            ArtefactError: no pattern of the library is usable.
        """
        cell, inside = self.grid.cell_of(offset_xz)
        if self.selectable(self.patterns[cell]):
            return Selection(cell, cell, inside, False)
        usable = self.usable()
        if not usable:
            raise ArtefactError("patterns.mcap", "no pattern of the grid is usable (every IK, solve or validation failed)")
        point = np.asarray(offset_xz, float)
        best = min(usable, key=lambda i: (float(np.linalg.norm(self.grid.offset(i) - point)), i))
        return Selection(best, cell, inside, True)
