"""Floating-base kinematics of a robot URDF in torch (float64), built on pytorch-kinematics.

pytorch-kinematics has no floating base, so the root's 6 DoF are handled here. The
configuration vector ``q`` (n_dof = 6 + n_joints) is::

    q = [root_x, root_y, root_z, root_roll, root_pitch, root_yaw, joint_0, ..., joint_{n-1}]

root position [m] and roll-pitch-yaw [rad] (R = Rz Ry Rx, see :mod:`.rotations`) in
the world frame, then the actuated joint angles [rad] in the order of
:attr:`RobotModel.joint_names` (the URDF's joint order).

The geometric Jacobian of a frame maps dq/dt to the frame origin's linear velocity
and the frame's angular velocity, both in world axes: ``J`` is (6, n_dof), rows
``[v; omega]``. Columns of the root's roll-pitch-yaw are per unit Euler-angle rate,
so ``J @ dq/dt`` is exact for a trajectory of ``q`` (e.g. a B-spline of all DoF).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import pytorch_kinematics as pk
import torch

from swingopt.pipeline.errors import RobotModelError
from swingopt.robots.rotations import rpy_rate_basis, rpy_to_matrix

ROOT_DOF_NAMES = ("root_x", "root_y", "root_z", "root_roll", "root_pitch", "root_yaw")
DTYPE = torch.float64


@dataclass(frozen=True)
class JointLimits:
    """Limits of the actuated joints, in :attr:`RobotModel.joint_names` order.

    Attributes:
        lower: (n_joints,) position lower limits [rad].
        upper: (n_joints,) position upper limits [rad].
        velocity: (n_joints,) |velocity| limits [rad/s].
        effort: (n_joints,) |torque| limits [N m].
    """

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


@dataclass(frozen=True)
class LinkInertia:
    """Mass [kg], COM (3,) [m] and inertia about the COM (3, 3) [kg m^2], in the link frame."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray


def _attr(elem: ET.Element, name: str, source: str, what: str) -> str:
    value = elem.get(name)
    if value is None:
        raise RobotModelError(source, f"{what} has no {name!r} attribute", f"<{elem.tag} {name}=...>")
    return value


def _number(text: str, source: str, what: str, positive: bool = False) -> float:
    try:
        x = float(text)
    except ValueError:
        raise RobotModelError(source, f"{what} = {text!r} is not a number") from None
    if not np.isfinite(x) or (positive and x <= 0):
        raise RobotModelError(source, f"{what} = {text!r}", "a finite number > 0" if positive else "a finite number")
    return x


JointTable = tuple[dict[str, tuple[str, str, str]], dict[str, tuple[float, float, float, float]], dict[str, list[float]]]


def _joint_table(root: ET.Element, source: str) -> JointTable:
    """Child link -> (joint, parent link, type); joint -> (lower, upper, velocity, effort); joint -> axis.

    Raises:
        RobotModelError: a joint misses its name, parent, child or limit, or a limit is not finite,
            a velocity or effort limit is not > 0, lower >= upper, or a joint is prismatic.
    """
    parent_of: dict[str, tuple[str, str, str]] = {}
    limits: dict[str, tuple[float, float, float, float]] = {}
    axes: dict[str, list[float]] = {}
    for j in root.findall("joint"):
        name = _attr(j, "name", source, "a <joint>")
        parts = {}
        for tag in ("parent", "child"):
            e = j.find(tag)
            if e is None:
                raise RobotModelError(source, f"joint {name!r} has no <{tag}>")
            parts[tag] = _attr(e, "link", source, f"joint {name!r}'s <{tag}>")
        parent_of[parts["child"]] = (name, parts["parent"], str(j.get("type")))
        if j.get("type") == "prismatic":
            raise RobotModelError(source, f"joint {name!r} is prismatic", "revolute joints only")
        if j.get("type") not in ("revolute", "continuous"):
            continue
        lim = j.find("limit")
        if lim is None:
            raise RobotModelError(source, f"joint {name!r} has no <limit>")
        lo, hi = (_number(_attr(lim, k, source, f"joint {name!r}'s <limit>"), source, f"joint {name!r} limit {k}")
                  for k in ("lower", "upper"))
        vel, eff = (_number(_attr(lim, k, source, f"joint {name!r}'s <limit>"), source, f"joint {name!r} limit {k}", positive=True)
                    for k in ("velocity", "effort"))
        if not lo < hi:
            raise RobotModelError(source, f"joint {name!r} limit lower = {lo} >= upper = {hi}", "lower < upper")
        limits[name] = (lo, hi, vel, eff)
        ax = j.find("axis")
        axes[name] = [_number(x, source, f"joint {name!r} axis") for x in (ax.get("xyz", "1 0 0") if ax is not None else "1 0 0").split()]
    return parent_of, limits, axes


