"""Headless robot pictures with PyBullet's TinyRenderer (CPU software rasteriser).

Each call opens its own ``p.DIRECT`` client (never shared module state), loads the
URDF once with a fixed base, sets every pose with
``resetBasePositionAndOrientation`` + ``resetJointState`` and renders it with
``ER_TINY_RENDERER`` from explicit view and projection matrices (hardware OpenGL
in DIRECT mode gives blank images). Colours come from the URDF's ``<material>``
elements. The optional floor is a large light-grey box whose top face is z = 0.

Rendering is deterministic: the same URDF, pose and camera give identical PNG bytes.
TinyRenderer is slow (measured, with shadows, one CPU core: about 0.1 s per
480x480 frame and 0.02 s per 160x160 frame for pybullet_data's r2d2; more for
detailed meshes); it is meant for a few snapshot frames, not video.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as p
from PIL import Image

from swingopt.pipeline.errors import ConfigError, RobotModelError

FLOOR_RGBA = (0.85, 0.85, 0.85, 1.0)
"""Floor colour (light grey)."""

FLOOR_HALF_EXTENTS = (20.0, 20.0, 0.005)
"""Floor box half sizes [m]; its top face is at z = 0."""

LIGHT_DIRECTION = (0.6, -0.4, 1.0)
"""Direction towards the light, world frame (fixed so pictures are reproducible)."""

NEAR, FAR = 0.02, 100.0
"""Clipping planes [m]."""

_SETTABLE = (p.JOINT_REVOLUTE, p.JOINT_PRISMATIC)


@dataclass(frozen=True)
class Camera:
    """Orbit camera looking at ``target``.

    Attributes:
        target: (3,) look-at point, world frame [m].
        distance: eye to target [m].
        yaw_deg: yaw about world z [deg] (PyBullet convention).
        pitch_deg: pitch [deg]; negative looks down.
        width: image width [px].
        height: image height [px].
        fov_deg: vertical field of view [deg].
    """

    target: tuple[float, float, float] = (0.0, 0.0, 0.9)
    distance: float = 3.2
    yaw_deg: float = 60.0
    pitch_deg: float = -10.0
    width: int = 480
    height: int = 480
    fov_deg: float = 40.0

    def validate(self) -> None:
        """Raise :class:`ConfigError` (key ``camera.<field>``) for an unusable camera."""
        for name in ("width", "height"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v <= 0:
                raise ConfigError(f"camera.{name}", v, "integer > 0 [px]")
        if not self.distance > 0:
            raise ConfigError("camera.distance", self.distance, "> 0 [m]")
        if not 0 < self.fov_deg < 180:
            raise ConfigError("camera.fov_deg", self.fov_deg, "(0, 180) [deg]")
        if len(self.target) != 3:
            raise ConfigError("camera.target", self.target, "3 numbers [m]")


@dataclass(frozen=True)
class RobotPose:
    """A whole-robot configuration.

    Attributes:
        base_xyz: (3,) base link position, world frame [m].
        base_quat_xyzw: (4,) base orientation quaternion (x, y, z, w); normalised on use.
        joints: joint name -> position [rad] (revolute) or [m] (prismatic); joints
            not named keep their zero position.
    """

    base_xyz: Sequence[float]
    base_quat_xyzw: Sequence[float]
    joints: Mapping[str, float]


def _check_pose(pose: RobotPose, joint_ids: Mapping[str, int]) -> None:
    if len(pose.base_xyz) != 3 or not np.all(np.isfinite(np.asarray(pose.base_xyz, dtype=float))):
        raise ConfigError("poses.base_xyz", tuple(pose.base_xyz), "3 finite numbers [m]")
    q = np.asarray(pose.base_quat_xyzw, dtype=float)
    if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-9:
        raise ConfigError("poses.base_quat_xyzw", tuple(pose.base_quat_xyzw), "4 finite numbers (x, y, z, w), not all 0")
    for name, value in pose.joints.items():
        if name not in joint_ids:
            raise ConfigError("poses.joints", name, sorted(joint_ids))
        if not np.isfinite(float(value)):
            raise ConfigError(f"poses.joints.{name}", value, "a finite number [rad or m]")


def _render_arrays(
    urdf_path: str | Path, poses: Sequence[RobotPose], camera: Camera, floor: bool
) -> list[np.ndarray]:
    """Render each pose to an (height, width, 3) uint8 RGB array."""
    camera.validate()
    path = Path(urdf_path)
    if not path.is_file():
        raise RobotModelError(path, "URDF file not found", "an existing .urdf file")
    cid = p.connect(p.DIRECT)
    try:
        try:
            body = p.loadURDF(str(path.resolve()), useFixedBase=True, physicsClientId=cid)
        except p.error as exc:
            raise RobotModelError(path, f"PyBullet cannot load it ({exc})", "a valid URDF") from exc
        joint_ids: dict[str, int] = {}
        for j in range(p.getNumJoints(body, physicsClientId=cid)):
            info = p.getJointInfo(body, j, physicsClientId=cid)
            if info[2] in _SETTABLE:
                joint_ids[info[1].decode()] = j
        for pose in poses:
            _check_pose(pose, joint_ids)
        if floor:
            vis = p.createVisualShape(
                p.GEOM_BOX, halfExtents=FLOOR_HALF_EXTENTS, rgbaColor=FLOOR_RGBA, physicsClientId=cid
            )
            p.createMultiBody(
                baseMass=0.0,
                baseVisualShapeIndex=vis,
                basePosition=(0.0, 0.0, -FLOOR_HALF_EXTENTS[2]),
                physicsClientId=cid,
            )
        view = p.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=[float(v) for v in camera.target],
            distance=float(camera.distance),
            yaw=float(camera.yaw_deg),
            pitch=float(camera.pitch_deg),
            roll=0.0,
            upAxisIndex=2,
        )
        proj = p.computeProjectionMatrixFOV(
            fov=float(camera.fov_deg), aspect=camera.width / camera.height, nearVal=NEAR, farVal=FAR
        )
        images = []
        for pose in poses:
            q = np.asarray(pose.base_quat_xyzw, dtype=float)
            p.resetBasePositionAndOrientation(
                body, [float(v) for v in pose.base_xyz], (q / np.linalg.norm(q)).tolist(), physicsClientId=cid
            )
            for j in joint_ids.values():  # unnamed joints back to zero: poses are independent
                p.resetJointState(body, j, 0.0, 0.0, physicsClientId=cid)
            for name, value in pose.joints.items():
                p.resetJointState(body, joint_ids[name], float(value), 0.0, physicsClientId=cid)
            _, _, rgba, _, _ = p.getCameraImage(
                camera.width,
                camera.height,
                viewMatrix=view,
                projectionMatrix=proj,
                lightDirection=LIGHT_DIRECTION,
                shadow=1,
                renderer=p.ER_TINY_RENDERER,
                physicsClientId=cid,
            )
            arr = np.asarray(rgba, dtype=np.uint8).reshape(camera.height, camera.width, 4)
            images.append(np.ascontiguousarray(arr[:, :, :3]))
        return images
    finally:
        p.disconnect(physicsClientId=cid)


def _png(arr: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(arr, mode="RGB").save(buf, format="PNG")
    return buf.getvalue()


def render_poses(
    urdf_path: str | Path, poses: Sequence[RobotPose], camera: Camera = Camera(), floor: bool = True
) -> list[bytes]:
    """Render each pose of a robot from one camera.

    Args:
        urdf_path: the robot's URDF (meshes resolved relative to it).
        poses: robot configurations, one image each.
        camera: view and image size.
        floor: draw a light-grey floor at z = 0.

    Returns:
        One PNG (RGB, ``camera.width`` x ``camera.height`` px) per pose, as bytes.

    Raises:
        ConfigError: unknown joint name (key ``poses.joints``; allowed = the URDF's
            revolute/prismatic joints), malformed base pose or camera.
        RobotModelError: the URDF is missing or PyBullet cannot load it.
    """
    return [_png(a) for a in _render_arrays(urdf_path, poses, camera, floor)]


def render_strip(
    urdf_path: str | Path, poses: Sequence[RobotPose], camera: Camera = Camera(), floor: bool = True
) -> bytes:
    """Render all poses side by side in one PNG (a swing snapshot strip).

    Args:
        urdf_path: the robot's URDF.
        poses: robot configurations, left to right; at least one.
        camera: view and size of each tile.
        floor: draw a light-grey floor at z = 0.

    Returns:
        PNG bytes, ``len(poses) * camera.width`` x ``camera.height`` px.

    Raises:
        ConfigError: as :func:`render_poses`, or ``poses`` is empty.
        RobotModelError: as :func:`render_poses`.
    """
    if len(poses) == 0:
        raise ConfigError("poses", [], "at least one pose")
    return _png(np.hstack(_render_arrays(urdf_path, poses, camera, floor)))
