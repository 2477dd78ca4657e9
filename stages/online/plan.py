"""The offline swing prepared for online modification: its spline, the racket arm and the plan at t_h.

:class:`SwingPlan` is built once per job from ``/offline/spline`` and the swing model (:func:`load_plan`). It holds
what every update of every method reads: the control points of all 39 DoF, the racket-arm columns and limits, the
arm chain with its base at the planned hitting pose theta_h (:class:`~swingopt.stages.online.arm_chain.ArmChain`),
the planned sweet spot r_0 and face normal n_0 at t_h, and the twist of the arm's base link at t_h. Only the arm
changes in the paper's method, so the sweet spot's velocity at t_h is

    v = v_b + omega_b x (p(theta) - p_b) + J_arm(theta) theta'

with the base link's (v_b, omega_b) of the unmodified plan: :meth:`SwingPlan.hit_state` gives the planned sweet
spot, normal and normal speed n^T v at t_h of any arm control points in microseconds (checked against the full
model in tests/test_online_plan.py).

Times: the spline's own time (plan time). The validate stage may run the plan ``time_scale`` = s times faster
(swing time t = plan time / s); :attr:`SwingPlan.time_scale` converts, and speeds are in swing time.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch

from swingopt.pipeline.errors import ArtefactError
from swingopt.robots.assembly import SWEET_SPOT_FRAME
from swingopt.robots.bspline import UniformBSpline
from swingopt.robots.loader import SwingModel
from swingopt.stages.offline.messages import BSplineMessage, CollisionPairs
from swingopt.stages.online.arm_chain import ArmChain
from swingopt.stages.online.arm_qp import LocalBasis

NORMAL_AXIS = 2
"""The sweet-spot frame's axis that is the racket face normal n (as :class:`HitPoseSolver` and the reference)."""


@dataclass(frozen=True)
class HitState:
    """The planned racket at t_h: sweet spot (3,) [m], face normal (3,), normal speed [m/s, swing time]."""

    position: np.ndarray
    normal: np.ndarray
    speed: float


