"""The hitting condition of the balance-aware QP in task space, linearised at the current plan's theta(t_h).

The sweet spot depends on the torso and the racket arm (the root does not change: :mod:`.balance`), a serial chain
from the root link (:class:`~swingopt.stages.online.arm_chain.ArmChain` over the torso and racket-arm joints, its
base the root link's pose at t_h). At the current plan's theta(t_h), theta'(t_h) of those joints, :meth:`HitTask.rows`
gives

* the task residual r = [p(theta) - r_target; t_1 . n(theta); t_2 . n(theta)] (5,) [m, 1] and its Jacobian (5, n)
  w.r.t. theta(t_h) (t_1, t_2 orthogonal to the target normal: the face normal kept, as
  :class:`~swingopt.stages.online.hit_pose.HitPoseSolver`'s rows), so the QP's equality is r + J Delta theta(t_h) = 0:
  a Newton step per update, whose residual the next update corrects;
* the normal speed v_n = n . (v_b + omega_b x (p - p_b) + J_v theta') at t_h [m/s, plan time] with the root link's
  twist (v_b, omega_b) of the plan, and its gradients w.r.t. theta(t_h) (in closed form from the chain's axes and
  Jacobian, :func:`speed_gradient`; tests/test_online_balance.py checks it against forward differences) and
  theta'(t_h) (n^T J_v).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from swingopt.robots.assembly import SWEET_SPOT_FRAME
from swingopt.robots.loader import SwingModel
from swingopt.stages.online.arm_chain import ArmChain, ArmKinematics
from swingopt.stages.online.arm_kernel import orthonormal_pair
from swingopt.stages.online.plan import NORMAL_AXIS, HitState, SwingPlan


@dataclass(frozen=True)
class TaskRows:
    """The hitting condition at the current plan (see the module docstring).

    Attributes:
        residual: (5,) r [m, 1].
        jacobian: (5, n) d r / d theta(t_h).
        position_error_m: |p - r_target| [m].
        normal_angle_rad: angle between n and the target normal [rad].
        speed: v_n at t_h [m/s, plan time].
        speed_position: (n,) d v_n / d theta(t_h).
        speed_velocity: (n,) d v_n / d theta'(t_h).
        reach_gap_m: distance of the target from the chain's first joint beyond the stretched chain [m] (> 0: out of reach).
    """

    residual: np.ndarray
    jacobian: np.ndarray
    position_error_m: float
    normal_angle_rad: float
    speed: float
    speed_position: np.ndarray
    speed_velocity: np.ndarray
    reach_gap_m: float


class HitTask:
    """The torso and racket-arm chain of a plan at t_h, and the task rows of a target.

    Args:
        plan: the offline plan (its root at t_h is the chain's base: the root does not change).
        sm: the swing model.
        joints: the chain's joints, root to tip (the torso's, then the racket arm's).

    Attributes:
        chain: the chain from the root link to the sweet spot.
        columns: (n,) the joints' DoF columns.
    """

    def __init__(self, plan: SwingPlan, sm: SwingModel, joints: tuple[str, ...]) -> None:
        km = sm.kinematics
        self.plan = plan
        self.columns = np.array([km.index(j) for j in joints])
        c = torch.as_tensor(np.array(plan.ctrl))
        th = torch.tensor([plan.hit_time], dtype=torch.float64)
        q_h, qd_h = plan.spline.evaluate(c, th)[0], plan.spline.evaluate(c, th, 1)[0]
        self.chain = ArmChain.from_model(km, q_h.numpy(), joints, SWEET_SPOT_FRAME)
        with torch.no_grad():
            twist = km.jacobian(q_h, self.chain.base_frame)[0].numpy() @ qd_h.numpy()
        self._v_base, self._w_base = twist[:3], twist[3:]
        self._base_origin = self.chain.base_pose[:3, 3].copy()

    def _speed(self, theta: np.ndarray, theta_dot: np.ndarray) -> tuple[float, np.ndarray, np.ndarray, ArmKinematics]:
        """v_n, n^T J_v, the sweet spot and the kinematics at (theta, theta')."""
        kin = self.chain.forward(theta, with_jacobian=True)
        assert kin.jacobian is not None  # asked for
        n = kin.rotation[:, NORMAL_AXIS]
        v = self._v_base + _cross(self._w_base[:, None], (kin.position - self._base_origin)[:, None])[:, 0] + kin.jacobian[:3] @ theta_dot
        return float(n @ v), n @ kin.jacobian[:3], kin.position, kin

    def rows(self, theta: np.ndarray, theta_dot: np.ndarray, target: np.ndarray, normal: np.ndarray) -> TaskRows:
        """The task rows at the chain's theta(t_h), theta'(t_h) (n,) for the sweet spot at ``target`` (3,) with the
        face normal along ``normal`` (3,)."""
        speed, speed_velocity, position, kin = self._speed(theta, theta_dot)
        assert kin.jacobian is not None  # asked for
        n = kin.rotation[:, NORMAL_AXIS]
        goal = normal / np.linalg.norm(normal)
        tangents = orthonormal_pair(goal)
        residual = np.concatenate((position - target, tangents @ n))
        # d(t . n)/dtheta_i = t . (z_i x n) = (n x t) . z_i
        jac = np.vstack((kin.jacobian[:3], np.cross(n, tangents) @ kin.jacobian[3:]))
        omega = self._w_base
        u = self._v_base + _cross(omega[:, None], (position - self._base_origin)[:, None])[:, 0] + kin.jacobian[:3] @ theta_dot
        grad = speed_gradient(kin.jacobian, n, u, omega, theta_dot)
        gap = float(np.linalg.norm(target - self.chain.root_origin)) - self.chain.reach_m
        angle = math.atan2(float(np.linalg.norm(tangents @ n)), float(n @ goal))
        return TaskRows(residual, jac, float(np.linalg.norm(residual[:3])), angle, speed, grad, speed_velocity, gap)

    def hit_state(self, theta: np.ndarray, theta_dot: np.ndarray) -> HitState:
        """The sweet spot, face normal and normal speed [m/s, swing time] at t_h of the chain at (theta, theta')."""
        speed, _, position, kin = self._speed(theta, theta_dot)
        return HitState(position, kin.rotation[:, NORMAL_AXIS].copy(), speed * self.plan.time_scale)


def speed_gradient(jacobian: np.ndarray, normal: np.ndarray, velocity: np.ndarray, base_rate: np.ndarray,
                   theta_dot: np.ndarray) -> np.ndarray:
    """d v_n / d theta of the normal speed v_n = n . u, u = v_b + omega_b x (p - p_b) + J_v(theta) theta', of a
    revolute chain at fixed theta' and base twist, in closed form.

    With z_i the world joint axes and J_i = z_i x (p - o_i) the columns of J_v: dn/dtheta_i = z_i x n,
    dp/dtheta_i = J_i, and d(z_k x (p - o_k))/dtheta_i = z_i x J_k for k >= i (joint i moves joint k's axis and
    lever), z_k x J_i for k < i (only the tip moves), so

        d v_n / d theta_i = (z_i x n) . u + n . (omega_b x J_i + z_i x S_i + W_i x J_i),
        S_i = sum_{k >= i} theta'_k J_k,  W_i = sum_{k < i} theta'_k z_k.

    Args:
        jacobian: (6, n) the chain's geometric Jacobian at theta, rows [J_v; z] (world axes).
        normal: (3,) n at theta.
        velocity: (3,) u at (theta, theta') [m/s].
        base_rate: (3,) omega_b [rad/s].
        theta_dot: (n,) theta' [rad/s].

    Returns:
        (n,) the gradient [m/s/rad].
    """
    jv, z = jacobian[:3], jacobian[3:]
    weighted_j = jv * theta_dot
    s_ge = np.cumsum(weighted_j[:, ::-1], axis=1)[:, ::-1]  # S_i
    w_lt = np.cumsum(z * theta_dot, axis=1) - z * theta_dot  # W_i
    rotate = _cross(z, normal[:, None]).T @ velocity  # (z_i x n) . u
    inner = _cross(base_rate[:, None], jv) + _cross(z, s_ge) + _cross(w_lt, jv)  # (3, n)
    return rotate + normal @ inner


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Column-wise a x b of (3, n) arrays (either may be (3, 1)), without np.cross's per-call overhead."""
    return np.stack((a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]))
