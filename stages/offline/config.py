"""The ``offline`` config group's schema (defaults and presets: ``conf/offline/*.yaml``; paper Sec. III-E).

Presets inherit through Hydra defaults lists (``paper_cwc.yaml``: ``defaults: [paper, _self_]``)
and hold only the keys they change.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from swingopt.pipeline.errors import ConfigError
from swingopt.pipeline.schema import choice, flag, free, integer, number, numbers, text, texts
from swingopt.stages.offline.backends import backend_names


@dataclass
class OfflineConf:
    """Offline swing optimisation (``offline``; paper Sec. III)."""

    preset: str = text(doc="name of the preset (shown in reports)")
    n_ctrl: int = integer(ge=8, le=100, doc="m, control points per DoF")
    degree: int = integer(ge=3, le=9, doc="n, B-spline degree (the paper's 'order 5', a C^4 curve); >= 3 for the jerk of Eq. 9")
    duration_s: float = number(gt=0.0, le=60.0, doc="t_f [s]")
    weight: float = number(gt=0.0, le=1.0, doc="w of Eq. 9")
    hit_time_init_s: float = number(gt=0.0, le=60.0, doc="initial guess of t_h [s]")
    hit_time_bounds_s: list[float] = numbers(length=2, gt=0.0, le=60.0, doc="[lo, hi] allowed t_h [s]")
    grid_rate_hz: float = number(gt=0.0, le=1000.0, doc="constraint grid of Eqs. 11, 13, 14 [Hz]")
    sole_band_m: float = number(gt=0.0, le=0.1, doc="Eq. 11 band half-width, position [m]")
    sole_band_rad: float = number(gt=0.0, le=0.5, doc="Eq. 11 band half-width, rotation [rad]")
    band_schedule: list[float] = numbers(gt=0.0, le=0.1, doc="looser bands solved first [m] (a homotopy)")
    zmp_margin_m: float = number(ge=0.0, le=0.5, doc="epsilon_b of Eq. 14 [m]")
    collision_margin_m: float = number(ge=0.0, le=0.5, doc="epsilon_c of Eq. 13 [m]")
    soles: bool = flag("Eq. 11 (off: a plan with the feet constraint removed)")
    zmp: bool = flag("Eq. 14")
    collision: bool = flag("Eq. 13")
    hull: str = choice("control_points", "bernstein",
                       doc="Eq. 12's points: the control / difference points (the paper) or the Bernstein coefficients of every piece "
                           "(tighter, still for all t)")
    hull_subdivisions: int = integer(ge=1, le=8, doc="bernstein hull: pieces per knot interval (more: tighter)")
    velocity_limit_fraction: float = number(gt=0.0, le=1.0, doc="Eq. 12 with |theta_dot| <= fraction x limit (1: the paper; < 1: a margin)")
    extra_collision_pairs: list[list[str]] = free(doc="Eq. 13 pairs beyond robot.yaml collision_pairs, e.g. [[RACKET, LARM_LINK6]]")
    collision_softness_m: float = number(ge=0.0, le=0.1, doc="s of the soft minimum over a link pair's box pairs [m] (0: exact min)")
    collision_screen_m: float | None = number(gt=0.0, le=1.0, nullable=True,
                                              doc="collision rows with more clearance than this beyond epsilon_c at a solve's start sit "
                                                  "that solve out; the exchange finds them again at 1 kHz [m] (null: every row)")
    collision_screen_start: bool = flag("collision_screen_m applies to the solves from the start swing too (the band schedule, the "
                                        "restarts); false: every collision row there")
    zmp_screen_m: float | None = number(gt=0.0, le=1.0, nullable=True,
                                        doc="ZMP edge rows farther than this beyond epsilon_b at a solve's start sit that solve out [m] "
                                            "(null: every row)")
    collision_geometry: str = choice("boxes", "capsules", doc="Eq. 13 distance: the URDF boxes PyBullet collides, or capsules")
    collision_scope: str = choice("all", "listed",
                                  doc="Eq. 13's pairs: listed (robot.yaml's and extra_collision_pairs) or all (those, and every other pair "
                                      "the validation collides that the dense check finds within epsilon_c: it joins the exchange)")
    torque_limit_fraction: float | None = number(gt=0.0, le=1.0, nullable=True, doc="beyond the paper: |tau_j| <= fraction x peak torque")
    torque_screen: float | None = number(ge=0.0, le=1.0, nullable=True, doc="torque rows start for joints above this fraction of the limit")
    friction_mu: float | None = number(gt=0.0, le=2.0, nullable=True, doc="beyond the paper: friction cone of each sole")
    yaw_moment: bool = flag("beyond the paper: |yaw moment of each sole| <= mu f_z rho (needs friction_mu)")
    contact_wrench_mu: float | None = number(gt=0.0, le=2.0, nullable=True,
                                             doc="beyond the paper: the soles' contact wrench cone at this mu")
    floor_clearance_m: float | None = number(ge=0.0, le=0.5, nullable=True,
                                             doc="beyond the paper: the collision boxes of floor_links at least this high above the "
                                                 "floor [m] (null: no floor rows)")
    floor_links: list[str] = texts(doc="the links floor_clearance_m keeps above the floor (links with collision boxes)")
    solver: str = text(doc="main NLP solver (docs/solver_choice.md)")
    refine_solver: str = text(doc="solver of the exchange re-solves")
    max_iterations: int = integer(ge=1, le=100000, doc="iterations per solve")
    refinements: int = integer(ge=0, le=100, doc="exchange steps: add dense-grid violation times and re-solve")
    max_failed_rounds: int | None = integer(ge=1, le=100, nullable=True,
                                            doc="end the exchange after this many re-solves in a row without success (the dense "
                                                "check then decides); null: every round of refinements")
    stall_iterations: int | None = integer(ge=2, le=100000, nullable=True,
                                           doc="end an IPOPT solve whose objective stayed within stall_tolerance over this many "
                                               "iterations, at its best feasible iterate (backends/stall.py); null: never")
    stall_tolerance: float = number(gt=0.0, lt=1.0, doc="relative objective band of stall_iterations")
    optimality_tolerance: float | None = number(gt=0.0, lt=1.0, nullable=True, doc="of the main solve (null: tolerance)")
    refine_optimality_tolerance: float | None = number(gt=0.0, lt=1.0, nullable=True, doc="of the exchange re-solves (null: tolerance)")
    refine_trigger: float = number(gt=0.0, le=1.0, doc="refine where a dense-grid violation exceeds this fraction of its tolerance")
    tolerance: float = number(gt=0.0, le=1e-2, doc="feasibility tolerance of the solves")
    verify_rate_hz: float = number(gt=0.0, le=1e5, doc="dense verification grid [Hz]")
    max_sole_drift_m: float = number(gt=0.0, le=0.1, doc="verification: allowed sole position drift [m]")
    max_sole_drift_rad: float = number(gt=0.0, le=1.0, doc="verification: allowed sole rotation drift [rad]")
    sample_rate_hz: float = number(gt=0.0, le=1e4, doc="dense samples written to offline.mcap [Hz]")
    render: bool = flag("TinyRenderer snapshot strip of the swing")
    progress: bool = flag("a tqdm bar (stderr) over each solve's evaluations, with the speed at t_h and the worst violation", display=True)
    starts: int = integer(ge=1, le=256, doc="multi-start: solves from perturbed starts; the best verified swing is written")
    start_sigma: float = number(ge=0.0, le=0.5, doc="multi-start: joint coefficient noise of starts 1.., fraction of each joint's range")
    start_hit_time_spread_s: float = number(ge=0.0, le=1.0, doc="multi-start: t_h of starts 1.. uniform within +- this of the first's [s]")
    start_seed: int = integer(ge=0, doc="multi-start: seed of the perturbations")
    start_jobs: int = integer(ge=1, le=64, doc="multi-start: starts solved in parallel (joblib processes)")
    start_from: str | None = text(nullable=True, doc="an offline.mcap whose swing is the first start (a warm-started neighbour); "
                                                     "null: the minimum-jerk start")

    def check(self, prefix: str) -> None:
        """Relations between fields, each blamed on the key that breaks it."""
        if self.n_ctrl < max(self.degree + 1, 8):
            raise ConfigError(f"{prefix}n_ctrl", self.n_ctrl, f">= max(degree + 1, 8) = {max(self.degree + 1, 8)} "
                              "(6 boundary conditions, the hit pose and a free coefficient)")
        lo, hi = self.hit_time_bounds_s
        if not lo < hi < self.duration_s:
            raise ConfigError(f"{prefix}hit_time_bounds_s", [lo, hi], f"[lo, hi] with 0 < lo < hi < duration_s = {self.duration_s}")
        if not lo < self.hit_time_init_s < hi:
            raise ConfigError(f"{prefix}hit_time_init_s", self.hit_time_init_s, f"inside hit_time_bounds_s ({lo} < t < {hi})")
        if self.yaw_moment and self.friction_mu is None:
            raise ConfigError(f"{prefix}yaw_moment", self.yaw_moment, "false, or set offline.friction_mu (the yaw limit is mu f_z rho)")
        for pair in self.extra_collision_pairs:
            if not isinstance(pair, list) or len(pair) != 2 or pair[0] == pair[1] or not all(isinstance(x, str) for x in pair):
                raise ConfigError(f"{prefix}extra_collision_pairs", list(self.extra_collision_pairs),
                                  "a list of [link_a, link_b] pairs of two different links")
        if not self.collision_softness_m < self.collision_margin_m:
            raise ConfigError(f"{prefix}collision_softness_m", self.collision_softness_m,
                              f"0 <= s < {prefix}collision_margin_m ({self.collision_margin_m})")
        if self.collision_scope == "all" and self.collision and self.collision_geometry != "boxes":
            raise ConfigError(f"{prefix}collision_scope", self.collision_scope,
                              f"'listed' with {prefix}collision_geometry={self.collision_geometry} "
                              "('all' checks the boxes PyBullet collides)")
        if self.start_from is not None and not Path(self.start_from).is_file():
            raise ConfigError(f"{prefix}start_from", self.start_from, "an existing offline.mcap, or null")
        for key in ("solver", "refine_solver"):
            if getattr(self, key) not in backend_names():
                raise ConfigError(f"{prefix}{key}", getattr(self, key), backend_names())
