"""The grid of targets on the hitting plane, which cell holds a point, and the order in which the cells are solved.

The hitting plane is world XZ through r_0, the base swing's sweet spot at t_h (as the online stage's target moves).
Cells are indexed row-major over (z, x): ``index = iz * n_x + ix``; the centre cell (``n_x // 2``, ``n_z // 2``) is
centred on r_0, cell (ix, iz) on r_0 + ((ix - n_x // 2) c_x, 0, (iz - n_z // 2) c_z).

Solve order (:meth:`PatternGrid.waves`): breadth first from the centre over the 4-neighbourhood, so every cell of
wave w > 0 has a neighbour in wave w - 1 to start from (its *nearest* one in metres: along x first, the narrower
side); the cells of one wave are independent and run in parallel. A 5 x 5 grid has waves of 1, 4, 8, 8 and 4 cells.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PatternGrid:
    """Targets on the hitting plane.

    Attributes:
        origin: (3,) r_0, the base swing's sweet spot at t_h [m] (the centre cell's target).
        normal: (3,) n_0, its face normal at t_h (kept by every cell's key pose).
        cell_m: (c_x, c_z) cell size [m].
        shape: (n_x, n_z) cells, odd.
    """

    origin: np.ndarray
    normal: np.ndarray
    cell_m: tuple[float, float]
    shape: tuple[int, int]

    @property
    def size(self) -> int:
        """Number of cells."""
        return self.shape[0] * self.shape[1]

    @property
    def centre_index(self) -> int:
        """Index of the centre cell (the base swing's)."""
        return self.index(self.shape[0] // 2, self.shape[1] // 2)

    def index(self, ix: int, iz: int) -> int:
        """Row-major index of cell (ix, iz)."""
        return iz * self.shape[0] + ix

    def cell(self, index: int) -> tuple[int, int]:
        """(ix, iz) of ``index``."""
        return index % self.shape[0], index // self.shape[0]

    def offset(self, index: int) -> np.ndarray:
        """(2,) the cell centre minus r_0 on the plane, [x, z] [m]."""
        ix, iz = self.cell(index)
        return np.array([(ix - self.shape[0] // 2) * self.cell_m[0], (iz - self.shape[1] // 2) * self.cell_m[1]])

    def target(self, index: int) -> np.ndarray:
        """(3,) the cell's target: its centre on the plane [m]."""
        dx, dz = self.offset(index)
        return self.origin + np.array([dx, 0.0, dz])

    def bounds(self, index: int) -> tuple[list[float], list[float]]:
        """The cell's [x_lo, x_hi] and [z_lo, z_hi] in the world [m]."""
        centre = self.target(index)
        (hx, hz) = 0.5 * np.asarray(self.cell_m)
        return [float(centre[0] - hx), float(centre[0] + hx)], [float(centre[2] - hz), float(centre[2] + hz)]

    def plane(self, point: np.ndarray) -> np.ndarray:
        """(2,) a world point's [x, z] offset from r_0 [m] (its y is dropped: the plane is XZ)."""
        p = np.asarray(point, float)
        return np.array([p[0] - self.origin[0], p[2] - self.origin[2]])

    def cell_of(self, offset_xz: np.ndarray) -> tuple[int, bool]:
        """The cell holding a point at ``offset_xz`` [x, z] from r_0 [m], clamped to the grid, and whether it is inside.

        A point on a border belongs to the cell on its positive side (half-open cells [lo, hi)).
        """
        u = np.asarray(offset_xz, float) / np.asarray(self.cell_m) + np.asarray(self.shape) // 2
        i = np.floor(u + 0.5).astype(int)
        inside = bool(np.all((i >= 0) & (i < np.asarray(self.shape))))
        ix, iz = np.clip(i, 0, np.asarray(self.shape) - 1)
        return self.index(int(ix), int(iz)), inside

    def in_cell(self, offset_xz: np.ndarray, index: int) -> np.ndarray:
        """(2,) a point's position within cell ``index`` in cell units: 0 at its centre, +-0.5 on its borders."""
        return (np.asarray(offset_xz, float) - self.offset(index)) / np.asarray(self.cell_m)

    def neighbours(self, index: int) -> list[int]:
        """The 4-neighbourhood of a cell, nearest first (x neighbours first when c_x <= c_z)."""
        ix, iz = self.cell(index)
        steps = [(-1, 0), (1, 0), (0, -1), (0, 1)] if self.cell_m[0] <= self.cell_m[1] else [(0, -1), (0, 1), (-1, 0), (1, 0)]
        nx, nz = self.shape
        return [self.index(ix + a, iz + b) for a, b in steps if 0 <= ix + a < nx and 0 <= iz + b < nz]

    def distance(self, a: int, b: int) -> float:
        """Distance between two cells' targets [m]."""
        return float(np.linalg.norm(self.offset(a) - self.offset(b)))

    def waves(self) -> list[list[int]]:
        """The cells in solve order: breadth first from the centre over the 4-neighbourhood (module docstring)."""
        seen, wave, out = {self.centre_index}, [self.centre_index], []
        while wave:
            out.append(wave)
            nxt = sorted({n for c in wave for n in self.neighbours(c)} - seen, key=lambda i: (self.distance(i, self.centre_index), i))
            seen |= set(nxt)
            wave = nxt
        return out

    def nearest(self, index: int, solved: set[int] | list[int]) -> int | None:
        """The solved cell nearest to ``index`` in metres (ties: the lower index), or None."""
        pool = [s for s in solved if s != index]
        return min(pool, key=lambda s: (self.distance(index, s), s)) if pool else None