def _inertias(root: ET.Element, source: str) -> dict[str, LinkInertia]:
    """Link -> mass, COM and inertia (link frame) of every link with an <inertial>.

    Raises:
        RobotModelError: an <inertial> misses its <mass> value or holds a non-finite number.
    """
    out = {}
    for e in root.findall("link"):
        inert = e.find("inertial")
        if inert is None:
            continue
        link = str(e.get("name"))
        mass = inert.find("mass")
        if mass is None:
            raise RobotModelError(source, f"link {link!r}'s <inertial> has no <mass>")
        m = _number(_attr(mass, "value", source, f"link {link!r}'s <mass>"), source, f"link {link!r} mass")
        o = inert.find("origin")
        xyz = o.get("xyz", "0 0 0") if o is not None else "0 0 0"
        com = np.array([_number(x, source, f"link {link!r} inertial origin") for x in xyz.split()])
        rpy = [_number(x, source, f"link {link!r} inertial rpy") for x in (o.get("rpy", "0 0 0") if o is not None else "0 0 0").split()]
        i = inert.find("inertia")
        if i is None:
            raise RobotModelError(source, f"link {link!r}'s <inertial> has no <inertia>")
        g = {k: _number(i.get(k, "0"), source, f"link {link!r} inertia {k}") for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        tensor = np.array([[g["ixx"], g["ixy"], g["ixz"]], [g["ixy"], g["iyy"], g["iyz"]], [g["ixz"], g["iyz"], g["izz"]]])
        r = rpy_to_matrix(torch.tensor(rpy, dtype=DTYPE)).numpy()
        out[link] = LinkInertia(m, com, r @ tensor @ r.T)
    return out


class RobotModel:
    """Kinematics of one URDF with a floating root.

    Args:
        urdf_text: URDF XML.
        source: file name used in error messages.
    """

    def __init__(self, urdf_text: str, source: str = "<urdf>") -> None:
        try:
            root = ET.fromstring(urdf_text)
        except ET.ParseError as exc:
            raise RobotModelError(source, f"malformed URDF XML: {exc}") from None
        self.source = source
        parent_of, limits, axes = _joint_table(root, source)  # checked before pytorch-kinematics parses the file
        try:
            self.chain = pk.build_chain_from_urdf(urdf_text).to(dtype=DTYPE)
        except Exception as exc:  # its parser raises bare KeyError / AttributeError / ValueError on odd files
            raise RobotModelError(source, f"URDF not understood by pytorch-kinematics ({type(exc).__name__}: {exc})") from None
        self.joint_names: list[str] = list(self.chain.get_joint_parameter_names())
        self.dof_names: list[str] = list(ROOT_DOF_NAMES) + self.joint_names
        self.n_joints = len(self.joint_names)
        self.n_dof = 6 + self.n_joints

        missing = [n for n in self.joint_names if n not in limits]
        if missing:
            raise RobotModelError(source, f"joint {missing[0]!r} is not a revolute joint with a <limit>")
        lim = np.array([limits[n] for n in self.joint_names])
        self.limits = JointLimits(lim[:, 0], lim[:, 1], lim[:, 2], lim[:, 3])
        self.link_names: list[str] = [str(e.get("name")) for e in root.findall("link")]
        roots = [n for n in self.link_names if n not in parent_of]
        if len(roots) != 1:
            raise RobotModelError(source, f"expected one root link, found {roots}")
        self.root_link = roots[0]
        self.inertias: dict[str, LinkInertia] = _inertias(root, source)
        self.total_mass = float(sum(li.mass for li in self.inertias.values()))

        index = {n: i for i, n in enumerate(self.joint_names)}
        self._axis = torch.tensor([axes[n] for n in self.joint_names], dtype=DTYPE)  # (n_joints, 3)
        self._joint_child: list[str] = [""] * self.n_joints
        for child, (jname, _, _) in parent_of.items():
            if jname in index:
                self._joint_child[index[jname]] = child
        self._ancestors: dict[str, list[int]] = {}
        for link in self.link_names:
            idx, cur = [], link
            while cur in parent_of:
                jname, cur_parent, _ = parent_of[cur]
                if jname in index:
                    idx.append(index[jname])
                cur = cur_parent
            self._ancestors[link] = sorted(idx)

    # ------------------------------------------------------------------ basics
    def index(self, joint: str) -> int:
        """Index of ``joint`` in ``q`` (root DoF first)."""
        try:
            return self.dof_names.index(joint)
        except ValueError:
            raise RobotModelError(self.source, f"unknown joint {joint!r}", self.joint_names) from None

    def has_frame(self, frame: str) -> bool:
        return frame in self._ancestors

    def _check_frame(self, frame: str) -> None:
        if frame not in self._ancestors:
            raise RobotModelError(self.source, f"unknown frame {frame!r}", self.link_names)

    def as_q(self, q) -> torch.Tensor:
        """``q`` as a (B, n_dof) float64 tensor (a (n_dof,) input gets B = 1)."""
        q = torch.as_tensor(q, dtype=DTYPE)
        if q.ndim == 1:
            q = q.unsqueeze(0)
        if q.shape[-1] != self.n_dof:
            raise ValueError(f"q must have {self.n_dof} entries (6 root + {self.n_joints} joints), got {q.shape[-1]}")
        return q

    # ------------------------------------------------------------------ kinematics
    def root_transform(self, q: torch.Tensor) -> torch.Tensor:
        """World pose of the root link (B, 4, 4)."""
        q = self.as_q(q)
        t = torch.zeros(q.shape[0], 4, 4, dtype=DTYPE)
        t[:, :3, :3] = rpy_to_matrix(q[:, 3:6])
        t[:, :3, 3] = q[:, :3]
        t[:, 3, 3] = 1.0
        return t

    def link_poses(self, q, frames: list[str] | None = None) -> dict[str, torch.Tensor]:
        """World poses (B, 4, 4) of every link (or of ``frames``), differentiable in ``q``."""
        q = self.as_q(q)
        rel = self.chain.forward_kinematics(q[:, 6:])
        t_root = self.root_transform(q)
        names = frames if frames is not None else self.link_names
        out = {}
        for n in names:
            self._check_frame(n)
            out[n] = t_root if n == self.root_link else t_root @ rel[n].get_matrix()
        return out

    def frame_pose(self, q, frame: str) -> torch.Tensor:
        """World pose (B, 4, 4) of one frame."""
        return self.link_poses(q, [frame])[frame]

    def jacobian_frames(self, frames: list[str]) -> list[str]:
        """Links whose poses :meth:`jacobian` needs for ``frames`` (pass them to :meth:`link_poses` once, then
        reuse the poses for several Jacobians)."""
        need = {self.root_link}
        for frame in frames:
            self._check_frame(frame)
            need |= {frame} | {self._joint_child[i] for i in self._ancestors[frame]}
        return sorted(need)

    def jacobian(self, q, frame: str, poses: dict[str, torch.Tensor] | None = None) -> torch.Tensor:
        """Geometric Jacobian (B, 6, n_dof) of ``frame``: rows [v (3); omega (3)] in world axes.

        Args:
            q: (B, n_dof) or (n_dof,) configuration.
            frame: link or frame name.
            poses: the output of :meth:`link_poses` for ``q``, to reuse.
        """
        q = self.as_q(q)
        self._check_frame(frame)
        anc = self._ancestors[frame]
        if poses is None:
            poses = self.link_poses(q, self.jacobian_frames([frame]))
        b = q.shape[0]
        p = poses[frame][:, :3, 3]  # (B, 3)
        jac = torch.zeros(b, 6, self.n_dof, dtype=DTYPE)
        jac[:, :3, :3] = torch.eye(3, dtype=DTYPE)
        e = rpy_rate_basis(q[:, 3:6])  # (B, 3, 3)
        p_root = q[:, :3]
        jac[:, 3:, 3:6] = e
        jac[:, :3, 3:6] = torch.linalg.cross(e.transpose(1, 2), (p - p_root).unsqueeze(1).expand(b, 3, 3), dim=-1).transpose(1, 2)
        if anc:
            child_t = torch.stack([poses[self._joint_child[i]] for i in anc], 1)  # (B, k, 4, 4)
            axes = torch.einsum("bkij,kj->bki", child_t[:, :, :3, :3], self._axis[anc])  # (B, k, 3)
            origins = child_t[:, :, :3, 3]
            lin = torch.linalg.cross(axes, p.unsqueeze(1) - origins, dim=-1)
            cols = torch.tensor(anc) + 6
            jac[:, :3, cols] = lin.transpose(1, 2)
            jac[:, 3:, cols] = axes.transpose(1, 2)
        return jac

    def center_of_mass(self, q) -> torch.Tensor:
        """Whole-body centre of mass (B, 3) [m] in the world frame."""
        q = self.as_q(q)
        names = [n for n, li in self.inertias.items() if li.mass > 0]
        poses = self.link_poses(q, names)
        total = torch.zeros(q.shape[0], 3, dtype=DTYPE)
        for n in names:
            li = self.inertias[n]
            c = torch.as_tensor(li.com, dtype=DTYPE)
            total = total + li.mass * (poses[n][:, :3, :3] @ c + poses[n][:, :3, 3])
        return total / self.total_mass
