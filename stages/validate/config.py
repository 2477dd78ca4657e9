"""The ``validate`` config group's schema (defaults: ``conf/validate/default.yaml``): PyBullet validation."""

from __future__ import annotations

from dataclasses import dataclass

from swingopt.pipeline.errors import ConfigError
from swingopt.pipeline.schema import choice, flag, free, integer, number, numbers, section, text
from swingopt.stages.validate.tracking import GAIN_FORMS, GAIN_GROUPS

VALIDATE_VARIANTS = ("stabiliser_off", "ball")
"""Extra runs of the validate stage beside the nominal one."""
DELAY_COMPENSATIONS = ("model", "first_order", "none")
"""How the controller meets its actuation delay (``validate.delay_compensation``, stages/validate/control.py)."""


@dataclass
class StabiliserConf:
    """ZMP stabiliser (``validate.stabiliser``; Kajita et al. 2010 in spirit, see stages/validate/stabiliser.py)."""

    enabled: bool = flag("the stabiliser corrects the leg references")
    k_com: float = number(ge=0.0, le=100.0, doc="COM error -> ZMP target [1]")
    k_com_velocity: float = number(ge=0.0, le=10.0, doc="COM velocity error -> ZMP target [s]")
    ankle_damping: float = number(gt=0.0, le=1e6, doc="D of the ankle damping control [N m s/rad]")
    ankle_recovery_s: float = number(gt=0.0, le=100.0, doc="T of the ankle damping control [s]")
    max_ankle_offset_rad: float = number(gt=0.0, le=1.0, doc="largest ankle offset [rad]")
    k_hip: float = number(ge=0.0, le=100.0, doc="COM error -> hip offset rate [1/s]")
    hip_recovery_s: float = number(gt=0.0, le=100.0, doc="hip offset recovery time [s]")
    max_hip_offset_m: float = number(gt=0.0, le=0.5, doc="largest hip offset [m]")
    k_posture: float = number(ge=0.0, le=100.0, doc="root roll/pitch error -> hip rotation [1]")
    zmp_limit_margin_m: float = number(ge=0.0, le=0.2, doc="ZMP target kept this far inside the support polygon [m]")


@dataclass
class ValidateLimitsConf:
    """Failure thresholds of the validator (``validate.limits``); see stages/validate/measure.py."""

    fall_height_drop_m: float = number(gt=0.0, le=2.0, doc="root drop below the plan that counts as a fall [m]")
    fall_tilt_deg: float = number(gt=0.0, le=90.0, doc="root tilt that counts as a fall [deg]")
    max_slip_m: float = number(gt=0.0, le=1.0, doc="sole slip that fails the run [m]")
    max_slip_yaw_deg: float = number(gt=0.0, le=180.0, doc="sole turn that fails the run [deg]")
    zmp_tolerance_m: float = number(gt=0.0, le=0.5, doc="measured ZMP allowed outside the polygon [m]")
    max_saturation_s: float = number(gt=0.0, le=10.0, doc="torque clipping that fails the run [s]")
    velocity_tolerance: float = number(gt=0.0, le=10.0, doc="allowed overspeed as a fraction of the limit")
    max_overspeed_s: float = number(gt=0.0, le=10.0, doc="overspeed that fails the run [s]")
    impact_window_s: float = number(ge=0.0, le=1.0, doc="overspeed starting this soon after the ball's contact is impact_overspeed [s]")
    max_racket_error_m: float = number(gt=0.0, le=1.0, doc="sweet-spot error at t_h that fails the run [m]")
    max_speed_error: float = number(gt=0.0, le=10.0, doc="relative speed error at t_h that fails the run")
    lift_threshold_m: float = number(gt=0.0, le=0.1, doc="toe / heel height that counts as lift-off [m]")


@dataclass
class BallConf:
    """Tennis ball of the ``ball`` variant (``validate.ball``; stages/validate/ball.py)."""

    mass_kg: float = number(gt=0.0, le=1.0, doc="ball mass [kg]")
    radius_m: float = number(gt=0.0, le=0.2, doc="ball radius [m]")
    restitution: float = number(gt=0.0, le=1.0, doc="coefficient of restitution e")
    speed_m_s: float = number(gt=0.0, le=100.0, doc="incoming speed at t_h [m/s]")
    lead_time_s: float = number(gt=0.0, le=2.0, doc="launched this long before t_h [s]")
    face_half_thickness_m: float = number(ge=0.0, le=0.1, doc="half the racket frame thickness: the ball meets the face this far out [m]")


