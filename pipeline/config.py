"""Structured configuration: Hydra's schema and the up-front validation of values.

``SwingoptConf`` is registered in Hydra's ConfigStore as ``swingopt_schema`` and is
the first entry of ``conf/config.yaml``'s defaults list, so Hydra rejects unknown
keys and wrong types while composing. :func:`validate` then checks values (ranges,
names) and returns the typed object; every failure is a
:class:`~swingopt.pipeline.errors.ConfigError` naming the dotted key, the value and
what is allowed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf

from swingopt.pipeline.errors import ConfigError

#: Stages of the product, in data-flow order. Only some are implemented yet.
PIPELINE_STAGES = ("model", "keypose", "offline", "patterns", "validate", "online")


@dataclass
class RacketConf:
    """Racket geometry and mass (``robot.racket``); see :class:`swingopt.robots.racket.RacketSpec`."""

    length: float = 0.685  # butt to tip [m]
    mass: float = 0.300  # [kg]
    head_length: float = 0.32  # [m]
    head_width: float = 0.25  # [m]
    handle_length: float = 0.20  # [m]
    handle_radius: float = 0.0145  # [m]
    frame_thickness: float = 0.02  # [m]
    grip_offset: float = 0.09  # butt -> grip point [m]
    sweet_spot_from_butt: float = 0.50  # [m]
    handle_mass: float = 0.10  # grip + butt + shaft [kg]; sets the balance point (0.342 m from the butt)


@dataclass
class RacketMountConf:
    """Racket frame in the hand frame (``robot.racket_mount``)."""

    grip_xyz: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # [m]
    grip_rpy_deg: list[float] = field(default_factory=lambda: [180.0, 0.0, 0.0])  # URDF rpy [deg]


@dataclass
class RobotConf:
    """Which robot (``robot``): a built-in name, or any folder via ``dir``."""

    name: str = "jaxon"
    dir: Optional[str] = None  # robot folder with robot.yaml; null = built-in robots/<name>
    racket: RacketConf = field(default_factory=RacketConf)
    racket_mount: RacketMountConf = field(default_factory=RacketMountConf)


@dataclass
class FootConf:
    """A fixed sole pose r_L / r_R: sole-centre position [m] and yaw [deg]; the sole is flat (roll = pitch = 0)."""

    xyz: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    yaw_deg: float = 0.0


@dataclass
class FeetConf:
    """Fixed sole poses (``keypose.feet``); ``from_initial_pose`` takes them from the initial key pose."""

    from_initial_pose: bool = True
    left: FootConf = field(default_factory=FootConf)
    right: FootConf = field(default_factory=FootConf)


@dataclass
class KeyposeConf:
    """Key-pose IK (``keypose``): Table I angles and the IK settings."""

    pose_names: list[str] = field(default_factory=lambda: ["initial", "hitting", "final"])
    angles_deg: dict[str, list[float]] = field(default_factory=dict)  # joint -> one angle per pose [deg]
    held_joints: Optional[list[str]] = None  # null = robot.yaml held_joints (head, left arm)
    weights: dict[str, float] = field(default_factory=dict)  # joint -> weight of its deviation (default 1)
    feet: FeetConf = field(default_factory=FeetConf)
    tolerance: float = 1e-10  # IK residual tolerance [m], [rad]
    max_iterations: int = 100
    render: bool = True  # TinyRenderer pictures of the poses


@dataclass
class OfflineConf:
    """Offline swing optimisation (``offline``; paper Sec. III). Presets: conf/offline/*.yaml."""

    preset: str = "paper"
    n_ctrl: int = 14  # m, control points per DoF
    degree: int = 5  # n, B-spline degree (the paper's "order 5", a C^4 curve)
    duration_s: float = 2.6  # t_f [s]
    weight: float = 0.999995  # w of Eq. 9
    hit_time_init_s: float = 1.6  # initial guess of t_h [s]
    hit_time_bounds_s: list[float] = field(default_factory=lambda: [0.6, 2.0])
    grid_rate_hz: float = 20.0  # constraint grid of Eqs. 11, 13, 14 [Hz]
    sole_band_m: float = 1e-4  # Eq. 11 band half-width, position [m]
    sole_band_rad: float = 2e-4  # Eq. 11 band half-width, rotation [rad]
    band_schedule: list[float] = field(default_factory=list)  # looser bands solved first [m] (a homotopy; IPOPT needs none)
    zmp_margin_m: float = 0.02  # epsilon_b of Eq. 14 [m]
    collision_margin_m: float = 0.03  # epsilon_c of Eq. 13 [m]
    soles: bool = True  # Eq. 11 (off: a plan with the feet constraint removed, e.g. to show the validator says no)
    zmp: bool = True
    collision: bool = True
    extra_collision_pairs: list[list[str]] = field(default_factory=list)  # Eq. 13 pairs beyond robot.yaml collision_pairs, e.g. [[RACKET, LARM_LINK6]]
    collision_softness_m: float = 0.0  # boxes: s of the soft minimum over a link pair's box pairs [m] (0: exact min; robots/box_distance.py)
    collision_geometry: str = "boxes"  # Eq. 13 distance: capsules (inside each link's main box) | boxes (the URDF boxes PyBullet collides; docs/offline.md)
    torque_limit_fraction: Optional[float] = None  # beyond the paper: |tau_j| <= fraction * peak torque (null: off)
    torque_screen: Optional[float] = 0.25  # torque rows start for joints with |tau| >= this fraction of the limit at the warm start; the exchange adds the rest (null: all)
    friction_mu: Optional[float] = None  # beyond the paper: friction cone of each sole (null: off)
    yaw_moment: bool = False  # beyond the paper: |yaw moment of each sole| <= mu f_z rho (needs friction_mu)
    contact_wrench_mu: Optional[float] = None  # beyond the paper: the ground wrench inside both soles' contact wrench cone (corner forces in friction pyramids of this mu; robots/wrench_cone.py); null: off
    solver: str = "casadi_ipopt"  # main solve: slsqp | snopt | ipopt | casadi_ipopt (docs/solver_choice.md)
    refine_solver: str = "snopt"  # the exchange re-solves, warm-started near the optimum (docs/solver_choice.md)
    max_iterations: int = 300  # per solve
    refinements: int = 3  # exchange steps: add dense-grid violation times to the families' grids and re-solve
    optimality_tolerance: Optional[float] = None  # of the main solve (feasibility stays ``tolerance``); null: ``tolerance``
    refine_optimality_tolerance: Optional[float] = 1e-4  # of the exchange re-solves (feasibility stays ``tolerance``); null: ``tolerance``
    refine_trigger: float = 0.5  # a family is refined where its dense-grid violation exceeds this fraction of its tolerance
    tolerance: float = 1e-6
    verify_rate_hz: float = 1000.0
    max_sole_drift_m: float = 5e-4  # verification: allowed sole position drift on the dense grid [m]
    max_sole_drift_rad: float = 1e-3  # verification: allowed sole rotation drift [rad]
    sample_rate_hz: float = 500.0  # dense samples written to offline.mcap
    render: bool = True


def _default_gains() -> dict[str, dict[str, float]]:
    return {"legs": {"kp": 1500.0, "kd": 10.0}, "ankles": {"kp": 500.0, "kd": 3.0}, "torso": {"kp": 2000.0, "kd": 15.0},
            "arms": {"frequency_hz": 10.0, "damping_ratio": 1.0}, "head": {"frequency_hz": 5.0, "damping_ratio": 1.0}}


@dataclass
class StabiliserConf:
    """ZMP stabiliser (``validate.stabiliser``; Kajita et al. 2010 in spirit, see stages/validate/stabiliser.py)."""

    enabled: bool = True
    k_com: float = 1.0  # COM error -> ZMP target [1]
    k_com_velocity: float = 0.1  # COM velocity error -> ZMP target [s]
    ankle_damping: float = 100.0  # D of the ankle damping control [N m s/rad]
    ankle_recovery_s: float = 0.5  # T of the ankle damping control [s]
    max_ankle_offset_rad: float = 0.1
    k_hip: float = 2.0  # COM error -> hip offset rate [1/s]
    hip_recovery_s: float = 1.0  # [s]
    max_hip_offset_m: float = 0.03
    k_posture: float = 0.5  # root roll/pitch error -> hip rotation [1]
    zmp_limit_margin_m: float = 0.01  # ZMP target kept this far inside the support polygon [m]


@dataclass
class ValidateLimitsConf:
    """Failure thresholds of the validator (``validate.limits``); see stages/validate/measure.py."""

    fall_height_drop_m: float = 0.15
    fall_tilt_deg: float = 30.0
    max_slip_m: float = 0.05
    max_slip_yaw_deg: float = 10.0
    zmp_tolerance_m: float = 0.005
    max_saturation_s: float = 0.05
    velocity_tolerance: float = 0.10
    max_overspeed_s: float = 0.02
    max_racket_error_m: float = 0.05
    max_speed_error: float = 0.05
    lift_threshold_m: float = 0.002


@dataclass
class BallConf:
    """Tennis ball of the ``ball`` variant (``validate.ball``; stages/validate/ball.py)."""

    mass_kg: float = 0.057
    radius_m: float = 0.033
    restitution: float = 0.75
    speed_m_s: float = 10.0  # incoming speed at t_h [m/s]
    lead_time_s: float = 0.15  # launched this long before t_h [s]


@dataclass
class RobustnessConf:
    """Perturbed re-runs (``validate.robustness``): one run per value, the rest nominal."""

    enabled: bool = False
    mass_scales: list[float] = field(default_factory=lambda: [0.9, 1.1])  # every link mass and inertia x factor
    friction_mus: list[float] = field(default_factory=lambda: [0.5, 0.6, 0.7, 0.9, 1.0])
    delays_s: list[float] = field(default_factory=lambda: [0.005, 0.01])  # actuation delay [s]
    push_forces_n: list[float] = field(default_factory=lambda: [50.0, 100.0])  # lateral (+y) push on the root at t_h [N]
    push_duration_s: float = 0.1


@dataclass
class ValidateConf:
    """PyBullet validation (``validate``; stages/validate/). Presets: conf/validate/*.yaml."""

    preset: str = "default"
    friction_mu: float = 0.8
    time_step_s: float = 0.001
    solver_iterations: int = 50
    time_scale: float = 1.0  # > 1 runs the plan faster (1.3 = 30 % faster)
    settle_s: float = 0.3
    hold_s: float = 0.5
    feedforward: bool = True
    feedforward_split: str = "cone"  # ground wrench split of the feed-forward: cone (corner forces in friction pyramids) | cop (CoP near each sole centre)
    gains: dict[str, dict[str, float]] = field(default_factory=_default_gains)
    stabiliser: StabiliserConf = field(default_factory=StabiliserConf)
    limits: ValidateLimitsConf = field(default_factory=ValidateLimitsConf)
    variants: list[str] = field(default_factory=lambda: ["stabiliser_off", "ball"])
    ball: BallConf = field(default_factory=BallConf)
    robustness: RobustnessConf = field(default_factory=RobustnessConf)
    collision_scope: str = "all"  # all: every candidate pair (stages/validate/run.py); plan: robot.yaml collision_pairs only
    stop_on_failure: bool = True
    sample_rate_hz: float = 500.0  # rate of /validate/samples
    progress_every_s: float = 0.5
    render: bool = True  # snapshot strip
    video: bool = False  # animated GIF of the run (TinyRenderer, slow)
    video_fps: float = 10.0


VALIDATE_VARIANTS = ("stabiliser_off", "ball")
"""Extra runs of the validate stage beside the nominal one."""


@dataclass
class ReportConf:
    """HTML report (``report``)."""

    enabled: bool = True
    filename: str = "report.html"
    include: list[str] = field(default_factory=list)  # extra artefacts of other runs, e.g. [runs/ext/offline.mcap]


@dataclass
class InputsConf:
    """Existing artefacts to use instead of running their stage (``inputs.<stage>=/path/<stage>.mcap``)."""

    model: Optional[str] = None
    keypose: Optional[str] = None
    offline: Optional[str] = None
    patterns: Optional[str] = None
    validate: Optional[str] = None
    online: Optional[str] = None

    def given(self) -> dict[str, str]:
        """Stage -> path of the artefacts that are set."""
        return {k: v for k, v in vars(self).items() if v}


@dataclass
class SwingoptConf:
    """Top-level config (``conf/config.yaml``)."""

    stages: list[str] = field(default_factory=lambda: ["model", "keypose"])
    force: bool = False  # recompute stages even when their artefact is up to date
    torch_threads: int = 1  # torch intra-op threads per job (1 is fastest for these small batches on 2 cores)
    inputs: InputsConf = field(default_factory=InputsConf)
    robot: RobotConf = field(default_factory=RobotConf)
    keypose: KeyposeConf = field(default_factory=KeyposeConf)
    offline: OfflineConf = field(default_factory=OfflineConf)
    validate: ValidateConf = field(default_factory=ValidateConf)
    report: ReportConf = field(default_factory=ReportConf)


def register_configs() -> None:
    """Register the schema with Hydra's ConfigStore (idempotent)."""
    ConfigStore.instance().store(name="swingopt_schema", node=SwingoptConf)


def _positive(key: str, value: Any) -> None:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value) or value <= 0:
        raise ConfigError(key, value, "a finite number > 0")


def validate(cfg: DictConfig | SwingoptConf) -> SwingoptConf:
    """Check every value and return the typed config.

    Raises:
        ConfigError: naming the first invalid key.
    """
    conf: SwingoptConf = OmegaConf.to_object(cfg) if isinstance(cfg, DictConfig) else cfg
    for name, value in vars(conf.robot.racket).items():
        _positive(f"robot.racket.{name}", value)
    for name in ("grip_xyz", "grip_rpy_deg"):
        v = getattr(conf.robot.racket_mount, name)
        if len(v) != 3:
            raise ConfigError(f"robot.racket_mount.{name}", list(v), "a list of 3 numbers")
    kp = conf.keypose
    if len(kp.pose_names) != 3 or len(set(kp.pose_names)) != 3:
        raise ConfigError("keypose.pose_names", list(kp.pose_names), "three distinct names (initial, hitting, final)")
    for joint, angles in kp.angles_deg.items():
        if len(angles) != 3:
            raise ConfigError(f"keypose.angles_deg.{joint}", list(angles), "a list of 3 angles [deg], one per pose")
        for a in angles:
            if not math.isfinite(a):
                raise ConfigError(f"keypose.angles_deg.{joint}", list(angles), "finite angles [deg]")
    for joint, w in kp.weights.items():
        if not (math.isfinite(w) and w >= 0):
            raise ConfigError(f"keypose.weights.{joint}", w, "a finite number >= 0")
    _positive("keypose.tolerance", kp.tolerance)
    if kp.tolerance > 1e-4:
        raise ConfigError("keypose.tolerance", kp.tolerance, "<= 1e-4 (m and rad)")
    if kp.max_iterations < 1:
        raise ConfigError("keypose.max_iterations", kp.max_iterations, "an integer >= 1")
    for side in ("left", "right"):
        foot = getattr(kp.feet, side)
        if len(foot.xyz) != 3:
            raise ConfigError(f"keypose.feet.{side}.xyz", list(foot.xyz), "a list of 3 numbers [m]")
    if conf.torch_threads < 1:
        raise ConfigError("torch_threads", conf.torch_threads, "an integer >= 1")
    off = conf.offline
    if off.degree < 3:
        raise ConfigError("offline.degree", off.degree, "an integer >= 3 (the jerk of Eq. 9 needs a third derivative)")
    if off.n_ctrl < max(off.degree + 1, 8):
        raise ConfigError("offline.n_ctrl", off.n_ctrl, f">= max(degree + 1, 8) = {max(off.degree + 1, 8)} (6 boundary conditions, the hit pose and a free coefficient)")
    for key in ("duration_s", "grid_rate_hz", "sole_band_m", "sole_band_rad", "verify_rate_hz", "sample_rate_hz", "tolerance",
                "max_sole_drift_m", "max_sole_drift_rad"):
        _positive(f"offline.{key}", getattr(off, key))
    if not 0 < off.weight <= 1:
        raise ConfigError("offline.weight", off.weight, "0 < w <= 1")
    for key in ("zmp_margin_m", "collision_margin_m"):
        if getattr(off, key) < 0:
            raise ConfigError(f"offline.{key}", getattr(off, key), ">= 0")
    lo_hi = list(off.hit_time_bounds_s)
    if len(lo_hi) != 2 or not 0 < lo_hi[0] < off.hit_time_init_s < lo_hi[1] < off.duration_s:
        raise ConfigError("offline.hit_time_bounds_s", lo_hi, f"[lo, hi] with 0 < lo < hit_time_init_s = {off.hit_time_init_s} < hi < duration_s = {off.duration_s}")
    if off.torque_limit_fraction is not None and not 0 < off.torque_limit_fraction <= 1:
        raise ConfigError("offline.torque_limit_fraction", off.torque_limit_fraction, "null or 0 < fraction <= 1")
    if off.torque_screen is not None and not 0 <= off.torque_screen <= 1:
        raise ConfigError("offline.torque_screen", off.torque_screen, "null (all joints) or 0 <= fraction <= 1")
    if off.friction_mu is not None and not 0 < off.friction_mu <= 2:
        raise ConfigError("offline.friction_mu", off.friction_mu, "null or 0 < mu <= 2")
    if off.contact_wrench_mu is not None and not 0 < off.contact_wrench_mu <= 2:
        raise ConfigError("offline.contact_wrench_mu", off.contact_wrench_mu, "null or 0 < mu <= 2")
    if off.yaw_moment and off.friction_mu is None:
        raise ConfigError("offline.yaw_moment", off.yaw_moment, "false, or set offline.friction_mu (the yaw limit is mu f_z rho)")
    if any(b <= 0 for b in off.band_schedule):
        raise ConfigError("offline.band_schedule", list(off.band_schedule), "positive band widths [m]")
    from swingopt.stages.offline.backends_registry import backend_names

    for pair in off.extra_collision_pairs:
        if len(pair) != 2 or pair[0] == pair[1]:
            raise ConfigError("offline.extra_collision_pairs", list(off.extra_collision_pairs), "a list of [link_a, link_b] pairs of two different links")
    if not 0 <= off.collision_softness_m < off.collision_margin_m:
        raise ConfigError("offline.collision_softness_m", off.collision_softness_m,
                          f"0 <= s < offline.collision_margin_m ({off.collision_margin_m})")
    if off.collision_geometry not in ("boxes", "capsules"):
        raise ConfigError("offline.collision_geometry", off.collision_geometry, ["boxes", "capsules"])
    if off.solver not in backend_names():
        raise ConfigError("offline.solver", off.solver, backend_names())
    if off.refine_solver not in backend_names():
        raise ConfigError("offline.refine_solver", off.refine_solver, backend_names())
    if off.optimality_tolerance is not None and not 0 < off.optimality_tolerance < 1:
        raise ConfigError("offline.optimality_tolerance", off.optimality_tolerance, "null or 0 < tolerance < 1")
    if off.refine_optimality_tolerance is not None and not 0 < off.refine_optimality_tolerance < 1:
        raise ConfigError("offline.refine_optimality_tolerance", off.refine_optimality_tolerance, "null or 0 < tolerance < 1")
    if not 0 < off.refine_trigger <= 1:
        raise ConfigError("offline.refine_trigger", off.refine_trigger, "0 < fraction <= 1 (of each family's verification tolerance)")
    validate_validate(conf.validate)
    for s in conf.stages:
        if s not in PIPELINE_STAGES:
            raise ConfigError("stages", s, list(PIPELINE_STAGES))
    if not conf.report.filename.endswith(".html") or "/" in conf.report.filename:
        raise ConfigError("report.filename", conf.report.filename, "a file name ending in .html (no folder)")
    for path in conf.report.include:
        if not str(path).endswith(".mcap") or not Path(path).is_file():
            raise ConfigError("report.include", path, "paths of existing .mcap artefact files",
                              "not a .mcap file" if not str(path).endswith(".mcap") else "file not found")
    return conf


def _non_negative(key: str, value: Any) -> None:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value) or value < 0:
        raise ConfigError(key, value, "a finite number >= 0")


def validate_validate(v: ValidateConf) -> None:
    """Check the ``validate`` section.

    Raises:
        ConfigError: naming the first invalid key.
    """
    if v.feedforward_split not in ("cone", "cop"):
        raise ConfigError("validate.feedforward_split", v.feedforward_split, ["cone", "cop"])
    if not 0 < v.friction_mu <= 2:
        raise ConfigError("validate.friction_mu", v.friction_mu, "0 < mu <= 2")
    if not 1e-4 <= v.time_step_s <= 5e-3:
        raise ConfigError("validate.time_step_s", v.time_step_s, "1e-4 <= step <= 5e-3 [s] (the stage runs at 1 kHz by default)")
    if v.solver_iterations < 1:
        raise ConfigError("validate.solver_iterations", v.solver_iterations, "an integer >= 1")
    if not 0.2 <= v.time_scale <= 5:
        raise ConfigError("validate.time_scale", v.time_scale, "0.2 <= s <= 5 (1.3 = 30 % faster)")
    for key in ("settle_s", "hold_s"):
        _non_negative(f"validate.{key}", getattr(v, key))
    from swingopt.stages.validate.tracking import GAIN_GROUPS

    for group in GAIN_GROUPS:
        if group not in v.gains:
            raise ConfigError(f"validate.gains.{group}", None, "{kp, kd} or {frequency_hz, damping_ratio}", f"groups needed: {', '.join(GAIN_GROUPS)}")
    for group, g in v.gains.items():
        if group not in GAIN_GROUPS:
            raise ConfigError(f"validate.gains.{group}", dict(g), list(GAIN_GROUPS))
        keys = set(g)
        if keys not in ({"kp", "kd"}, {"frequency_hz", "damping_ratio"}):
            raise ConfigError(f"validate.gains.{group}", dict(g), "{kp, kd} [N m/rad, N m s/rad] or {frequency_hz, damping_ratio}")
        for k, x in g.items():
            _non_negative(f"validate.gains.{group}.{k}", x)
    st = v.stabiliser
    for key in ("k_com", "k_com_velocity", "k_hip", "k_posture", "zmp_limit_margin_m"):
        _non_negative(f"validate.stabiliser.{key}", getattr(st, key))
    for key in ("ankle_damping", "ankle_recovery_s", "hip_recovery_s", "max_ankle_offset_rad", "max_hip_offset_m"):
        _positive(f"validate.stabiliser.{key}", getattr(st, key))
    for key, value in vars(v.limits).items():
        _positive(f"validate.limits.{key}", value)
    if v.collision_scope not in ("all", "plan"):
        raise ConfigError("validate.collision_scope", v.collision_scope, ["all", "plan"])
    for name in v.variants:
        if name not in VALIDATE_VARIANTS:
            raise ConfigError("validate.variants", name, list(VALIDATE_VARIANTS))
    for key, value in vars(v.ball).items():
        _positive(f"validate.ball.{key}", value)
    if v.ball.restitution > 1:
        raise ConfigError("validate.ball.restitution", v.ball.restitution, "0 < e <= 1")
    r = v.robustness
    for x in r.mass_scales:
        if not 0.5 <= x <= 1.5:
            raise ConfigError("validate.robustness.mass_scales", list(r.mass_scales), "factors in [0.5, 1.5]")
    for x in r.friction_mus:
        if not 0 < x <= 2:
            raise ConfigError("validate.robustness.friction_mus", list(r.friction_mus), "0 < mu <= 2")
    for x in r.delays_s:
        if not 0 <= x <= 0.1:
            raise ConfigError("validate.robustness.delays_s", list(r.delays_s), "delays in [0, 0.1] s")
    for x in r.push_forces_n:
        if not math.isfinite(x) or abs(x) > 2000:
            raise ConfigError("validate.robustness.push_forces_n", list(r.push_forces_n), "finite forces |F| <= 2000 N")
    _positive("validate.robustness.push_duration_s", r.push_duration_s)
    for key in ("sample_rate_hz", "video_fps"):
        _positive(f"validate.{key}", getattr(v, key))
    if v.sample_rate_hz > 1 / v.time_step_s:
        raise ConfigError("validate.sample_rate_hz", v.sample_rate_hz, f"<= the control rate {1 / v.time_step_s:.0f} Hz")
    _non_negative("validate.progress_every_s", v.progress_every_s)
