"""Messages of ``keypose.mcap`` (one dataclass per channel). :class:`SupportPolygon` is also on offline and validate."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from swingopt.pipeline.messages import doc, message

POSE_TOPIC = "/keypose/poses"
SUPPORT_TOPIC = "/keypose/support"


@message("swingopt.KeyPose")
@dataclass
class KeyPose:
    """One key pose (theta_0, theta_h or theta_f) solved with fixed flat feet."""

    name: str = field(metadata=doc("initial, hitting or final"))
    index: int
    dof_names: list[str]
    q: list[float] = field(metadata=doc("39: root pose then joints [m, rad]"))
    joint_names: list[str]
    table_deg: list[float] = field(metadata=doc("Table I angles [deg]"))
    solved_deg: list[float] = field(metadata=doc("solved joint angles [deg]"))
    lower_deg: list[float]
    upper_deg: list[float]
    fixed: list[bool] = field(metadata=doc("held at Table I (head, left arm)"))
    residuals: dict[str, float] = field(metadata=doc("sole residuals [m, rad] and joint_limit_violation_rad of the solved pose"))
    table_residuals: dict[str, float] = field(metadata=doc("the same for the literal Table I angles with the best-fit root"))
    iterations: int
    weighted_rms_deviation_deg: float


@dataclass
class SoleOnFloor:
    """A fixed sole r_L / r_R."""

    xyz: list[float] = field(metadata=doc("sole centre [m]"))
    yaw_rad: float
    corners_xy: list[list[float]] = field(metadata=doc("4 corners [m]"))


@message("swingopt.SupportPolygon")
@dataclass
class SupportPolygon:
    """The fixed soles and the support polygon S(r_L, r_R) of Eqs. 14-15."""

    left_sole: SoleOnFloor
    right_sole: SoleOnFloor
    hull_xy: list[list[float]] = field(metadata=doc("the support polygon, counter-clockwise [m]"))


CHANNELS: dict[str, Any] = {POSE_TOPIC: KeyPose, SUPPORT_TOPIC: SupportPolygon}
