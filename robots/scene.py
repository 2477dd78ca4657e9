"""Foxglove messages of a robot state: link boxes (SceneUpdate) and link poses (FrameTransforms)."""

from __future__ import annotations

import numpy as np
import torch

from swingopt.pipeline.foxglove import box_scene_message, frame_transforms_message
from swingopt.robots.geometry import matrix_to_quat_xyzw, urdf_boxes
from swingopt.robots.model import RobotModel


def scene_message(urdf: str, timestamp_ns: int) -> dict:
    """``foxglove.SceneUpdate`` with one frame-locked entity of boxes per link."""
    boxes = [(f"box/{b.link}", b.link, b.center, b.quat_xyzw, b.size, b.rgba) for b in urdf_boxes(urdf)]
    return box_scene_message(timestamp_ns, boxes)


def tf_message(model: RobotModel, q: np.ndarray, timestamp_ns: int) -> dict:
    """``foxglove.FrameTransforms`` of every link in the world frame at configuration ``q``."""
    poses = model.link_poses(torch.as_tensor(q, dtype=torch.float64))
    transforms = []
    for name, t in poses.items():
        m = t[0].numpy()
        transforms.append(("world", name, m[:3, 3], matrix_to_quat_xyzw(m[:3, :3])))
    return frame_transforms_message(timestamp_ns, transforms)
