"""The moving target and the update times of one case (Sec. V: r(t_c) = r_0 + Delta r t_c, an update every Delta t).

Times are swing times (the simulation's, t = 0 at the start of the swing). The updates are at t_c = 0, Delta t,
2 Delta t, ... and at t_end = t_h - ``online.stop_before_hit_s`` itself (the paper's t_end = 1.43 s is 22 Delta t; ours
need not be a multiple), each on a control sample of the run (Delta t must be a multiple of the control step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from swingopt.pipeline.errors import ConfigError


@dataclass(frozen=True)
class TargetPath:
    """r(t) = r_0 + Delta r t on the hitting plane (world XZ through r_0).

    Attributes:
        origin: (3,) r_0, the planned sweet spot at t_h [m].
        rate: (2,) [Delta r_x, Delta r_z] [m/s].
    """

    origin: np.ndarray
    rate: tuple[float, float]

    @property
    def velocity(self) -> np.ndarray:
        """(3,) Delta r in the world [m/s] (no y: the target stays on the plane)."""
        return np.array([self.rate[0], 0.0, self.rate[1]])

    def at(self, t: float) -> np.ndarray:
        """(3,) r(t) [m] at swing time ``t`` [s]."""
        return self.origin + self.velocity * t


@dataclass(frozen=True)
class Schedule:
    """When one case updates.

    Attributes:
        samples: control-sample index k of each update (t_c = k dt), increasing; the last is t_end's.
        time_step_s: dt, the control step [s].
        period_samples: Delta t / dt.
    """

    samples: tuple[int, ...]
    time_step_s: float
    period_samples: int

    @property
    def times_s(self) -> list[float]:
        """t_c of each update [s]."""
        return [k * self.time_step_s for k in self.samples]

    @property
    def last_update_s(self) -> float:
        """t_end [s]."""
        return self.samples[-1] * self.time_step_s


def update_period_samples(update_period_s: float, time_step_s: float) -> int:
    """Delta t in control steps.

    Raises:
        ConfigError: naming ``online.update_period_s`` when it is not a multiple of ``validate.time_step_s``.
    """
    n = round(update_period_s / time_step_s)
    if n < 1 or abs(n * time_step_s - update_period_s) > 1e-9:
        raise ConfigError("online.update_period_s", update_period_s,
                          f"a positive multiple of validate.time_step_s = {time_step_s} s (the updates run at control steps)")
    return int(n)


def make_schedule(hit_time_s: float, stop_before_hit_s: float, update_period_s: float, time_step_s: float) -> Schedule:
    """The updates from t = 0 to t_end = t_h - ``stop_before_hit_s``.

    Raises:
        ConfigError: naming ``online.stop_before_hit_s`` when t_end is not in (0, t_h), or ``online.update_period_s``.
    """
    t_end = hit_time_s - stop_before_hit_s
    if not (math.isfinite(t_end) and 0.0 < t_end < hit_time_s):
        raise ConfigError("online.stop_before_hit_s", stop_before_hit_s,
                          f"> 0 and < t_h = {hit_time_s:.4f} s of this swing (t_end = t_h - stop_before_hit_s must lie in (0, t_h); "
                          f"here t_end = {t_end:.4f} s)")
    every = update_period_samples(update_period_s, time_step_s)
    k_end = int(math.floor(t_end / time_step_s + 1e-9))
    if k_end < 1:
        raise ConfigError("online.stop_before_hit_s", stop_before_hit_s, f"t_end = t_h - stop_before_hit_s at least one control "
                                                                        f"step ({time_step_s} s) after the start")
    samples = list(range(0, k_end + 1, every))
    if samples[-1] != k_end:
        samples.append(k_end)
    return Schedule(tuple(samples), float(time_step_s), every)
