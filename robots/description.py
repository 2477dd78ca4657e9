"""Robot description: a robot folder's ``robot.yaml`` plus its URDF.

A robot folder holds ``robot.yaml`` (the semantic description read here), the URDF
it names and, optionally, the ``figures.yaml`` the URDF was generated from. Built-in
robots live in this package (``robots/<name>/``); any other folder can be given by
path (config key ``robot.dir``).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from swingopt.pipeline.errors import RobotModelError
from swingopt.robots.figures import load_yaml_mapping

PACKAGE_DIR = Path(__file__).resolve().parent


@dataclass(frozen=True)
class SoleSpec:
    """One sole: its frame and rectangle.

    Attributes:
        side: ``"left"`` or ``"right"``.
        frame: name of the sole-centre frame (a URDF link).
        x_range: (min, max) of the sole rectangle along the sole frame's x [m].
        y_range: (min, max) along y [m].
    """

    side: str
    frame: str
    x_range: tuple[float, float]
    y_range: tuple[float, float]

    def corners(self) -> list[tuple[float, float]]:
        """Rectangle corners (4, 2) in the sole frame [m], counter-clockwise."""
        (x0, x1), (y0, y1) = self.x_range, self.y_range
        return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]


@dataclass(frozen=True)
class RobotDescription:
    """Everything the project knows about a robot besides the URDF's own content."""

    name: str
    folder: Path
    urdf_path: Path
    credit: str
    root_link: str
    root_initial_xyz: tuple[float, ...]
    soles: dict[str, SoleSpec]
    hand_frame: str
    racket_arm: tuple[str, ...]
    held_joints: tuple[str, ...]
    collision_pairs: tuple[tuple[str, str], ...]
    groups: dict[str, tuple[str, ...]]


def builtin_robots() -> list[str]:
    """Names of the robot folders shipped in the package."""
    return sorted(p.parent.name for p in PACKAGE_DIR.glob("*/robot.yaml"))


def resolve_robot_dir(name: str, folder: str | None = None) -> Path:
    """Folder of robot ``name``: ``folder`` if given, else the built-in folder.

    Raises:
        RobotModelError: no such folder.
    """
    if folder:
        p = Path(folder).expanduser().resolve()
        if not (p / "robot.yaml").is_file():
            raise RobotModelError(p, "robot folder has no robot.yaml", "a folder with robot.yaml and a URDF")
        return p
    p = PACKAGE_DIR / name
    if not (p / "robot.yaml").is_file():
        raise RobotModelError(p, f"unknown robot {name!r}", builtin_robots() + ["or set robot.dir to a robot folder"])
    return p


def _need(path: Path, data: dict, key: str):
    if key not in data:
        raise RobotModelError(path, f"missing key '{key}'", ["name", "urdf", "root_link", "soles", "hand_frame", "racket_arm"])
    return data[key]


def _range(path: Path, where: str, v) -> tuple[float, float]:
    try:
        lo, hi = (float(x) for x in v)
    except (TypeError, ValueError):
        raise RobotModelError(path, f"{where} must be [min, max] in metres, got {v!r}") from None
    if not lo < hi:
        raise RobotModelError(path, f"{where} must have min < max, got {v!r}")
    return lo, hi


def check_urdf(path: Path, required_links: list[str]) -> set[str]:
    """Parse the URDF and check that ``required_links`` exist; return all link names.

    Raises:
        RobotModelError: missing file, malformed XML, not a URDF, or a link missing.
    """
    if not path.is_file():
        raise RobotModelError(path, "URDF file does not exist")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise RobotModelError(path, f"malformed URDF XML: {exc}") from None
    if root.tag != "robot":
        raise RobotModelError(path, f"root element is <{root.tag}>, not <robot>")
    links = {str(e.get("name")) for e in root.findall("link")}
    for name in required_links:
        if name not in links:
            raise RobotModelError(path, f"link {name!r} named in robot.yaml is not in the URDF", sorted(links))
    return links


def load_description(folder: str | Path, validate_urdf: bool = True) -> RobotDescription:
    """Load ``folder/robot.yaml``.

    Args:
        folder: robot folder.
        validate_urdf: also parse the URDF and check the frames named in robot.yaml.

    Raises:
        RobotModelError: a missing or malformed file, with the file's path.
    """
    folder = Path(folder)
    path = folder / "robot.yaml"
    data = load_yaml_mapping(path, "robot.yaml")
    soles = {}
    sole_data = _need(path, data, "soles")
    for side in ("left", "right"):
        if side not in sole_data:
            raise RobotModelError(path, f"soles lacks '{side}'", ["left", "right"])
        sd = sole_data[side]
        rect = sd.get("rectangle", {})
        soles[side] = SoleSpec(side, str(sd["frame"]), _range(path, f"soles.{side}.rectangle.x", rect.get("x")),
                               _range(path, f"soles.{side}.rectangle.y", rect.get("y")))
    desc = RobotDescription(
        name=str(_need(path, data, "name")),
        folder=folder,
        urdf_path=folder / str(_need(path, data, "urdf")),
        credit=str(data.get("credit", "")),
        root_link=str(_need(path, data, "root_link")),
        root_initial_xyz=tuple(float(x) for x in data.get("root_initial_xyz", (0.0, 0.0, 1.0))),
        soles=soles,
        hand_frame=str(_need(path, data, "hand_frame")),
        racket_arm=tuple(_need(path, data, "racket_arm")),
        held_joints=tuple(data.get("held_joints") or ()),
        collision_pairs=tuple(tuple(p) for p in data.get("collision_pairs") or ()),
        groups={k: tuple(v) for k, v in (data.get("groups") or {}).items()},
    )
    if validate_urdf:
        check_urdf(desc.urdf_path, [desc.root_link, desc.hand_frame] + [s.frame for s in soles.values()])
    return desc
