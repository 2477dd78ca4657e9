"""Synthetic artefacts for report tests (made-up numbers, real file format).

:func:`write_keypose_artefact` writes a ``keypose.mcap`` with every channel and
attachment of the keypose schema; :func:`write_plain_artefact` writes a minimal
artefact of any stage (for the generic section).
"""

from __future__ import annotations

import math
import struct
import zlib
from pathlib import Path

from swingopt.pipeline.artefacts import ArtefactWriter, Provenance
from swingopt.pipeline.foxglove import add_foxglove_channels, box_scene_message, frame_transforms_message

JOINT_NAMES: list[str] = (
    [f"HEAD_JOINT{i}" for i in range(2)]
    + [f"CHEST_JOINT{i}" for i in range(3)]
    + [f"RARM_JOINT{i}" for i in range(8)]
    + [f"LARM_JOINT{i}" for i in range(8)]
    + [f"RLEG_JOINT{i}" for i in range(6)]
    + [f"LLEG_JOINT{i}" for i in range(6)]
)
ROOT_DOFS = ["root_x", "root_y", "root_z", "root_roll", "root_pitch", "root_yaw"]
POSE_NAMES = ("initial", "hitting", "final")
SEC = 1_000_000_000

# Residuals with distinctive values so tests can look for their formatted form.
SOLVED_RESIDUAL = 1.234e-7
TABLE_RESIDUAL = 4.56e-2

# Joints whose solved angle deviates by more than 1 deg, per pose index.
DEVIATING = {0: ["RLEG_JOINT2"], 1: ["RLEG_JOINT3", "CHEST_JOINT1"], 2: ["LLEG_JOINT4"]}

# (link, centre offset from the link frame, size) of a crude box humanoid.
LINKS: list[tuple[str, tuple[float, float, float], tuple[float, float, float], tuple[float, float, float, float]]] = [
    ("WAIST", (0.0, 0.0, 0.0), (0.25, 0.30, 0.15), (0.55, 0.55, 0.6, 1.0)),
    ("CHEST_LINK2", (0.0, 0.0, 0.2), (0.30, 0.40, 0.40), (0.3, 0.45, 0.8, 1.0)),
    ("HEAD_LINK1", (0.0, 0.0, 0.1), (0.20, 0.18, 0.22), (0.8, 0.8, 0.8, 1.0)),
    ("RARM_LINK4", (0.0, 0.0, -0.15), (0.09, 0.09, 0.30), (0.85, 0.3, 0.25, 1.0)),
    ("LARM_LINK4", (0.0, 0.0, -0.15), (0.09, 0.09, 0.30), (0.85, 0.3, 0.25, 1.0)),
    ("RLEG_LINK3", (0.0, 0.0, -0.2), (0.12, 0.12, 0.40), (0.4, 0.4, 0.45, 1.0)),
    ("LLEG_LINK3", (0.0, 0.0, -0.2), (0.12, 0.12, 0.40), (0.4, 0.4, 0.45, 1.0)),
    ("RLEG_LINK5", (0.03, 0.0, -0.05), (0.24, 0.13, 0.04), (0.2, 0.2, 0.2, 1.0)),
    ("LLEG_LINK5", (0.03, 0.0, -0.05), (0.24, 0.13, 0.04), (0.2, 0.2, 0.2, 1.0)),
]


def png_bytes(width: int, height: int, rgb: tuple[int, int, int]) -> bytes:
    """A small valid PNG: a gradient background with a coloured block (no Pillow needed)."""
    rows = []
    for y in range(height):
        row = bytearray([0])  # filter type none
        for x in range(width):
            inside = width // 4 < x < 3 * width // 4 and height // 5 < y < 4 * height // 5
            row += bytes(rgb) if inside else bytes((230 - y * 60 // height, 235, 240))
        rows.append(bytes(row))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"".join(rows))) + chunk(b"IEND", b"")


def provenance(stage: str, inputs: dict[str, str] | None = None) -> Provenance:
    """A provenance record with recognisable values."""
    return Provenance(
        stage=stage,
        fingerprint="f" * 16 + stage,
        config_yaml=f"stage: {stage}\nsolver:\n  tol: 1.0e-08\n  note: '<b>not bold</b>'\n",
        inputs=inputs or {},
        package_version="0.1.0-test",
        wall_time_s=1.25,
        created_utc="2025-01-31T12:00:00Z",
    )


