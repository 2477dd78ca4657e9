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
  twist (v_b, omega_b) of the plan, and its gradients w.r.t. theta(t_h) (forward differences of the chain, one
  forward kinematics per joint) and theta'(t_h) (n^T J_v).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from swingopt.robots.assembly import SWEET_SPOT_FRAME
from swingopt.robots.loader import SwingModel
from swingopt.stages.online.arm_chain import ArmChain, ArmKinematics
from swingopt.stages.online.plan import NORMAL_AXIS, HitState, SwingPlan

SPEED_STEP_RAD = 1e-7
"""Forward-difference step of the normal speed's gradient w.r.t. theta(t_h) [rad]."""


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
        self._eye = np.eye(len(joints))

    def _speed(self, theta: np.ndarray, theta_dot: np.ndarray) -> tuple[float, np.ndarray, np.ndarray, ArmKinematics]:
        """v_n, n^T J_v, the sweet spot and the kinematics at (theta, theta')."""
        kin = self.chain.forward(theta, with_jacobian=True)
        assert kin.jacobian is not None  # asked for
        n = kin.rotation[:, NORMAL_AXIS]
        v = self._v_base + np.cross(self._w_base, kin.position - self._base_origin) + kin.jacobian[:3] @ theta_dot
        return float(n @ v), n @ kin.jacobian[:3], kin.position, kin

    def rows(self, theta: np.ndarray, theta_dot: np.ndarray, target: np.ndarray, normal: np.ndarray) -> TaskRows:
        """The task rows at the chain's theta(t_h), theta'(t_h) (n,) for the sweet spot at ``target`` (3,) with the
        face normal along ``normal`` (3,)."""
        speed, speed_velocity, position, kin = self._speed(theta, theta_dot)
        assert kin.jacobian is not None  # asked for
        n = kin.rotation[:, NORMAL_AXIS]
        goal = normal / np.linalg.norm(normal)
        tangents = _orthonormal_pair(goal)
        residual = np.concatenate((position - target, tangents @ n))
        # d(t . n)/dtheta_i = t . (z_i x n) = (n x t) . z_i
        jac = np.vstack((kin.jacobian[:3], np.cross(n, tangents) @ kin.jacobian[3:]))
        grad = np.array([self._speed(theta + SPEED_STEP_RAD * e, theta_dot)[0] for e in self._eye])
        gap = float(np.linalg.norm(target - self.chain.root_origin)) - self.chain.reach_m
        angle = math.atan2(float(np.linalg.norm(tangents @ n)), float(n @ goal))
        return TaskRows(residual, jac, float(np.linalg.norm(residual[:3])), angle, speed, (grad - speed) / SPEED_STEP_RAD,
                        speed_velocity, gap)

    def hit_state(self, theta: np.ndarray, theta_dot: np.ndarray) -> HitState:
        """The sweet spot, face normal and normal speed [m/s, swing time] at t_h of the chain at (theta, theta')."""
        speed, _, position, kin = self._speed(theta, theta_dot)
        return HitState(position, kin.rotation[:, NORMAL_AXIS].copy(), speed * self.plan.time_scale)


def _orthonormal_pair(d: np.ndarray) -> np.ndarray:
    """Two unit vectors (2, 3) orthogonal to unit ``d`` and to each other (as :mod:`.hit_pose`)."""
    a = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t1 = np.cross(d, a)
    t1 /= np.linalg.norm(t1)
    return np.stack([t1, np.cross(d, t1)])
