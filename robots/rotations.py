"""Rotation helpers (float64, batched over leading dimensions): the project's one definition of each.

``matrix_to_rpy`` and ``quat_to_matrix`` take numpy arrays or torch tensors and return the same kind;
the rest are torch (differentiable).

Root orientation convention (the root's 6 DoF are ``root_x, root_y, root_z,
root_roll, root_pitch, root_yaw``): R = Rz(yaw) Ry(pitch) Rx(roll), the URDF
roll-pitch-yaw convention, in the world frame.
"""

from __future__ import annotations

from typing import Any, TypeVar

import numpy as np
import torch

Array = TypeVar("Array", np.ndarray, torch.Tensor)


def rpy_to_matrix(rpy: torch.Tensor) -> torch.Tensor:
    """Rotation matrices (..., 3, 3) from roll-pitch-yaw (..., 3) [rad]; R = Rz Ry Rx."""
    r, p, y = rpy.unbind(-1)
    cr, sr, cp, sp, cy, sy = torch.cos(r), torch.sin(r), torch.cos(p), torch.sin(p), torch.cos(y), torch.sin(y)
    row0 = torch.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1)
    row1 = torch.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1)
    row2 = torch.stack([-sp, cp * sr, cp * cr], -1)
    return torch.stack([row0, row1, row2], -2)


def matrix_to_rpy(m: Array) -> Array:
    """Roll-pitch-yaw (..., 3) [rad] of rotation matrices (..., 3, 3), R = Rz(yaw) Ry(pitch) Rx(roll).

    Takes a numpy array or a torch tensor and returns the same kind. At pitch = ±90° (gimbal
    lock, |cos pitch| < 1e-9) roll is 0 and the whole rotation about z goes into yaw.
    """
    if isinstance(m, torch.Tensor):
        atan2, hypot, where, stack = torch.atan2, torch.hypot, torch.where, torch.stack
    else:
        m = np.asarray(m, dtype=float)
        atan2, hypot, where, stack = np.arctan2, np.hypot, np.where, np.stack
    pitch = atan2(-m[..., 2, 0], hypot(m[..., 0, 0], m[..., 1, 0]))
    lock = abs(m[..., 0, 0]) + abs(m[..., 1, 0]) < 1e-9
    roll = where(lock, 0.0 * pitch, atan2(m[..., 2, 1], m[..., 2, 2]))
    yaw = where(lock, atan2(-m[..., 0, 1], m[..., 1, 1]), atan2(m[..., 1, 0], m[..., 0, 0]))
    return stack([roll, pitch, yaw], -1)


def quat_to_matrix(quat_xyzw: Array) -> Array:
    """Rotation matrices (..., 3, 3) of quaternions (..., 4) ``(x, y, z, w)``, normalised first.

    Raises:
        ValueError: a quaternion has zero norm.
    """
    if isinstance(quat_xyzw, torch.Tensor):
        n = quat_xyzw.norm(dim=-1, keepdim=True)
        if bool((n == 0).any()):
            raise ValueError(f"quaternion {quat_xyzw.tolist()} has zero norm")
        return torch.stack([torch.stack(r, -1) for r in _quat_rows(*(quat_xyzw / n).unbind(-1))], -2)
    q = np.asarray(quat_xyzw, dtype=float)
    m = np.linalg.norm(q, axis=-1, keepdims=True)
    if bool((m == 0).any()):
        raise ValueError(f"quaternion {q.tolist()} has zero norm")
    return np.stack([np.stack(r, -1) for r in _quat_rows(*np.moveaxis(q / m, -1, 0))], -2)


def _quat_rows(x: Any, y: Any, z: Any, w: Any) -> list[list[Any]]:
    """The rotation matrix of a unit quaternion, row by row (numpy or torch components)."""
    return [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]


def rpy_rate_basis(rpy: torch.Tensor) -> torch.Tensor:
    """World angular velocity per unit roll, pitch and yaw rate: (..., 3, 3), columns for (roll, pitch, yaw).

    omega = E(rpy) @ d(rpy)/dt with E = [Rz Ry e_x, Rz e_y, e_z].
    """
    r, p, y = rpy.unbind(-1)
    cp, sp, cy, sy = torch.cos(p), torch.sin(p), torch.cos(y), torch.sin(y)
    zero, one = torch.zeros_like(p), torch.ones_like(p)
    col_roll = torch.stack([cy * cp, sy * cp, -sp], -1)
    col_pitch = torch.stack([-sy, cy, zero], -1)
    col_yaw = torch.stack([zero, zero, one], -1)
    return torch.stack([col_roll, col_pitch, col_yaw], -1)


def rotation_log(m: torch.Tensor) -> torch.Tensor:
    """Rotation vector (..., 3) [rad] of rotation matrices (..., 3, 3) (axis * angle), valid for angles < pi.

    Differentiable everywhere below pi, including at the identity (no NaN gradients):
    with v = vee(R - R^T) = 2 sin(angle) axis, small angles use the series
    log R = v (1/2 + |v|^2 / 48 + ...).
    """
    cos = (m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2] - 1) / 2
    v = torch.stack([m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1)
    vsq = (v * v).sum(-1)
    small = vsq < 1e-12
    safe = torch.where(small, torch.ones_like(vsq), vsq)
    sin = torch.sqrt(safe) / 2
    angle = torch.atan2(sin, cos)
    factor = torch.where(small, 0.5 + vsq / 48, angle / (2 * sin))
    return v * factor.unsqueeze(-1)


def skew(v: torch.Tensor) -> torch.Tensor:
    """Skew-symmetric matrices (..., 3, 3) of vectors (..., 3): skew(a) @ b == a x b."""
    x, y, z = v.unbind(-1)
    zero = torch.zeros_like(x)
    return torch.stack(
        [torch.stack([zero, -z, y], -1), torch.stack([z, zero, -x], -1), torch.stack([-y, x, zero], -1)], -2
    )