@dataclass(frozen=True, eq=False)
class SwingPlan:
    """The offline plan as the online modification sees it (build it with :func:`load_plan`).

    Attributes:
        message: the ``/offline/spline`` message (unchanged).
        spline: its uniform B-spline.
        ctrl: (n_ctrl, n_dof) control points of every DoF (read-only).
        hit_time: t_h in plan time [s].
        time_scale: s of ``validate.time_scale`` (swing time = plan time / s).
        arm_joints: the racket-arm joints (robot.yaml ``racket_arm``).
        arm_columns: (n_arm,) their columns of ``ctrl``.
        velocity_limits: (n_arm,) |joint velocity| limits in plan time [rad/s] (the model's / s).
        lower, upper: (n_arm,) joint position limits [rad].
        chain: the arm from its base link at theta_h to the sweet spot.
        hit_position: (3,) r_0, the planned sweet spot at t_h [m].
        hit_normal: (3,) n_0, the planned face normal at t_h.
        base_twist: (6,) [v_b; omega_b] of the chain's base link at t_h (plan time) [m/s, rad/s].
        base_origin: (3,) p_b, the base link's origin at t_h [m].
        collision_pairs: the link pairs the offline NLP's Eq. 13 held beyond robot.yaml's and
            ``offline.extra_collision_pairs`` (``/offline/collision_pairs``, the pool's joins; empty when not known).
    """

    message: BSplineMessage
    spline: UniformBSpline
    ctrl: np.ndarray
    hit_time: float
    time_scale: float
    arm_joints: tuple[str, ...]
    arm_columns: np.ndarray
    velocity_limits: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    chain: ArmChain
    hit_position: np.ndarray
    hit_normal: np.ndarray
    base_twist: np.ndarray
    base_origin: np.ndarray
    collision_pairs: tuple[tuple[str, str], ...] = ()

    @property
    def hit_time_s(self) -> float:
        """t_h in swing time [s]."""
        return self.hit_time / self.time_scale

    @property
    def arm_ctrl(self) -> np.ndarray:
        """(n_ctrl, n_arm) the unmodified arm control points (a copy)."""
        return self.ctrl[:, self.arm_columns].copy()

    def hit_state(self, arm_ctrl: np.ndarray, basis: LocalBasis | None = None) -> HitState:
        """The planned sweet spot, normal and normal speed at t_h with the arm on ``arm_ctrl`` (n_ctrl, n_arm)."""
        lb = LocalBasis(self.spline) if basis is None else basis
        s = lb.interval(self.hit_time, "hit_time")
        pts = np.asarray(arm_ctrl)[s:s + self.spline.degree + 1]
        theta, theta_dot = lb.values(self.hit_time, s, 0) @ pts, lb.values(self.hit_time, s, 1) @ pts
        kin = self.chain.forward(theta, with_jacobian=True)
        assert kin.jacobian is not None  # asked for
        wx, wy, wz = self.base_twist[3:].tolist()  # the base's angular velocity w; w x d without np.cross's overhead
        dx, dy, dz = (kin.position - self.base_origin).tolist()
        v = self.base_twist[:3] + np.array([wy * dz - wz * dy, wz * dx - wx * dz, wx * dy - wy * dx]) + kin.jacobian[:3] @ theta_dot
        n = kin.rotation[:, NORMAL_AXIS]
        return HitState(kin.position, n, float(n @ v) * self.time_scale)

    def spline_with_arm(self, arm_ctrl: np.ndarray) -> BSplineMessage:
        """The ``/offline/spline`` message with the arm's control points replaced (what the reference builder samples)."""
        ctrl = self.ctrl.copy()
        ctrl[:, self.arm_columns] = arm_ctrl
        return replace(self.message, control_points=ctrl.tolist())

    def planned_curves(self, sm: SwingModel, arm_ctrls: list[np.ndarray], times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Normal speed and sweet-spot z of each plan ``arm_ctrls[i]`` at swing times ``times_s`` (T,) (Figs. 13, 14).

        Returns:
            (len(arm_ctrls), T) normal speeds [m/s] and (len(arm_ctrls), T) sweet-spot heights [m].
        """
        if not arm_ctrls:
            return np.zeros((0, len(times_s))), np.zeros((0, len(times_s)))
        km = sm.kinematics
        tp = torch.as_tensor(np.clip(np.asarray(times_s) * self.time_scale, 0.0, self.spline.duration), dtype=torch.float64)
        ctrl = np.repeat(self.ctrl[None], len(arm_ctrls), axis=0)
        ctrl[:, :, self.arm_columns] = np.stack(arm_ctrls)
        c = torch.as_tensor(ctrl, dtype=torch.float64)
        q = torch.stack([self.spline.evaluate(ci, tp) for ci in c]).reshape(-1, km.n_dof)
        qd = torch.stack([self.spline.evaluate(ci, tp, 1) for ci in c]).reshape(-1, km.n_dof) * self.time_scale
        with torch.no_grad():
            poses = km.link_poses(q, km.jacobian_frames([SWEET_SPOT_FRAME]))
            jac = km.jacobian(q, SWEET_SPOT_FRAME, poses=poses)
            pose = poses[SWEET_SPOT_FRAME]
            speed = torch.einsum("bi,bij,bj->b", pose[:, :3, NORMAL_AXIS], jac[:, :3], qd)
        shape = (len(arm_ctrls), len(times_s))
        return speed.numpy().reshape(shape), pose[:, 2, 3].numpy().reshape(shape)


def check_racket_arm(path: Path | str, sm: SwingModel, spline: BSplineMessage) -> None:
    """Refuse an ``offline.mcap`` whose swing has no racket arm to modify.

    Raises:
        ArtefactError: naming the file: the spline lacks a racket-arm joint of robot.yaml (``racket_arm``), its
            DoF order is not the model's, or the model has no sweet-spot frame.
    """
    km = sm.kinematics
    arm = tuple(sm.desc.racket_arm)
    missing = [j for j in arm if j not in spline.dof_names]
    if not arm or missing:
        raise ArtefactError(path, f"its swing (/offline/spline) has no racket arm: the robot's racket_arm joints "
                                  f"{list(arm)} are not all among its DoF (missing {missing}); allowed: a swing of every "
                                  f"racket_arm joint of robot.yaml")
    if list(spline.dof_names) != list(km.dof_names):
        raise ArtefactError(path, f"its swing's DoF order {spline.dof_names[:8]}... is not the robot model's {list(km.dof_names)[:8]}...")
    if not km.has_frame(SWEET_SPOT_FRAME):
        raise ArtefactError(path, f"its robot.urdf has no {SWEET_SPOT_FRAME!r} frame: no racket to move")


def joined_pairs(record: CollisionPairs | None) -> tuple[tuple[str, str], ...]:
    """The pairs of ``/offline/collision_pairs`` that joined Eq. 13 from the pool (source ``start`` or ``exchange``)."""
    if record is None:
        return ()
    return tuple((a, b) for a, b in (p.name.split("-", 1) for p in record.pairs if p.source != "listed"))


def load_plan(sm: SwingModel, spline: BSplineMessage, time_scale: float, collision_pairs: tuple[tuple[str, str], ...] = ()) -> SwingPlan:
    """The :class:`SwingPlan` of ``spline`` (call :func:`check_racket_arm` first).

    Args:
        sm: the swing model of the artefact's ``robot.urdf``.
        spline: the ``/offline/spline`` message.
        time_scale: ``validate.time_scale`` (s > 0).
        collision_pairs: :attr:`SwingPlan.collision_pairs` (:func:`joined_pairs` of the artefact's record).
    """
    km = sm.kinematics
    curve = UniformBSpline(spline.n_ctrl, spline.degree, spline.duration_s)
    ctrl = np.array(spline.control_points, dtype=np.float64)
    ctrl.setflags(write=False)
    arm = tuple(sm.desc.racket_arm)
    cols = np.array([km.index(j) for j in arm])
    joints = cols - 6
    th = torch.tensor([spline.hit_time_s], dtype=torch.float64)
    c = torch.as_tensor(np.array(ctrl))
    q_h, qd_h = curve.evaluate(c, th)[0], curve.evaluate(c, th, 1)[0]
    chain = ArmChain.from_model(km, q_h.numpy(), arm, SWEET_SPOT_FRAME)
    with torch.no_grad():
        base_jac = km.jacobian(q_h, chain.base_frame)[0].numpy()
    kin = chain.forward(q_h.numpy()[cols])
    return SwingPlan(
        message=spline, spline=curve, ctrl=ctrl, hit_time=float(spline.hit_time_s), time_scale=float(time_scale),
        arm_joints=arm, arm_columns=cols, velocity_limits=np.asarray(km.limits.velocity, np.float64)[joints] / time_scale,
        lower=np.asarray(km.limits.lower, np.float64)[joints], upper=np.asarray(km.limits.upper, np.float64)[joints],
        chain=chain, hit_position=kin.position.copy(), hit_normal=kin.rotation[:, NORMAL_AXIS].copy(),
        base_twist=base_jac @ qd_h.numpy(), base_origin=chain.base_pose[:3, 3].copy(), collision_pairs=tuple(collision_pairs),
    )
