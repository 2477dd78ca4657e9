"""Robot figures: the kinematic, inertial and geometric data a URDF is built from.

The figures file (``robots/<name>/figures.yaml``) follows the layout of the
JAXON_JVRC figures: ``joints`` (actuated), ``fixed_in_this_project`` (joints
frozen as fixed children so no mass is lost), ``links`` (mass, COM, inertia
about the COM, boxes), ``frames`` (named end frames such as sole centres) and
optionally ``paper_velocity_limits`` (joint-name prefix -> |velocity| [rad/s]).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from swingopt.pipeline.errors import RobotModelError


@dataclass(frozen=True)
class BoxFigure:
    """A box of a link: centre [m] and full edge lengths [m] in the link frame."""

    center: tuple[float, ...]
    size: tuple[float, ...]
    rotation_axis_angle: tuple[float, ...] | None = None  # axis (3,), angle [rad]


@dataclass(frozen=True)
class LinkFigure:
    """Inertial and geometric figures of one link (mass [kg], com [m], inertia [kg m^2] about com)."""

    name: str
    mass: float
    com: tuple[float, ...]
    inertia: dict[str, float]
    boxes: tuple[BoxFigure, ...]


@dataclass(frozen=True)
class JointFigure:
    """One joint: origin in the parent link frame [m], axis, limits [rad], |velocity| [rad/s], peak torque [N m]."""

    name: str
    parent: str
    child: str
    origin_xyz: tuple[float, ...]
    axis: tuple[float, ...]
    lower: float | None
    upper: float | None
    velocity: float | None
    peak_torque: float | None
    origin_rotation_axis_angle: tuple[float, ...] | None = None
    actuated: bool = True


@dataclass(frozen=True)
class FrameFigure:
    """A named frame rigidly attached to a link (xyz [m], rotation axis-angle in degrees)."""

    name: str
    parent: str
    xyz: tuple[float, ...]
    rotation_axis_angle_deg: tuple[float, ...] | None = None


@dataclass(frozen=True)
class RobotFigures:
    """All figures of one robot."""

    path: Path
    robot: str
    root_link: str
    root_initial_xyz: tuple[float, ...]
    total_mass: float
    joints: tuple[JointFigure, ...]
    fixed_joints: tuple[JointFigure, ...]
    links: dict[str, LinkFigure]
    frames: dict[str, FrameFigure]
    velocity_overrides: dict[str, float] = field(default_factory=dict)

    @property
    def actuated_names(self) -> list[str]:
        return [j.name for j in self.joints]


def load_yaml_mapping(path: Path, what: str) -> dict:
    """Read a YAML file whose top level is a mapping.

    Raises:
        RobotModelError: missing file, invalid YAML, or another top level; naming ``path``.
    """
    if not path.is_file():
        raise RobotModelError(path, f"{what} does not exist")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise RobotModelError(path, f"not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise RobotModelError(path, "top level must be a mapping")
    return data


def _vec(path: Path, where: str, value, n: int) -> tuple[float, ...]:
    try:
        arr = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise RobotModelError(path, f"{where} must be a list of {n} numbers, got {value!r}") from None
    if len(arr) != n:
        raise RobotModelError(path, f"{where} must have {n} numbers, got {len(arr)}")
    return arr


def _joint(path: Path, d: dict, actuated: bool) -> JointFigure:
    name = d.get("name", "?")
    for key in ("name", "parent", "child", "origin_xyz", "axis"):
        if key not in d:
            raise RobotModelError(path, f"joint {name!r} lacks '{key}'")
    rot = d.get("origin_rotation_axis_angle")
    return JointFigure(
        name=d["name"],
        parent=d["parent"],
        child=d["child"],
        origin_xyz=_vec(path, f"joint {name}.origin_xyz", d["origin_xyz"], 3),
        axis=_vec(path, f"joint {name}.axis", d["axis"], 3),
        lower=None if d.get("lower") is None else float(d["lower"]),
        upper=None if d.get("upper") is None else float(d["upper"]),
        velocity=None if d.get("velocity") is None else float(d["velocity"]),
        peak_torque=None if d.get("peak_torque") is None else float(d["peak_torque"]),
        origin_rotation_axis_angle=None if rot is None else _vec(path, f"joint {name}.origin_rotation_axis_angle", rot, 4),
        actuated=actuated,
    )


def load_figures(path: str | Path) -> RobotFigures:
    """Load and check a figures YAML file.

    Raises:
        RobotModelError: the file is missing, not YAML, or lacks required entries.
    """
    path = Path(path)
    data = load_yaml_mapping(path, "figures file")
    for key in ("root_link", "joints", "links"):
        if key not in data:
            raise RobotModelError(path, f"missing top-level key '{key}'", ["robot", "root_link", "joints", "links", "frames"])
    links = {}
    for ld in data["links"]:
        boxes = tuple(
            BoxFigure(
                center=_vec(path, f"link {ld['name']} box center", b["center"], 3),
                size=_vec(path, f"link {ld['name']} box size", b["size"], 3),
                rotation_axis_angle=None
                if b.get("rotation_axis_angle") is None
                else _vec(path, f"link {ld['name']} box rotation", b["rotation_axis_angle"], 4),
            )
            for b in ld.get("boxes") or []
        )
        mass = float(ld["mass"])
        if mass < 0:
            raise RobotModelError(path, f"link {ld['name']} has negative mass {mass}", ">= 0")
        links[ld["name"]] = LinkFigure(ld["name"], mass, _vec(path, f"link {ld['name']}.com", ld["com"], 3), dict(ld["inertia"]), boxes)
    joints = tuple(_joint(path, j, True) for j in data["joints"])
    fixed = tuple(_joint(path, j, False) for j in data.get("fixed_in_this_project") or [])
    for j in joints + fixed:
        for end in (j.parent, j.child):
            if end not in links:
                raise RobotModelError(path, f"joint {j.name!r} refers to unknown link {end!r}", sorted(links))
    frames = {}
    for name, fd in (data.get("frames") or {}).items():
        if fd["parent"] not in links:
            raise RobotModelError(path, f"frame {name!r} refers to unknown link {fd['parent']!r}", sorted(links))
        rot = fd.get("rotation_axis_angle_deg")
        frames[name] = FrameFigure(name, fd["parent"], _vec(path, f"frame {name}.xyz", fd["xyz"], 3),
                                   None if rot is None else _vec(path, f"frame {name}.rotation", rot, 4))
    return RobotFigures(
        path=path,
        robot=str(data.get("robot", path.parent.name)),
        root_link=data["root_link"],
        root_initial_xyz=_vec(path, "root_initial_xyz", data.get("root_initial_xyz", [0, 0, 1]), 3),
        total_mass=float(data.get("total_mass_kg", sum(lf.mass for lf in links.values()))),
        joints=joints,
        fixed_joints=fixed,
        links=links,
        frames=frames,
        velocity_overrides={str(k): float(v) for k, v in (data.get("paper_velocity_limits") or {}).items()},
    )


def axis_angle_matrix(axis, angle: float) -> np.ndarray:
    """Rotation matrix (3, 3) of ``angle`` [rad] about ``axis`` (Rodrigues)."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)