def _pose_message(k: int, name: str) -> dict:
    n = len(JOINT_NAMES)
    table = [round(10.0 * math.sin(0.7 * j + k), 2) for j in range(n)]
    fixed = [jn.startswith(("HEAD", "LARM")) for jn in JOINT_NAMES]
    solved = []
    for j, jn in enumerate(JOINT_NAMES):
        if fixed[j]:
            solved.append(table[j])
        elif jn in DEVIATING[k]:
            solved.append(table[j] + 2.5 + k)
        else:
            solved.append(table[j] + 0.05 * ((j % 5) - 2))
    res = {key: SOLVED_RESIDUAL for key in ("left_sole_position_m", "left_sole_rotation_rad",
                                              "right_sole_position_m", "right_sole_rotation_rad")}
    res["joint_limit_violation_rad"] = 0.0
    table_res = {key: TABLE_RESIDUAL for key in res}
    table_res["joint_limit_violation_rad"] = 0.0
    root = [0.0, 0.0, 0.95 - 0.05 * k, 0.0, 0.02 * k, 0.1 * k]
    return {
        "name": name,
        "index": k,
        "dof_names": ROOT_DOFS + JOINT_NAMES,
        "q": root + [math.radians(a) for a in solved],
        "joint_names": JOINT_NAMES,
        "table_deg": table,
        "solved_deg": solved,
        "lower_deg": [-90.0] * n,
        "upper_deg": [90.0] * n,
        "fixed": fixed,
        "residuals": res,
        "table_residuals": table_res,
        "iterations": 11 + k,
        "weighted_rms_deviation_deg": 0.5 + 0.25 * k,
    }


def _yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def _link_transforms(k: int) -> list[tuple[str, str, tuple[float, float, float], tuple[float, float, float, float]]]:
    z = 0.95 - 0.05 * k
    swing = 0.5 * k  # the right arm swings forward over the poses
    frames = {
        "WAIST": (0.0, 0.0, z),
        "CHEST_LINK2": (0.0, 0.0, z + 0.1),
        "HEAD_LINK1": (0.0, 0.0, z + 0.55),
        "RARM_LINK4": (0.1 * k, -0.3, z + 0.45),
        "LARM_LINK4": (0.0, 0.3, z + 0.45),
        "RLEG_LINK3": (0.0, -0.1, z - 0.1),
        "LLEG_LINK3": (0.0, 0.1, z - 0.1),
        "RLEG_LINK5": (0.0, -0.1, 0.1),
        "LLEG_LINK5": (0.0, 0.1, 0.1),
    }
    out = []
    for link, xyz in frames.items():
        quat = (math.sin(-swing / 2), 0.0, 0.0, math.cos(-swing / 2)) if link == "RARM_LINK4" else _yaw_quat(0.1 * k)
        out.append(("world", link, xyz, quat))
    return out


def _sole_corners(cx: float, cy: float) -> list[list[float]]:
    return [[cx - 0.1, cy - 0.06], [cx + 0.13, cy - 0.06], [cx + 0.13, cy + 0.06], [cx - 0.1, cy + 0.06]]


def write_keypose_artefact(path: Path, with_images: bool = True) -> Path:
    """Write a synthetic ``keypose.mcap`` following the keypose artefact schema.

    Args:
        path: destination file.
        with_images: add the three ``pose_*.png`` attachments.

    Returns:
        ``path``.
    """
    left, right = _sole_corners(0.0, 0.1), _sole_corners(0.0, -0.1)
    hull = [right[0], right[1], left[2], left[3]]
    with ArtefactWriter(path, "keypose") as w:
        w.add_channel("/keypose/poses", "swingopt.KeyPose", {"type": "object"})
        w.add_channel("/keypose/support", "swingopt.SupportPolygon", {"type": "object"})
        add_foxglove_channels(w)
        for k, name in enumerate(POSE_NAMES):
            w.write("/keypose/poses", _pose_message(k, name), k * SEC)
            w.write("/tf", frame_transforms_message(k * SEC, _link_transforms(k)), k * SEC)
        w.write(
            "/keypose/support",
            {
                "left_sole": {"xyz": [0.0, 0.1, 0.0], "yaw_rad": 0.0, "corners_xy": left},
                "right_sole": {"xyz": [0.0, -0.1, 0.0], "yaw_rad": 0.0, "corners_xy": right},
                "hull_xy": hull,
            },
            0,
        )
        boxes = [(link, link, off, (0.0, 0.0, 0.0, 1.0), size, rgba) for link, off, size, rgba in LINKS]
        w.write("/robot/scene", box_scene_message(0, boxes), 0)
        w.attach("robot.urdf", b"<robot name='jaxon_test'/>", "application/xml")
        if with_images:
            for (name, rgb) in zip(POSE_NAMES, ((200, 60, 50), (50, 140, 60), (40, 80, 190))):
                w.attach(f"pose_{name}.png", png_bytes(120, 160, rgb), "image/png")
        w.set_provenance(provenance("keypose"))
    return path


def write_plain_artefact(path: Path, stage: str) -> Path:
    """Write a small artefact of ``stage`` with one channel, one attachment and a metadata record."""
    with ArtefactWriter(path, stage) as w:
        w.add_channel(f"/{stage}/summary", f"swingopt.{stage.title()}Summary", {"type": "object"})
        for i in range(3):
            w.write(f"/{stage}/summary", {"i": i, "cost": 1.0 / (i + 1)}, i * SEC)
        w.attach("notes.txt", b"plain attachment", "text/plain")
        w.add_metadata("solver", {"name": "CLARABEL", "status": "solved"})
        w.set_provenance(provenance(stage, inputs={"keypose.mcap": "ab" * 32}))
    return path
