"""The ``online`` config group's schema (defaults: ``conf/online/default.yaml``): online swing modification, Sec. IV-V.

The target ball position moves on the hitting plane (world XZ through the planned sweet spot at t_h) at
``delta_r_m_s`` = [Delta r_x, Delta r_z]; the swing is modified every ``update_period_s`` (Delta t) from t = 0 to
t_end = t_h - ``stop_before_hit_s`` by each method of ``methods`` and judged in PyBullet (the validate stage's run,
``validate.*`` settings). ``sweep`` adds the bisection of the largest feasible rate per direction and the success map.
"""

from __future__ import annotations

from dataclasses import dataclass

from swingopt.pipeline.errors import ConfigError
from swingopt.pipeline.schema import choice, flag, integer, number, numbers, section

METHODS = ("paper", "balance")
"""Modification methods (:mod:`swingopt.stages.online.modifier`): the paper's racket-arm QP, the balance-aware QP."""
DIRECTIONS = ("+x", "-x", "+z", "-z")
"""Directions of the bisection on the hitting plane (world x and z)."""
QP_BACKENDS = ("daqp", "clarabel", "cvxpy")
QP_BATCHING = ("block", "per_joint")
REFERENCE_UPDATES = ("first_order", "exact")
"""How an update puts the new plan's samples into the run (:mod:`swingopt.stages.online.linear`)."""
MAX_RATE_M_S = 10.0
"""Largest |Delta r| component the schema accepts [m/s] (a larger one is a unit mistake)."""


@dataclass
class SweepConf:
    """The Delta r sweep (``online.sweep``): bisection per direction and the success map, every case a PyBullet run."""

    enabled: bool = flag("run the sweep after the single case")
    directions: list[str] = choice(*DIRECTIONS, many=True, doc="directions of the bisection (may be empty)")
    max_rate_m_s: float = number(gt=0.0, le=MAX_RATE_M_S, doc="the bisection's upper end [m/s]")
    resolution_m_s: float = number(gt=0.0, le=1.0, doc="the bisection stops when the bracket is this narrow [m/s]")
    map: bool = flag("run the success map over (Delta r_x, Delta r_z)")
    map_x_m_s: list[float] = numbers(length=2, ge=-MAX_RATE_M_S, le=MAX_RATE_M_S, doc="Delta r_x range of the map [m/s]")
    map_z_m_s: list[float] = numbers(length=2, ge=-MAX_RATE_M_S, le=MAX_RATE_M_S, doc="Delta r_z range of the map [m/s]")
    map_points: list[int] = numbers(length=2, ge=2, le=101, integers=True, doc="map points along x and z (the issue: >= 9 x 9)")
    n_jobs: int = integer(ge=1, le=64, doc="joblib worker processes over the sweep's tasks")
    progress: bool = flag("a tqdm progress bar over the sweep's cases (stderr)", display=True)

    def check(self, prefix: str) -> None:
        """Ranges ordered, the resolution below the largest rate."""
        for key in ("map_x_m_s", "map_z_m_s"):
            lo, hi = getattr(self, key)
            if not lo < hi:
                raise ConfigError(f"{prefix}{key}", [lo, hi], "[low, high] with low < high [m/s]")
        if self.resolution_m_s >= self.max_rate_m_s:
            raise ConfigError(f"{prefix}resolution_m_s", self.resolution_m_s, f"< sweep.max_rate_m_s = {self.max_rate_m_s} m/s")
        if len(set(self.directions)) != len(self.directions):
            raise ConfigError(f"{prefix}directions", list(self.directions), "distinct directions of " + ", ".join(DIRECTIONS))


@dataclass
class OnlineConf:
    """Online swing modification (``online``; stages/online/)."""

    methods: list[str] = choice(*METHODS, many=True, doc="modification methods to run, each on the same cases")
    delta_r_m_s: list[float] = numbers(length=2, ge=-MAX_RATE_M_S, le=MAX_RATE_M_S,
                                       doc="the single case's target drift [Delta r_x, Delta r_z] on the hitting plane [m/s]")
    update_period_s: float = number(gt=0.0, le=1.0, doc="Delta t between updates [s] (paper: 0.065)")
    stop_before_hit_s: float = number(gt=0.0, le=10.0, doc="t_h - t_end: the last update this long before t_h [s] (paper: 0.166)")
    ik_max_iterations: int = integer(ge=1, le=1000, doc="the hitting-pose IK's Newton iterations per update (its real-time "
                                     "budget: a solve that needs more ends ik_not_converged and the plan is kept)")
    qp_backend: str = choice(*QP_BACKENDS, doc="the per-joint QP's solver: DAQP (dense dual active set), Clarabel direct, "
                             "or cvxpy (DPP) + Clarabel")
    qp_batching: str = choice(*QP_BATCHING, doc="the arm joints' QPs stacked block-diagonally or solved one by one")
    reference_update: str = choice(*REFERENCE_UPDATES, doc="first_order: exact joint targets and racket, first-order "
                                   "feed-forward and ZMP (~0.3 ms); exact: the validate builder's window (70-130 ms)")
    exact_latency_s: float = number(gt=0.0, le=10.0, doc="first_order: the exact samples of a recent plan are used this long "
                                    "after their build starts (above the build's wall time) [s]")
    hit_tolerance_m: float = number(gt=0.0, le=1.0, doc="simulated sweet spot at t_h within this of r(t_end) [m]")
    normal_tolerance_deg: float = number(gt=0.0, le=90.0, doc="simulated face normal at t_h within this of the planned one [deg]")
    ball: bool = flag("a tennis ball comes to r(t_end) at t_h (validate.ball settings)")
    figure_window_s: list[float] = numbers(length=2, ge=-10.0, le=10.0,
                                           doc="window around t_h of the planned-curve figures (Figs. 13, 14) [s, relative to t_h]")
    figure_rate_hz: float = number(gt=0.0, le=1000.0, doc="sample rate of the planned curves of each update [Hz]")
    sweep: SweepConf = section(SweepConf)

    def check(self, prefix: str) -> None:
        """At least one method, each once; the figure window ordered."""
        if not self.methods or len(set(self.methods)) != len(self.methods):
            raise ConfigError(f"{prefix}methods", list(self.methods), "a non-empty list of distinct methods of " + ", ".join(METHODS))
        lo, hi = self.figure_window_s
        if not lo < hi:
            raise ConfigError(f"{prefix}figure_window_s", [lo, hi], "[before, after] t_h with before < after [s]")
