"""Assemble the swing model: a robot URDF plus a racket held in the hand frame.

The racket link ``RACKET`` hangs on a fixed joint ``RACKET_GRIP`` from the robot's
hand frame (``robot.yaml: hand_frame``). Its origin and axes are the racket frame of
:mod:`swingopt.robots.racket` (origin at the grip point, +x handle to head, +z the
face normal n); ``grip_xyz`` and ``grip_rpy_deg`` place that frame in the hand frame.
A massless frame ``RACKET_SWEET_SPOT`` sits at the sweet spot with the racket's axes,
so its z axis is the face normal n of Eq. 9.

The assembled URDF is what every stage uses; it is written next to the artefacts
and attached to them, so a run can always be re-examined.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from swingopt.pipeline.atomic import atomic_write_text
from swingopt.pipeline.errors import ConfigError, RobotModelError
from swingopt.robots.description import RobotDescription
from swingopt.robots.racket import RacketModel

RACKET_LINK = "RACKET"
SWEET_SPOT_FRAME = "RACKET_SWEET_SPOT"
INERTIA_INDEX = {"ixx": (0, 0), "ixy": (0, 1), "ixz": (0, 2), "iyy": (1, 1), "iyz": (1, 2), "izz": (2, 2)}


@dataclass(frozen=True)
class RacketMount:
    """Pose of the racket frame in the hand frame.

    Attributes:
        grip_xyz: (3,) racket-frame origin in the hand frame [m].
        grip_rpy_deg: (3,) racket-frame orientation in the hand frame, URDF roll-pitch-yaw [deg].
    """

    grip_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    grip_rpy_deg: tuple[float, float, float] = (180.0, 0.0, 0.0)

    def validate(self, key: str = "robot.racket_mount") -> None:
        for name, v in (("grip_xyz", self.grip_xyz), ("grip_rpy_deg", self.grip_rpy_deg)):
            if len(v) != 3 or not all(np.isfinite(float(x)) for x in v):
                raise ConfigError(f"{key}.{name}", list(v), "3 finite numbers")
        if np.linalg.norm(self.grip_xyz) > 0.3:
            raise ConfigError(f"{key}.grip_xyz", list(self.grip_xyz), "within 0.3 m of the hand frame")


def _fmt(v) -> str:
    return " ".join(repr(float(x)) for x in v)


def assemble_urdf(desc: RobotDescription, racket: RacketModel, mount: RacketMount) -> str:
    """Return the robot's URDF text with the racket and its sweet-spot frame added.

    Raises:
        RobotModelError: the robot URDF is unreadable or lacks the hand frame.
    """
    try:
        tree = ET.parse(desc.urdf_path)
    except (OSError, ET.ParseError) as exc:
        raise RobotModelError(desc.urdf_path, f"cannot read URDF: {exc}") from None
    robot = tree.getroot()
    links = {str(e.get("name")) for e in robot.findall("link")}
    if desc.hand_frame not in links:
        raise RobotModelError(desc.urdf_path, f"hand frame {desc.hand_frame!r} is not a link", sorted(links))
    for name in (RACKET_LINK, SWEET_SPOT_FRAME):
        if name in links:
            raise RobotModelError(desc.urdf_path, f"URDF already has a link named {name!r}")
    i = racket.inertia
    link = ET.SubElement(robot, "link", name=RACKET_LINK)
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "origin", xyz=_fmt(racket.com), rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=repr(float(racket.mass)))
    ET.SubElement(inertial, "inertia", {k: repr(float(i[a, b])) for k, (a, b) in INERTIA_INDEX.items()})
    for box in racket.collision_boxes:
        for tag in ("visual", "collision"):
            el = ET.SubElement(link, tag)
            ET.SubElement(el, "origin", xyz=_fmt(box.center), rpy="0 0 0")
            geom = ET.SubElement(el, "geometry")
            ET.SubElement(geom, "box", size=_fmt(box.size))
            if tag == "visual":
                mat = ET.SubElement(el, "material", name=f"racket_{box.name}")
                ET.SubElement(mat, "color", rgba="0.15 0.15 0.15 1" if box.name == "handle" else "0.85 0.75 0.1 1")
    joint = ET.SubElement(robot, "joint", name="RACKET_GRIP", type="fixed")
    ET.SubElement(joint, "parent", link=desc.hand_frame)
    ET.SubElement(joint, "child", link=RACKET_LINK)
    ET.SubElement(joint, "origin", xyz=_fmt(mount.grip_xyz), rpy=_fmt(np.radians(mount.grip_rpy_deg)))
    ss = ET.SubElement(robot, "link", name=SWEET_SPOT_FRAME)
    ss_in = ET.SubElement(ss, "inertial")
    ET.SubElement(ss_in, "origin", xyz="0 0 0")
    ET.SubElement(ss_in, "mass", value="0")
    ET.SubElement(ss_in, "inertia", ixx="0", ixy="0", ixz="0", iyy="0", iyz="0", izz="0")
    sj = ET.SubElement(robot, "joint", name="RACKET_SWEET_SPOT_fixed", type="fixed")
    ET.SubElement(sj, "parent", link=RACKET_LINK)
    ET.SubElement(sj, "child", link=SWEET_SPOT_FRAME)
    ET.SubElement(sj, "origin", xyz=_fmt(racket.sweet_spot), rpy="0 0 0")
    ET.indent(tree, space="  ")
    return ET.tostring(robot, encoding="unicode") + "\n"


def write_urdf(text: str, path: Path) -> Path:
    """Write an assembled URDF atomically and return its path."""
    atomic_write_text(path, text)
    return path
