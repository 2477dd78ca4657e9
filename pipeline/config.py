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
    band_schedule: list[float] = field(default_factory=lambda: [3e-3, 1e-3])  # looser bands solved first [m]
    zmp_margin_m: float = 0.02  # epsilon_b of Eq. 14 [m]
    collision_margin_m: float = 0.03  # epsilon_c of Eq. 13 [m]
    soles: bool = True  # Eq. 11 (off: a plan with the feet constraint removed, e.g. to show the validator says no)
    zmp: bool = True
    collision: bool = True
    torque_limit_fraction: Optional[float] = None  # beyond the paper: |tau_j| <= fraction * peak torque (null: off)
    friction_mu: Optional[float] = None  # beyond the paper: friction cone of each sole (null: off)
    yaw_moment: bool = False  # beyond the paper: |yaw moment of each sole| <= mu f_z rho (needs friction_mu)
    solver: str = "snopt"  # slsqp | snopt | ipopt (docs/solver_choice.md)
    max_iterations: int = 300  # per band of the schedule
    refinements: int = 2  # exchange steps: add dense-grid violation times to the grid and re-solve
    tolerance: float = 1e-6
    verify_rate_hz: float = 1000.0
    max_sole_drift_m: float = 5e-4  # verification: allowed sole position drift on the dense grid [m]
    max_sole_drift_rad: float = 1e-3  # verification: allowed sole rotation drift [rad]
    sample_rate_hz: float = 500.0  # dense samples written to offline.mcap
    render: bool = True


@dataclass
class ReportConf:
    """HTML report (``report``)."""

    enabled: bool = True
    filename: str = "report.html"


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
    if off.friction_mu is not None and not 0 < off.friction_mu <= 2:
        raise ConfigError("offline.friction_mu", off.friction_mu, "null or 0 < mu <= 2")
    if off.yaw_moment and off.friction_mu is None:
        raise ConfigError("offline.yaw_moment", off.yaw_moment, "false, or set offline.friction_mu (the yaw limit is mu f_z rho)")
    if any(b <= 0 for b in off.band_schedule):
        raise ConfigError("offline.band_schedule", list(off.band_schedule), "positive band widths [m]")
    from swingopt.stages.offline.backends_registry import backend_names

    if off.solver not in backend_names():
        raise ConfigError("offline.solver", off.solver, backend_names())
    for s in conf.stages:
        if s not in PIPELINE_STAGES:
            raise ConfigError("stages", s, list(PIPELINE_STAGES))
    if not conf.report.filename.endswith(".html") or "/" in conf.report.filename:
        raise ConfigError("report.filename", conf.report.filename, "a file name ending in .html (no folder)")
    return conf