@dataclass
class RobustnessConf:
    """Perturbed re-runs (``validate.robustness``): one run per value, the rest nominal."""

    enabled: bool = flag("run the perturbed cases")
    mass_scales: list[float] = numbers(ge=0.5, le=1.5, doc="every link mass and inertia x factor")
    friction_mus: list[float] = numbers(gt=0.0, le=2.0, doc="floor friction mu")
    delays_s: list[float] = numbers(ge=0.0, le=0.1, doc="actuation delay [s]")
    push_forces_n: list[float] = numbers(ge=-2000.0, le=2000.0, doc="lateral (+y) push on the root at t_h [N]")
    push_duration_s: float = number(gt=0.0, le=10.0, doc="push duration [s]")


@dataclass
class ValidateConf:
    """PyBullet validation (``validate``; stages/validate/)."""

    preset: str = text(doc="name of the preset")
    friction_mu: float = number(gt=0.0, le=2.0, doc="floor-sole friction")
    time_step_s: float = number(ge=1e-4, le=5e-3, doc="simulation and control step [s]")
    solver_iterations: int = integer(ge=1, le=10000, doc="PyBullet constraint-solver iterations per step")
    time_scale: float = number(ge=0.2, le=5.0, doc="> 1 runs the plan faster (1.3 = 30 % faster)")
    settle_s: float = number(ge=0.0, le=10.0, doc="standing in the initial key pose before the swing [s]")
    hold_s: float = number(ge=0.0, le=10.0, doc="holding the final pose after it [s]")
    feedforward: bool = flag("inverse-dynamics torques of the plan")
    delay_compensation: str = choice(*DELAY_COMPENSATIONS, doc="under an actuation delay d, the command is computed "
                                     "for the step it acts at, the plan d ahead: model (the state d ahead from the "
                                     "nominal model over the pending commands), first_order (the arms' and head's "
                                     "positions q + q' d), none")
    feedforward_split: str = choice("cone", "cop", doc="ground wrench split of the feed-forward")
    gains: dict[str, dict[str, float]] = free(doc="joint PD gains per group: {kp, kd} or {frequency_hz, damping_ratio[, "
                                              "min_inertia_kg_m2[, max_inertia_ratio]]}")
    stabiliser: StabiliserConf = section(StabiliserConf)
    limits: ValidateLimitsConf = section(ValidateLimitsConf)
    variants: list[str] = choice(*VALIDATE_VARIANTS, many=True, doc="extra runs shown in the report")
    ball: BallConf = section(BallConf)
    robustness: RobustnessConf = section(RobustnessConf)
    collision_scope: str = choice("all", "plan", doc="all: every candidate pair; plan: robot.yaml collision_pairs only")
    stop_on_failure: bool = flag("end a run shortly after its first failure")
    tail_s: float = number(ge=0.0, le=10.0, doc="a run goes on this long after its first failure [s]")
    model_period_s: float = number(gt=0.0, le=1.0, doc="refresh period of the PD's group inertias (mass matrix) [s]")
    sample_rate_hz: float = number(gt=0.0, le=1e4, doc="rate of /validate/samples [Hz]")
    progress_every_s: float = number(ge=0.0, le=1e3, display=True, doc="progress line every this many simulated seconds (0: never)")
    render: bool = flag("snapshot strip")
    video: bool = flag("animated GIF of the run (TinyRenderer, slow)")
    video_fps: float = number(gt=0.0, le=120.0, doc="frames per second of the GIF")

    def check(self, prefix: str) -> None:
        """The gain groups and the sample rate against the control rate."""
        for group in GAIN_GROUPS:
            if group not in self.gains:
                raise ConfigError(f"{prefix}gains.{group}", None, "{kp, kd} or {frequency_hz, damping_ratio}",
                                  f"groups needed: {', '.join(GAIN_GROUPS)}")
        for group, g in self.gains.items():
            if group not in GAIN_GROUPS:
                raise ConfigError(f"{prefix}gains.{group}", dict(g), list(GAIN_GROUPS))
            if not isinstance(g, dict) or set(g) not in GAIN_FORMS:
                raise ConfigError(f"{prefix}gains.{group}", g, "{kp, kd} [N m/rad, N m s/rad] or {frequency_hz, damping_ratio} "
                                  "[Hz, 1] with an optional min_inertia_kg_m2 [kg m^2] (and with it an optional max_inertia_ratio)")
            for k, x in g.items():
                rule = number(ge=1.0, le=1e6) if k == "max_inertia_ratio" else number(ge=0.0, le=1e6)
                rule.metadata["rule"].check(f"{prefix}gains.{group}.{k}", x)
        if self.sample_rate_hz > 1 / self.time_step_s:
            raise ConfigError(f"{prefix}sample_rate_hz", self.sample_rate_hz, f"<= the control rate {1 / self.time_step_s:.0f} Hz")
