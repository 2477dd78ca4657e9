"""The predicted target of one run: the truth plus an error that shrinks linearly to 0 at a lead time before t_h.

    p(t) = r* + e max(0, 1 - t / (t_h - lead))        (swing time t)

at t = 0 the prediction is r* + e (what picks the pattern); from t_h - lead on it is the truth r*. It has the
interface of the online stage's :class:`~swingopt.stages.online.schedule.TargetPath` (``at``, ``origin``, ``rate``,
``velocity``) so its :class:`~swingopt.stages.online.hook.OnlineHook` follows it unchanged; ``rate`` is the
prediction's mean drift rate on the plane, -e / (t_h - lead) [m/s] while it converges.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ConvergingTarget:
    """p(t) of the module docstring.

    Attributes:
        truth: (3,) r*, the true target [m].
        error: (3,) e at t = 0 [m] (on the plane: y = 0).
        converged_s: t_h - lead, the swing time from which p = r* [s] (> 0).
    """

    truth: np.ndarray
    error: np.ndarray
    converged_s: float

    @property
    def origin(self) -> np.ndarray:
        """(3,) the prediction at t = 0 [m]."""
        return self.truth + self.error

    @property
    def velocity(self) -> np.ndarray:
        """(3,) dp/dt while converging [m/s]."""
        return -self.error / self.converged_s

    @property
    def rate(self) -> tuple[float, float]:
        """[x, z] of :attr:`velocity` [m/s]."""
        return float(self.velocity[0]), float(self.velocity[2])

    def at(self, t: float) -> np.ndarray:
        """(3,) p(t) [m] at swing time ``t`` [s]."""
        return self.truth + self.error * max(0.0, 1.0 - t / self.converged_s)
