"""Pictures of an executed swing: a TinyRenderer snapshot strip (the paper's Fig. 8) and an optional GIF."""

from __future__ import annotations

import io
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image
from scipy.spatial.transform import Rotation

from swingopt.robots.rendering import Camera, RobotPose, render_poses, render_strip

STRIP_CAMERA = Camera(target=(0.1, 0.0, 0.8), distance=3.0, yaw_deg=50.0, pitch_deg=-12.0, width=240, height=320)
"""Camera of the strip (the offline stage's, so the two strips compare)."""
VIDEO_CAMERA = Camera(target=(0.1, 0.0, 0.8), distance=3.2, yaw_deg=50.0, pitch_deg=-12.0, width=200, height=240)


def poses_of(q: np.ndarray, joint_names: Sequence[str]) -> list[RobotPose]:
    """RobotPose of each measured configuration (rows of ``q``, root xyz + rpy + joints)."""
    out = []
    for row in np.atleast_2d(q):
        quat = Rotation.from_euler("ZYX", [row[5], row[4], row[3]]).as_quat()
        out.append(RobotPose(row[:3], quat, dict(zip(joint_names, row[6:]))))
    return out


def snapshot_strip(urdf: str, q: np.ndarray, joint_names: Sequence[str], camera: Camera = STRIP_CAMERA) -> bytes:
    """PNG strip of the configurations ``q`` (k, 39), left to right."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "robot.urdf"
        path.write_text(urdf)
        return render_strip(path, poses_of(q, joint_names), camera)


def animation_gif(urdf: str, q: np.ndarray, joint_names: Sequence[str], fps: float, camera: Camera = VIDEO_CAMERA) -> bytes:
    """Animated GIF of the configurations ``q`` (k, 39) at ``fps`` frames per second."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "robot.urdf"
        path.write_text(urdf)
        frames = [Image.open(io.BytesIO(png)).convert("P", palette=Image.Palette.ADAPTIVE)
                  for png in render_poses(path, poses_of(q, joint_names), camera)]
    buf = io.BytesIO()
    frames[0].save(buf, format="GIF", save_all=True, append_images=frames[1:], duration=int(round(1000 / fps)), loop=0)
    return buf.getvalue()
