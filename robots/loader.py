"""From the ``robot`` config to the assembled swing model (robot + racket)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from swingopt.robots.assembly import RacketMount, assemble_urdf
from swingopt.robots.config import RobotConf
from swingopt.robots.description import RobotDescription, load_description, resolve_robot_dir
from swingopt.robots.model import RobotModel
from swingopt.robots.racket import RacketModel, RacketSpec, build_racket


@dataclass(frozen=True)
class SwingModel:
    """The robot holding its racket.

    Attributes:
        desc: robot description (robot.yaml).
        racket: racket geometry and mass properties.
        mount: racket frame in the hand frame.
        urdf: assembled URDF text (robot + racket + sweet-spot frame).
        kinematics: floating-base kinematics of ``urdf``.
    """

    desc: RobotDescription
    racket: RacketModel
    mount: RacketMount
    urdf: str
    kinematics: RobotModel


def racket_spec(conf: RobotConf) -> RacketSpec:
    """The validated racket spec of a robot config."""
    spec = RacketSpec(**{k: float(v) for k, v in asdict(conf.racket).items()})
    spec.validate()
    return spec


def build_swing_model(conf: RobotConf, urdf: str | None = None) -> SwingModel:
    """Assemble robot + racket from config (or use an already assembled ``urdf``).

    Raises:
        RobotModelError: unknown robot, missing or malformed robot files.
        ConfigError: invalid racket values.
    """
    desc = load_description(resolve_robot_dir(conf.name, conf.dir))
    racket = build_racket(racket_spec(conf))
    mount = RacketMount(tuple(conf.racket_mount.grip_xyz), tuple(conf.racket_mount.grip_rpy_deg))
    mount.validate()
    if urdf is None:
        urdf = assemble_urdf(desc, racket, mount)
    return SwingModel(desc, racket, mount, urdf, RobotModel(urdf, source=str(desc.urdf_path)))
