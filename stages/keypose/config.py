"""The ``keypose`` config group's schema (defaults: ``conf/keypose/table1.yaml``): Table I and the IK settings."""

from __future__ import annotations

from dataclasses import dataclass

from swingopt.pipeline.errors import ConfigError
from swingopt.pipeline.schema import Rule, flag, integer, mapping, number, numbers, section, texts


@dataclass
class FootConf:
    """A fixed sole pose r_L / r_R: sole-centre position and yaw; the sole is flat (roll = pitch = 0)."""

    xyz: list[float] = numbers(length=3, ge=-10.0, le=10.0, doc="sole centre in the world [m]")
    yaw_deg: float = number(ge=-360.0, le=360.0, doc="sole yaw [deg]")


@dataclass
class FeetConf:
    """Fixed sole poses (``keypose.feet``, Eq. 11); ``from_initial_pose`` takes them from the initial key pose."""

    from_initial_pose: bool = flag("take r_L, r_R from the initial key pose (sole xy and yaw, flat on z = 0)")
    left: FootConf = section(FootConf)
    right: FootConf = section(FootConf)


@dataclass
class KeyposeConf:
    """Key-pose IK (``keypose``): Table I angles and the IK settings."""

    pose_names: list[str] = texts(doc="the three key poses: initial, hitting, final")
    angles_deg: dict[str, list[float]] = mapping(Rule("number", ge=-360.0, le=360.0, many=True, length=3),
                                                 doc="joint -> one angle per pose [deg]")
    held_joints: list[str] | None = texts(nullable=True, doc="joints held at their key-pose value (null: robot.yaml held_joints)")
    weights: dict[str, float] = mapping(Rule("number", ge=0.0, le=1e6), doc="joint -> weight of its deviation (default 1)")
    feet: FeetConf = section(FeetConf)
    tolerance: float = number(gt=0.0, le=1e-4, doc="IK residual tolerance [m], [rad]")
    max_iterations: int = integer(ge=1, le=10000, doc="IK iterations per pose")
    render: bool = flag("TinyRenderer pictures of the poses")

    def check(self, prefix: str) -> None:
        """Three distinct pose names."""
        if len(self.pose_names) != 3 or len(set(self.pose_names)) != 3:
            raise ConfigError(f"{prefix}pose_names", list(self.pose_names), "three distinct names (initial, hitting, final)")


__all__ = ["FootConf", "FeetConf", "KeyposeConf"]
