"""Tests for swingopt.robots.rendering (TinyRenderer, headless)."""

from __future__ import annotations

import io
import os

import numpy as np
import pybullet_data
import pytest
from PIL import Image

from swingopt.pipeline.errors import ConfigError, RobotModelError
from swingopt.robots.rendering import Camera, RobotPose, render_poses, render_strip

TWO_BOXES_URDF = """<?xml version="1.0"?>
<robot name="two_boxes">
  <material name="red"><color rgba="1 0 0 1"/></material>
  <material name="blue"><color rgba="0 0 1 1"/></material>
  <link name="base">
    <visual><origin xyz="0 0 0.1"/><geometry><box size="0.4 0.4 0.2"/></geometry><material name="red"/></visual>
    <inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="arm">
    <visual><origin xyz="0 0 0.3"/><geometry><box size="0.1 0.1 0.6"/></geometry><material name="blue"/></visual>
    <inertial><mass value="0.5"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="arm_joint" type="revolute">
    <parent link="base"/><child link="arm"/><origin xyz="0 0 0.2"/><axis xyz="1 0 0"/>
    <limit lower="-3.14" upper="3.14" effort="10" velocity="1"/>
  </joint>
</robot>
"""

CAM = Camera(target=(0.0, 0.0, 0.4), distance=2.2, yaw_deg=30.0, pitch_deg=-15.0, width=160, height=160)
R2D2 = os.path.join(pybullet_data.getDataPath(), "r2d2.urdf")
R2D2_CAM = Camera(target=(0.0, 0.0, 0.4), distance=3.0, yaw_deg=60.0, pitch_deg=-15.0, width=160, height=120)

UP = RobotPose((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), {"arm_joint": 0.0})
BENT = RobotPose((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), {"arm_joint": 1.3})


@pytest.fixture(scope="module")
def boxes_urdf(tmp_path_factory):
    path = tmp_path_factory.mktemp("urdf") / "two_boxes.urdf"
    path.write_text(TWO_BOXES_URDF)
    return path


@pytest.fixture(scope="module")
def box_pngs(boxes_urdf):
    return render_poses(boxes_urdf, [UP, BENT, UP], CAM)


def _decode(png: bytes) -> np.ndarray:
    img = Image.open(io.BytesIO(png))
    assert img.format == "PNG"
    return np.asarray(img.convert("RGB")).astype(int)


def _count(arr: np.ndarray, channel: int) -> int:
    """Pixels where ``channel`` dominates clearly (the robot's shaded colour)."""
    others = [c for c in range(3) if c != channel]
    return int(np.sum((arr[..., channel] > 60) & (arr[..., others].max(axis=-1) < 0.4 * arr[..., channel])))


def test_png_size_and_not_blank(box_pngs):
    assert len(box_pngs) == 3
    for png in box_pngs:
        arr = _decode(png)
        assert arr.shape == (CAM.height, CAM.width, 3)
        assert arr.std() > 10.0
        assert _count(arr, 0) > 200  # red base visible
        assert _count(arr, 2) > 50  # blue arm visible


def test_floor_is_light_grey(boxes_urdf):
    with_floor = _decode(render_poses(boxes_urdf, [UP], CAM, floor=True)[0])
    no_floor = _decode(render_poses(boxes_urdf, [UP], CAM, floor=False)[0])
    bottom_row = with_floor[-1]
    assert np.all(np.ptp(bottom_row, axis=-1) < 12)  # grey: r ~ g ~ b
    assert 120 < bottom_row.mean() < 250
    assert not np.array_equal(with_floor, no_floor)


def test_different_poses_differ_and_render_is_deterministic(box_pngs, boxes_urdf):
    up, bent, up_again = (_decode(p) for p in box_pngs)
    assert np.abs(up - bent).sum() > 1000
    assert box_pngs[0] == box_pngs[2]  # same pose later in the same call: joints reset
    assert render_poses(boxes_urdf, [UP], CAM)[0] == box_pngs[0]  # and in a fresh call


def test_base_pose_moves_robot(boxes_urdf):
    moved = RobotPose((0.3, 0.0, 0.0), (0.0, 0.0, 0.3826834, 0.9238795), {})
    a, b = (_decode(p) for p in render_poses(boxes_urdf, [UP, moved], CAM))
    assert np.abs(a - b).sum() > 1000


def test_render_strip_width(boxes_urdf, box_pngs):
    strip = _decode(render_strip(boxes_urdf, [UP, BENT, UP], CAM))
    assert strip.shape == (CAM.height, 3 * CAM.width, 3)
    np.testing.assert_array_equal(strip[:, CAM.width : 2 * CAM.width], _decode(box_pngs[1]))
    with pytest.raises(ConfigError):
        render_strip(boxes_urdf, [], CAM)


def test_unknown_joint_raises_config_error(boxes_urdf):
    bad = RobotPose((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), {"elbow_typo": 0.2})
    with pytest.raises(ConfigError) as info:
        render_poses(boxes_urdf, [UP, bad], CAM)
    assert info.value.key == "poses.joints"
    assert info.value.value == "elbow_typo"
    assert "elbow_typo" in str(info.value) and "arm_joint" in str(info.value)


def test_bad_inputs(boxes_urdf, tmp_path):
    with pytest.raises(RobotModelError):
        render_poses(tmp_path / "missing.urdf", [UP], CAM)
    with pytest.raises(ConfigError, match="camera.width"):
        render_poses(boxes_urdf, [UP], Camera(width=0))
    with pytest.raises(ConfigError, match="poses.base_quat_xyzw"):
        render_poses(boxes_urdf, [RobotPose((0, 0, 0), (0, 0, 0, 0), {})], CAM)


def test_r2d2_from_pybullet_data():
    base = ((0.0, 0.0, 0.5), (0.0, 0.0, 0.0, 1.0))
    straight = RobotPose(*base, {"head_swivel": 0.0, "gripper_extension": 0.0})
    turned = RobotPose(*base, {"head_swivel": 1.5, "gripper_extension": -0.35})
    pngs = render_poses(R2D2, [straight, turned], R2D2_CAM)
    a, b = (_decode(p) for p in pngs)
    assert a.shape == (120, 160, 3)
    assert a.std() > 10.0
    assert _count(a, 2) > 100  # r2d2's blue body panels
    assert np.abs(a - b).sum() > 1000
    with pytest.raises(ConfigError, match="base_to_right_leg|head_swivel"):
        render_poses(R2D2, [RobotPose(*base, {"neck": 0.1})], R2D2_CAM)
