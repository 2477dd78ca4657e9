"""The ``robot`` config group's schema: which robot, and the racket it holds (``conf/robot/*.yaml``).

The defaults live in ``conf/robot/<name>.yaml``; the fields here carry only types and
checks (:mod:`swingopt.pipeline.schema`). The ``model`` stage owns the group.
"""

from __future__ import annotations

from dataclasses import dataclass

from swingopt.pipeline.schema import number, numbers, section, text


@dataclass
class RacketConf:
    """Racket geometry and mass (``robot.racket``); see :class:`swingopt.robots.racket.RacketSpec` and docs/racket.md."""

    length: float = number(gt=0, le=2.0, doc="butt to tip [m]")
    mass: float = number(gt=0, le=5.0, doc="total mass [kg]")
    head_length: float = number(gt=0, le=1.0, doc="head length along the racket [m]")
    head_width: float = number(gt=0, le=1.0, doc="head width [m]")
    handle_length: float = number(gt=0, le=1.0, doc="handle length [m]")
    handle_radius: float = number(gt=0, le=0.1, doc="handle radius [m]")
    frame_thickness: float = number(gt=0, le=0.1, doc="frame thickness [m]")
    grip_offset: float = number(gt=0, le=1.0, doc="butt -> grip point [m]")
    sweet_spot_from_butt: float = number(gt=0, le=2.0, doc="butt -> sweet spot [m]")
    handle_mass: float = number(gt=0, le=5.0, doc="grip + butt + shaft [kg]; sets the balance point")


@dataclass
class RacketMountConf:
    """Racket frame in the hand frame (``robot.racket_mount``)."""

    grip_xyz: list[float] = numbers(length=3, ge=-1.0, le=1.0, doc="grip point in the hand frame [m]")
    grip_rpy_deg: list[float] = numbers(length=3, ge=-360.0, le=360.0, doc="URDF roll-pitch-yaw of the racket frame [deg]")


@dataclass
class RobotConf:
    """Which robot (``robot``): a built-in name, or any folder via ``dir``."""

    name: str = text(doc="built-in robot under robots/<name>, or the name of the folder given by dir")
    dir: str | None = text(nullable=True, doc="robot folder with robot.yaml; null = built-in robots/<name>")
    racket: RacketConf = section(RacketConf)
    racket_mount: RacketMountConf = section(RacketMountConf)
