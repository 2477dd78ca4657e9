"""Fast numpy kinematics of the racket arm: base link -> racket-arm joints -> sweet spot.

Online modification (Terasawa et al., Sec. IV-A) moves only the racket-arm joints
(robot.yaml ``racket_arm``, RARM_JOINT0..7 on JAXON) at the hitting time t_h; every
other DoF, root included, keeps its planned value. The pose of the arm's base link
(the parent link of the first arm joint, CHEST_LINK2 on JAXON) is therefore fixed:
it is computed once from :meth:`RobotModel.link_poses` at a full configuration (the
planned hitting pose theta_h), and the arm is a serial chain from there.

Geometry comes from the robot model's own pytorch-kinematics chain, so this chain
reproduces :class:`~swingopt.robots.model.RobotModel` to rounding (about 1e-15 m), so
targets planned with the model are met exactly. pytorch-kinematics parses URDF origins
in float32; a float64 forward kinematics of the same URDF differs from both by up to
about 1e-8 m at the sweet spot (1.3e-8 m measured over random JAXON configurations; the
float32 pi and pi/2 of the hand and grip rotations), far below what the swing resolves.

Conventions (as in :mod:`swingopt.robots.model`): joint angles theta [rad] in the
order given; poses in the world frame [m]; the geometric Jacobian maps dtheta/dt to
``[v; omega]`` of the end frame, both in world axes, shape ``(6, n_joints)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from swingopt.pipeline.errors import RobotModelError
from swingopt.robots.model import RobotModel
from swingopt.stages.online import arm_kernel

__all__ = ["ArmChain", "ArmKinematics"]


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=np.float64)
    a.setflags(write=False)
    return a


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


@dataclass(frozen=True)
class ArmKinematics:
    """Pose (and optionally Jacobian) of the chain's end frame at one arm configuration.

    Attributes:
        position: (3,) end-frame origin in the world [m].
        rotation: (3, 3) end-frame orientation in the world (columns: its x, y, z axes).
        jacobian: (6, n_joints) geometric Jacobian, rows ``[v (m/rad); omega (1)]`` in world
            axes, or None when not requested.
    """

    position: np.ndarray
    rotation: np.ndarray
    jacobian: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class ArmChain:
    """Serial chain from a fixed base pose through revolute joints to an end frame.

    Build it with :meth:`from_model`. All arrays are read-only.

    Attributes:
        joint_names: names of the chain's revolute joints, base to tip (n_joints,).
        base_frame: the link the chain starts from (parent link of the first joint).
        end_frame: the frame the chain ends at (e.g. the sweet spot).
        base_pose: (4, 4) world pose of ``base_frame`` the chain was built with [m].
        offset_rotations: (n_joints, 3, 3) fixed rotation from the previous joint's
            child frame (the world, for the first joint: the base pose is folded in)
            to joint i's frame.
        offset_positions: (n_joints, 3) fixed translation of joint i's frame in the
            previous joint's child frame [m] (world frame for the first joint).
        axes: (n_joints, 3) unit joint axes in their joint frames.
        tip_rotation: (3, 3) fixed rotation from the last joint's child frame to the end frame.
        tip_position: (3,) fixed translation of the end frame in the last joint's child frame [m].
    """

    joint_names: tuple[str, ...]
    base_frame: str
    end_frame: str
    base_pose: np.ndarray
    offset_rotations: np.ndarray
    offset_positions: np.ndarray
    axes: np.ndarray
    tip_rotation: np.ndarray
    tip_position: np.ndarray
    _offset_k: np.ndarray = field(init=False, repr=False)
    _offset_k2: np.ndarray = field(init=False, repr=False)
    _local_template: np.ndarray = field(init=False, repr=False)
    _tip: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        shapes = {"offset_rotations": (n, 3, 3), "offset_positions": (n, 3), "axes": (n, 3),
                  "tip_rotation": (3, 3), "tip_position": (3,), "base_pose": (4, 4)}
        for name, shape in shapes.items():
            if np.shape(getattr(self, name)) != shape:
                raise ValueError(f"{name} must have shape {shape}, got {np.shape(getattr(self, name))}")
        if np.any(np.abs(np.linalg.norm(self.axes, axis=1) - 1.0) > 1e-12):
            raise ValueError("axes must be unit vectors")
        template = np.zeros((n, 4, 4))
        template[:, :3, :3] = self.offset_rotations
        template[:, :3, 3] = self.offset_positions
        template[:, 3, 3] = 1.0
        skew = np.stack([_skew(a) for a in self.axes])
        offset_k = np.zeros((n, 4, 4))
        offset_k2 = np.zeros((n, 4, 4))
        offset_k[:, :3, :3] = np.matmul(self.offset_rotations, skew)
        offset_k2[:, :3, :3] = np.matmul(self.offset_rotations, np.matmul(skew, skew))
        tip = np.eye(4)
        tip[:3, :3], tip[:3, 3] = self.tip_rotation, self.tip_position
        derived = {"_offset_k": offset_k, "_offset_k2": offset_k2, "_local_template": template, "_tip": tip}
        for name, value in derived.items():
            object.__setattr__(self, name, _readonly(value))

    @property
    def n_joints(self) -> int:
        """Number of revolute joints in the chain."""
        return len(self.joint_names)

    @property
    def root_origin(self) -> np.ndarray:
        """(3,) world position of the first joint's origin [m] (it does not move with theta)."""
        return self.offset_positions[0]

    @property
    def reach_m(self) -> float:
        """Upper bound on the end frame's distance from :attr:`root_origin` [m]: the sum of the
        fixed distances between successive joint origins and to the end frame."""
        return float(np.linalg.norm(self.offset_positions[1:], axis=1).sum() + np.linalg.norm(self.tip_position))

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_model(cls, model: RobotModel, q: np.ndarray, joints: Sequence[str], end_frame: str) -> ArmChain:
        """The chain of ``joints`` to ``end_frame`` with its base pose taken at configuration ``q``.

        Args:
            model: robot kinematics (its pytorch-kinematics chain supplies the geometry).
            q: (n_dof,) full configuration (root then joints, see :mod:`swingopt.robots.model`)
                that fixes the base link's pose, e.g. the planned hitting pose theta_h.
            joints: the chain's revolute joints from base to tip, in chain order
                (e.g. ``SwingModel.desc.racket_arm``).
            end_frame: the frame to end at (e.g. ``robots.assembly.SWEET_SPOT_FRAME``).

        Returns:
            The chain; its ``theta`` arguments follow the order of ``joints``.

        Raises:
            ValueError: ``q`` has the wrong length or is not finite, ``joints`` is empty or
                has duplicates.
            RobotModelError: unknown joint or frame, ``joints`` not in chain order, a
                joint of ``joints`` is not on the path to ``end_frame``, or another
                movable joint lies on that path.
        """
        joints = tuple(joints)
        if not joints:
            raise ValueError("joints must name at least one joint")
        if len(set(joints)) != len(joints):
            raise ValueError(f"joints has duplicates: {list(joints)}")
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (model.n_dof,) or not np.all(np.isfinite(q)):
            raise ValueError(f"q must be a finite ({model.n_dof},) configuration, got shape {q.shape}")
        unknown = [j for j in joints if j not in model.joint_names]
        if unknown:
            raise RobotModelError(model.source, f"unknown joint {unknown[0]!r}", model.joint_names)
        if not model.has_frame(end_frame):
            raise RobotModelError(model.source, f"unknown frame {end_frame!r}", model.link_names)

        path = _frame_path(model, end_frame)  # frames from the root's child to end_frame
        names = [f.joint.name for f in path]
        missing = [j for j in joints if j not in names]
        if missing:
            raise RobotModelError(model.source, f"joint {missing[0]!r} is not on the path to {end_frame!r}",
                                  [n for n, f in zip(names, path) if f.joint.joint_type != "fixed"])
        start = names.index(joints[0])
        base_frame = model.root_link if start == 0 else path[start - 1].name
        seg_rot, seg_pos, axes, order = [], [], [], []
        acc_r, acc_p = np.eye(3), np.zeros(3)
        for frame in path[start:]:
            static = _static_offset(frame)
            acc_p = acc_p + acc_r @ static[:3, 3]
            acc_r = acc_r @ static[:3, :3]
            jtype = frame.joint.joint_type
            if jtype == "fixed":
                continue
            if frame.joint.name not in joints:
                raise RobotModelError(model.source, f"movable joint {frame.joint.name!r} lies between "
                                      f"{joints[0]!r} and {end_frame!r} but is not in the chain", list(joints))
            if jtype != "revolute":
                raise RobotModelError(model.source, f"joint {frame.joint.name!r} is {jtype}", "revolute joints")
            axis = np.asarray(frame.joint.axis.detach().cpu().numpy(), dtype=np.float64).reshape(3)
            seg_rot.append(acc_r)
            seg_pos.append(acc_p)
            axes.append(axis / np.linalg.norm(axis))
            order.append(frame.joint.name)
            acc_r, acc_p = np.eye(3), np.zeros(3)
        if tuple(order) != joints:
            raise RobotModelError(model.source, f"joints must be listed in chain order from {base_frame!r} "
                                  f"to {end_frame!r}", order)
        base = model.link_poses(q, [base_frame])[base_frame][0].detach().numpy()
        rot = np.stack(seg_rot)
        pos = np.stack(seg_pos)
        pos[0] = base[:3, :3] @ pos[0] + base[:3, 3]  # fold the fixed base pose into the first offset
        rot[0] = base[:3, :3] @ rot[0]
        return cls(joints, base_frame, end_frame, _readonly(base), _readonly(rot), _readonly(pos),
                   _readonly(np.stack(axes)), _readonly(acc_r), _readonly(acc_p))

    def rebased(self, base_pose) -> ArmChain:
        """The same chain with another world pose of :attr:`base_frame` (no model, ~0.15 ms here).

        For a base that moves while the swing runs (the root or torso corrected by a
        stabiliser): ``base_pose`` is e.g. ``RobotModel.link_poses(q, [chain.base_frame])``.

        Args:
            base_pose: (4, 4) homogeneous world pose of the base link [m].

        Returns:
            A new chain; this one is unchanged.

        Raises:
            ValueError: if ``base_pose`` is not a finite (4, 4) rigid transform.
        """
        new = np.array(base_pose, dtype=np.float64)
        if new.shape != (4, 4) or not np.all(np.isfinite(new)):
            raise ValueError(f"base_pose must be a finite (4, 4) transform, got shape {new.shape}")
        r_new = new[:3, :3]
        if np.abs(r_new.T @ r_new - np.eye(3)).max() > 1e-9 or np.linalg.det(r_new) < 0:
            raise ValueError("base_pose's rotation block must be a rotation matrix")
        old = self.base_pose
        rot = np.array(self.offset_rotations)
        pos = np.array(self.offset_positions)
        local_r = old[:3, :3].T @ rot[0]  # the first offset in the base frame
        local_p = old[:3, :3].T @ (pos[0] - old[:3, 3])
        rot[0] = r_new @ local_r
        pos[0] = r_new @ local_p + new[:3, 3]
        return ArmChain(self.joint_names, self.base_frame, self.end_frame, _readonly(new), _readonly(rot),
                        _readonly(pos), self.axes, self.tip_rotation, self.tip_position)

    # ------------------------------------------------------------------ kinematics
    def _check_theta(self, theta) -> np.ndarray:
        theta = np.asarray(theta, dtype=np.float64)
        if theta.shape != (self.n_joints,):
            raise ValueError(f"theta must have shape ({self.n_joints},) [rad], got {theta.shape}")
        return theta

    def kernel_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The chain as :mod:`~swingopt.stages.online.arm_kernel` takes it: the local transforms' constant, sin and
        versine parts (n, 4, 4) each (Rodrigues: S R(theta) = S + sin (S K) + (1 - cos) (S K^2) with K = [a]x), the
        tip transform (4, 4) and the joint axes (n, 3)."""
        return self._local_template, self._offset_k, self._offset_k2, self._tip, self.axes

    def forward(self, theta, with_jacobian: bool = False) -> ArmKinematics:
        """End-frame pose, and optionally its geometric Jacobian, at arm angles ``theta`` (compiled:
        :func:`~swingopt.stages.online.arm_kernel.forward`, a few microseconds).

        Args:
            theta: (n_joints,) arm joint angles [rad], in :attr:`joint_names` order.
            with_jacobian: also return the (6, n_joints) Jacobian.

        Returns:
            The :class:`ArmKinematics` of the end frame.

        Raises:
            ValueError: on a wrong ``theta`` shape.
        """
        theta = self._check_theta(theta)
        p_end, r_end, jac = arm_kernel.forward(*self.kernel_arrays(), theta)
        return ArmKinematics(p_end, r_end, jac if with_jacobian else None)

    def forward_many(self, theta: np.ndarray, theta_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """End-frame positions, rotations and velocities at many configurations (batched :meth:`forward`).

        Args:
            theta: (m, n_joints) arm angles [rad].
            theta_dot: (m, n_joints) arm joint velocities [rad/s].

        Returns:
            positions (m, 3) [m], rotations (m, 3, 3) and velocities J(theta) theta_dot (m, 3) [m/s], in world axes
            (the chain's base pose folded in, as :meth:`forward`).
        """
        theta = np.asarray(theta, dtype=np.float64)
        m, n = theta.shape
        if n != self.n_joints or np.shape(theta_dot) != theta.shape:
            raise ValueError(f"theta and theta_dot must have shape (m, {self.n_joints}), got {theta.shape} and {np.shape(theta_dot)}")
        sin, vers = np.sin(theta)[:, :, None, None], (1.0 - np.cos(theta))[:, :, None, None]
        local = self._local_template[None] + sin * self._offset_k[None] + vers * self._offset_k2[None]  # (m, n, 4, 4)
        pose = np.broadcast_to(np.eye(4), (m, 4, 4)).copy()
        axes, origins = np.empty((m, n, 3)), np.empty((m, n, 3))
        for i in range(n):
            pose = pose @ local[:, i]
            axes[:, i] = pose[:, :3, :3] @ self.axes[i]
            origins[:, i] = pose[:, :3, 3]
        end = pose @ self._tip
        p = end[:, :3, 3]
        vel = np.einsum("mi,mij->mj", np.asarray(theta_dot, dtype=np.float64), np.cross(axes, p[:, None, :] - origins))
        return p, end[:, :3, :3], vel

    def full_configuration(self, model: RobotModel, q: np.ndarray, theta) -> np.ndarray:
        """``q`` with the chain's joints set to ``theta`` (for checks against :class:`RobotModel`).

        Args:
            model: the model the chain was built from.
            q: (n_dof,) full configuration.
            theta: (n_joints,) arm angles [rad].

        Returns:
            A new (n_dof,) configuration.
        """
        out = np.array(q, dtype=np.float64)
        out[[model.index(j) for j in self.joint_names]] = self._check_theta(theta)
        return out


def _static_offset(frame) -> np.ndarray:
    """``link_offset @ joint_offset`` of a pytorch-kinematics frame, (4, 4) float64 (its FK's static part)."""
    out = np.eye(4)
    for tf in (frame.link.offset, frame.joint.offset):
        if tf is not None:
            out = out @ tf.get_matrix()[0].detach().cpu().numpy().astype(np.float64)
    return out


def _frame_path(model: RobotModel, end_frame: str) -> list:
    """pytorch-kinematics frames from below the root down to ``end_frame`` (depth-first search)."""
    root = model.chain.find_frame(model.root_link)
    if root is None:
        raise RobotModelError(model.source, f"root link {model.root_link!r} is not in the kinematic chain")
    stack = [(child, [child]) for child in root.children]
    while stack:
        frame, path = stack.pop()
        if frame.name == end_frame:
            return path
        stack.extend((child, path + [child]) for child in frame.children)
    raise RobotModelError(model.source, f"frame {end_frame!r} is not below the root {model.root_link!r}")
