"""A solve that has stopped making progress, ended at its best feasible iterate (``offline.stall_iterations``).

Near a kink of a non-smooth row (a box-pair distance whose closest features swap, the ZMP edge that changes),
an interior-point method can dither: its iterates keep the objective in a band of 1e-5 of its value while the
worst violation jumps between 1e-9 and 1e-4, until the iteration limit. Measured on the 5 x 5 pattern grid
(RUN/g5i, 2026-12-25): two of cell (4, 3)'s seven re-solves ran to IPOPT's 300 iterations that way (63 s and 123 s of
its 346 s) with the objective settled after the first 30 evaluations, and 20 % of all the grid's evaluations came
after their solve's objective had settled within 3e-5.

:class:`StallMonitor` watches the accepted iterates (the solver's per-iteration callback: objective and row values)
and asks the solver to stop once, over the last ``iterations`` iterates,

* the objective stayed within a band of ``tolerance`` x max(1, |f|) (max - min), and
* a feasible iterate (every row within ``feasibility`` of its bounds: the solve's own feasibility tolerance) is
  known whose objective is no worse than the band's lowest value plus that band;

the solve then returns that feasible iterate (``best``). The 1 kHz check after every solve stays the proof; a stalled
solve is a solve that came back with a point on the NLP's grid, as a converged one does.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class StallPoint:
    """The best feasible iterate a stalled solve returns.

    Attributes:
        iteration: its iteration (from 1: the solver's first callback).
        x: (n_x,) the iterate.
        objective: its objective.
        violation: its worst row violation (>= 0).
        lam_g: (m,) its constraint multipliers.
        lam_x: (n_x,) its bound multipliers.
    """

    iteration: int
    x: np.ndarray
    objective: float
    violation: float
    lam_g: np.ndarray
    lam_x: np.ndarray


class StallMonitor:
    """Decides, iterate by iterate, whether a solve has stalled (module docstring).

    Args:
        iterations: the window W (iterations, >= 2).
        tolerance: relative width of the objective band.
        feasibility: a row is met within this absolute violation (the solve's feasibility tolerance).
        lo, hi: (m,) the rows' bounds (-inf / inf where none); ``x_lo``, ``x_hi``: (n_x,) the variables' bounds.
    """

    def __init__(self, iterations: int, tolerance: float, feasibility: float, lo: np.ndarray, hi: np.ndarray,
                 x_lo: np.ndarray, x_hi: np.ndarray) -> None:
        if iterations < 2:
            raise ValueError(f"stall window must be >= 2 iterations, got {iterations}")
        self.window, self.tolerance, self.feasibility = int(iterations), float(tolerance), float(feasibility)
        self.lo, self.hi, self.x_lo, self.x_hi = (np.asarray(a, float) for a in (lo, hi, x_lo, x_hi))
        self.objectives: deque[float] = deque(maxlen=self.window)
        self.iteration = 0
        self.best: StallPoint | None = None
        self.stalled = False

    def violation(self, x: np.ndarray, g: np.ndarray) -> float:
        """The worst violation of the rows ``g`` (m,) and of the bounds on ``x`` (n_x,) (0: feasible)."""
        rows = np.maximum(self.lo - g, g - self.hi)
        bounds = np.maximum(self.x_lo - x, x - self.x_hi)
        return float(max(0.0, rows.max(initial=0.0), bounds.max(initial=0.0)))

    def update(self, x: np.ndarray, f: float, g: np.ndarray, lam_g: np.ndarray, lam_x: np.ndarray) -> bool:
        """Record one accepted iterate; True: the solve has stalled (stop it and return :attr:`best`)."""
        self.iteration += 1
        f = float(f)
        v = self.violation(x, g)
        if v <= self.feasibility and (self.best is None or f < self.best.objective):
            self.best = StallPoint(self.iteration, np.array(x, float), f, v, np.array(lam_g, float), np.array(lam_x, float))
        self.objectives.append(f)
        if self.best is None or len(self.objectives) < self.window:
            return False
        band = self.tolerance * max(1.0, abs(f))
        low = min(self.objectives)
        self.stalled = max(self.objectives) - low <= band and self.best.objective <= low + band
        return self.stalled
