"""Full multibody dynamics of a floating-base robot, for the ZMP (torch, float64, batched).

Every link's mass, centre of mass and rotational inertia enter, the root's own motion
included; there is no cart-table / LIPM approximation. One recursive forward pass over
the links in topological order propagates poses, velocities and accelerations from the
floating root, vectorised over T samples (no Python loop over time) and differentiable
by autograd in ``q``, ``qd`` and ``qdd``.

Conventions (see :mod:`swingopt.robots.model`): ``q = [root_x, root_y, root_z,
root_roll, root_pitch, root_yaw, joint_0, ...]`` (n_dof = 6 + n_joints), root
orientation ``R = Rz(yaw) Ry(pitch) Rx(roll)``; ``qd``/``qdd`` are the time
derivatives of ``q`` (so the root's angular part is roll-pitch-yaw *rates*, mapped to
the world angular velocity by :func:`~swingopt.robots.rotations.rpy_rate_basis`).
All vectors are in world axes; gravity is ``g = (0, 0, -gravity)``.

ZMP (derivation in :func:`zmp`)::

    f = dP/dt - M g                         total ground-reaction force  (N)
    n = dL/dt - c_M x M g                   its moment about the world origin (N m)
    p_x = (z0 f_x - n_y) / f_z,   p_y = (z0 f_y + n_x) / f_z     on the plane z = z0
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from swingopt.pipeline.errors import RobotModelError
from swingopt.robots.model import DTYPE, RobotModel
from swingopt.robots.rotations import rpy_rate_basis, rpy_to_matrix, skew

STANDARD_GRAVITY = 9.80665  # [m/s^2]


@dataclass(frozen=True)
class LinkMotion:
    """Motion of every link of a :class:`RigidBodyTree`, batched over T samples.

    Links are in :attr:`RigidBodyTree.link_names` order (topological, root first).

    Attributes:
        com: (T, L, 3) world COM positions [m].
        com_vel: (T, L, 3) world COM velocities [m/s].
        com_acc: (T, L, 3) world COM accelerations [m/s^2].
        omega: (T, L, 3) angular velocities, world axes [rad/s].
        omega_dot: (T, L, 3) angular accelerations, world axes [rad/s^2].
        rotation: (T, L, 3, 3) link-to-world rotations.
    """

    com: Tensor
    com_vel: Tensor
    com_acc: Tensor
    omega: Tensor
    omega_dot: Tensor
    rotation: Tensor


def _floats(text: str | None, default: str) -> list[float]:
    return [float(x) for x in (text if text is not None else default).split()]


def _joint_link(joint: ET.Element, tag: str, source: str | Path) -> str:
    """The ``link`` attribute of a URDF joint's ``<parent>`` or ``<child>`` (``tag``); RobotModelError when absent."""
    element = joint.find(tag)
    link = element.get("link") if element is not None else None
    if link is None:
        raise RobotModelError(source, f"joint {joint.get('name')!r} has no <{tag} link=...>", f"a <{tag} link=\"NAME\"/> element")
    return link


def _root_angular(rpy: Tensor, rpy_d: Tensor, rpy_dd: Tensor) -> tuple[Tensor, Tensor]:
    """World angular velocity and acceleration (T, 3) of the root from rpy and its rates.

    omega = E(rpy) rpy_d and omega_dot = E rpy_dd + dE/dt rpy_d with E = [Rz Ry e_x, Rz e_y, e_z]
    (:func:`rpy_rate_basis`).
    """
    e = rpy_rate_basis(rpy)  # (T, 3, 3)
    omega = (e @ rpy_d.unsqueeze(-1)).squeeze(-1)
    _, p, y = rpy.unbind(-1)
    rd, pd, yd = rpy_d.unbind(-1)
    cp, sp, cy, sy = torch.cos(p), torch.sin(p), torch.cos(y), torch.sin(y)
    # d/dt of the roll column [cy cp, sy cp, -sp] and of the pitch column [-sy, cy, 0]
    d_roll = torch.stack([-sy * cp * yd - cy * sp * pd, cy * cp * yd - sy * sp * pd, -cp * pd], -1)
    d_pitch = torch.stack([-cy * yd, -sy * yd, torch.zeros_like(yd)], -1)
    omega_dot = (e @ rpy_dd.unsqueeze(-1)).squeeze(-1) + d_roll * rd.unsqueeze(-1) + d_pitch * pd.unsqueeze(-1)
    return omega, omega_dot


class RigidBodyTree:
    """Kinematic tree with mass properties, for batched recursive Newton-Euler style passes.

    Built once from a :class:`RobotModel` and its URDF text (joint origins, axes and the
    tree structure are parsed from the URDF; masses, COMs and inertias are taken from
    ``model.inertias``). Links with zero mass are kept in :class:`LinkMotion` but skipped
    in the momentum sums.

    Args:
        model: floating-base kinematics of ``urdf`` (gives the DoF order).
        urdf: the URDF XML text ``model`` was built from.

    Attributes:
        model: the kinematics model.
        link_names: (L,) link names in topological order (root first).
        parent: (L,) parent index per link, -1 for the root.
        dof: (L,) index into ``q`` of the joint moving each link, -1 for fixed joints / root.
        mass: (L,) link masses [kg].
        com_local: (L, 3) COMs in the link frames [m].
        inertia_local: (L, 3, 3) inertias about the COMs in link axes [kg m^2].
        total_mass: whole-body mass [kg].
    """

    def __init__(self, model: RobotModel, urdf: str) -> None:
        try:
            root = ET.fromstring(urdf)
        except ET.ParseError as exc:
            raise RobotModelError(model.source, f"malformed URDF XML: {exc}") from None
        self.model = model
        joint_index = {n: 6 + i for i, n in enumerate(model.joint_names)}
        children: dict[str, list[ET.Element]] = {}
        for j in root.findall("joint"):
            jtype = j.get("type")
            if jtype not in ("revolute", "continuous", "fixed"):
                raise RobotModelError(model.source, f"joint {j.get('name')!r} has type {jtype!r}", "revolute, continuous or fixed")
            children.setdefault(_joint_link(j, "parent", model.source), []).append(j)

        names: list[str] = [model.root_link]
        parent: list[int] = [-1]
        dof: list[int] = [-1]
        origin_r: list[np.ndarray] = [np.eye(3)]
        origin_t: list[np.ndarray] = [np.zeros(3)]
        axis: list[np.ndarray] = [np.zeros(3)]
        k = 0
        while k < len(names):  # breadth-first: parents always precede children
            for j in children.get(names[k], []):
                o = j.find("origin")
                xyz = _floats(o.get("xyz") if o is not None else None, "0 0 0")
                rpy = _floats(o.get("rpy") if o is not None else None, "0 0 0")
                names.append(_joint_link(j, "child", model.source))
                parent.append(k)
                origin_r.append(rpy_to_matrix(torch.tensor(rpy, dtype=DTYPE)).numpy())
                origin_t.append(np.array(xyz))
                if j.get("type") == "fixed":
                    dof.append(-1)
                    axis.append(np.zeros(3))
                else:
                    if j.get("name") not in joint_index:
                        raise RobotModelError(model.source, f"joint {j.get('name')!r} is not in the model's joints")
                    dof.append(joint_index[j.get("name")])
                    ax = j.find("axis")
                    a = np.array(_floats(ax.get("xyz") if ax is not None else None, "1 0 0"))
                    axis.append(a / np.linalg.norm(a))
            k += 1
        if len(names) != len(set(names)) or set(names) != set(model.link_names):
            raise RobotModelError(model.source, "URDF links do not form one tree matching the model")
        if sorted(d for d in dof if d >= 0) != list(range(6, model.n_dof)):
            raise RobotModelError(model.source, "URDF joints do not match the model's joints")

        self.link_names = names
        self.parent = parent
        self.dof = dof
        self.n_links = len(names)
        li = [model.inertias.get(n) for n in names]
        self.mass = torch.tensor([x.mass if x is not None else 0.0 for x in li], dtype=DTYPE)
        self.com_local = torch.tensor(np.array([x.com if x is not None else np.zeros(3) for x in li]), dtype=DTYPE)
        self.inertia_local = torch.tensor(np.array([x.inertia if x is not None else np.zeros((3, 3)) for x in li]), dtype=DTYPE)
        self.massive = [i for i in range(self.n_links) if float(self.mass[i]) > 0.0]
        self._massive_idx = torch.tensor(self.massive, dtype=torch.long)
        self.total_mass = float(self.mass.sum())

        # constant per-joint factors: R_origin Rot(a, th) = R_o + sin th (R_o K) + (1 - cos th) (R_o K^2)
        self._r0 = torch.tensor(np.array(origin_r), dtype=DTYPE)  # (L, 3, 3)
        self._t0 = torch.tensor(np.array(origin_t), dtype=DTYPE)  # (L, 3)
        kmat = skew(torch.tensor(np.array(axis), dtype=DTYPE))
        self._r0k = self._r0 @ kmat
        self._r0k2 = self._r0 @ kmat @ kmat
        self._axis_parent = torch.einsum("lij,lj->li", self._r0, torch.tensor(np.array(axis), dtype=DTYPE))  # axis in parent axes

    # ------------------------------------------------------------------ passes
    def _as_batch(self, x) -> Tensor:
        x = torch.as_tensor(x, dtype=DTYPE)
        if x.ndim == 1:
            x = x.unsqueeze(0)
        if x.ndim != 2 or x.shape[-1] != self.model.n_dof:
            raise ValueError(f"expected (T, {self.model.n_dof}) values, got shape {tuple(x.shape)}")
        return x

    def _joint_rotation(self, i: int, q: Tensor) -> Tensor:
        """Rotation (T, 3, 3) of link ``i`` relative to its parent link."""
        d = self.dof[i]
        if d < 0:
            return self._r0[i].expand(q.shape[0], 3, 3)
        th = q[:, d].reshape(-1, 1, 1)
        return self._r0[i] + torch.sin(th) * self._r0k[i] + (1.0 - torch.cos(th)) * self._r0k2[i]

    def link_poses(self, q) -> tuple[Tensor, Tensor]:
        """World rotations (T, L, 3, 3) and origins (T, L, 3) [m] of every link."""
        q = self._as_batch(q)
        rot = [rpy_to_matrix(q[:, 3:6])]
        pos = [q[:, :3]]
        for i in range(1, self.n_links):
            p = self.parent[i]
            pos.append(pos[p] + rot[p] @ self._t0[i])
            rot.append(rot[p] @ self._joint_rotation(i, q))
        return torch.stack(rot, 1), torch.stack(pos, 1)

    def link_motion(self, q, qd, qdd) -> LinkMotion:
        """Poses, COM velocities/accelerations and angular velocities/accelerations of every link.

        Recursive forward pass from the root: for link i with parent p, joint axis z_i
        (world) and joint rate/acceleration (qd_i, qdd_i), r = o_i - o_p::

            omega_i     = omega_p + z_i qd_i
            omega_dot_i = omega_dot_p + z_i qdd_i + omega_p x z_i qd_i
            v_i = v_p + omega_p x r,   a_i = a_p + omega_dot_p x r + omega_p x (omega_p x r)

        and the COM c_i = o_i + R_i c_local: a_c = a_i + omega_dot_i x (c_i - o_i)
        + omega_i x (omega_i x (c_i - o_i)). The root starts from (xyz, xyz_dot, xyz_ddot)
        and omega = E(rpy) rpy_dot, omega_dot = E rpy_ddot + dE/dt rpy_dot.

        Args:
            q: (T, n_dof) configurations [m, rad].
            qd: (T, n_dof) their time derivatives [m/s, rad/s].
            qdd: (T, n_dof) second time derivatives [m/s^2, rad/s^2].

        Returns:
            The :class:`LinkMotion` (links in :attr:`link_names` order).
        """
        q, qd, qdd = self._as_batch(q), self._as_batch(qd), self._as_batch(qdd)
        cross = torch.linalg.cross
        w0, wd0 = _root_angular(q[:, 3:6], qd[:, 3:6], qdd[:, 3:6])
        rot, pos, vel, acc, om, omd = [rpy_to_matrix(q[:, 3:6])], [q[:, :3]], [qd[:, :3]], [qdd[:, :3]], [w0], [wd0]
        for i in range(1, self.n_links):
            p = self.parent[i]
            r = rot[p] @ self._t0[i]  # (T, 3) parent origin -> joint origin
            wp, wdp = om[p], omd[p]
            wxr = cross(wp, r, dim=-1)
            pos.append(pos[p] + r)
            vel.append(vel[p] + wxr)
            acc.append(acc[p] + cross(wdp, r, dim=-1) + cross(wp, wxr, dim=-1))
            rot.append(rot[p] @ self._joint_rotation(i, q))
            d = self.dof[i]
            if d < 0:
                om.append(wp)
                omd.append(wdp)
            else:
                z = rot[p] @ self._axis_parent[i]
                rate, racc = qd[:, d : d + 1], qdd[:, d : d + 1]
                om.append(wp + z * rate)
                omd.append(wdp + z * racc + cross(wp, z, dim=-1) * rate)
        rot_t = torch.stack(rot, 1)  # (T, L, 3, 3)
        w, wd = torch.stack(om, 1), torch.stack(omd, 1)
        rc = torch.einsum("tlij,lj->tli", rot_t, self.com_local)  # origin -> COM, world axes
        wxrc = cross(w, rc, dim=-1)
        com = torch.stack(pos, 1) + rc
        com_vel = torch.stack(vel, 1) + wxrc
        com_acc = torch.stack(acc, 1) + cross(wd, rc, dim=-1) + cross(w, wxrc, dim=-1)
        return LinkMotion(com=com, com_vel=com_vel, com_acc=com_acc, omega=w, omega_dot=wd, rotation=rot_t)

    def momentum_rates(self, q, qd, qdd, motion: LinkMotion | None = None) -> tuple[Tensor, Tensor]:
        """Rates of the total linear momentum and of the angular momentum about the world origin.

        dP/dt = sum_i m_i a_ci;  dL/dt = sum_i (c_i x m_i a_ci + I_i omega_dot_i + omega_i x I_i omega_i)
        with I_i = R_i I_local R_i^T (world axes); zero-mass links are skipped.

        Args:
            q, qd, qdd: (T, n_dof) trajectory samples (see :meth:`link_motion`).
            motion: the :meth:`link_motion` of these samples, to reuse.

        Returns:
            (T, 3) dP/dt [N] and (T, 3) dL/dt [N m].
        """
        lm = motion if motion is not None else self.link_motion(q, qd, qdd)
        idx = self._massive_idx
        m = self.mass[idx].unsqueeze(-1)  # (Lm, 1)
        c, a, w, wd, rot = lm.com[:, idx], lm.com_acc[:, idx], lm.omega[:, idx], lm.omega_dot[:, idx], lm.rotation[:, idx]
        inertia = self.inertia_local[idx]
        ma = m * a
        dp = ma.sum(1)

        def world_inertia_times(v: Tensor) -> Tensor:  # R I_local R^T v, (T, Lm, 3)
            local = torch.einsum("tlji,tlj->tli", rot, v)
            return torch.einsum("tlij,tlj->tli", rot, torch.einsum("lij,tlj->tli", inertia, local))

        dl = (torch.linalg.cross(c, ma, dim=-1) + world_inertia_times(wd) + torch.linalg.cross(w, world_inertia_times(w), dim=-1)).sum(1)
        return dp, dl

    def momentum(self, q, qd) -> tuple[Tensor, Tensor]:
        """Total linear momentum (T, 3) [kg m/s] and angular momentum about the world origin (T, 3) [kg m^2/s]."""
        qd = self._as_batch(qd)
        lm = self.link_motion(q, qd, torch.zeros_like(qd))
        idx = self._massive_idx
        m = self.mass[idx].unsqueeze(-1)
        c, v, w, rot = lm.com[:, idx], lm.com_vel[:, idx], lm.omega[:, idx], lm.rotation[:, idx]
        w_local = torch.einsum("tlji,tlj->tli", rot, w)
        iw = torch.einsum("tlij,tlj->tli", rot, torch.einsum("lij,tlj->tli", self.inertia_local[idx], w_local))
        return (m * v).sum(1), (torch.linalg.cross(c, m * v, dim=-1) + iw).sum(1)


def center_of_mass(tree: RigidBodyTree, q) -> Tensor:
    """Whole-body centre of mass (T, 3) [m] in the world frame, differentiable in ``q`` (T, n_dof)."""
    rot, pos = tree.link_poses(q)
    idx = tree._massive_idx
    c = pos[:, idx] + torch.einsum("tlij,lj->tli", rot[:, idx], tree.com_local[idx])
    return (tree.mass[idx].unsqueeze(-1) * c).sum(1) / tree.total_mass


def zmp(tree: RigidBodyTree, q, qd, qdd, gravity: float = STANDARD_GRAVITY, floor_z: float = 0.0) -> Tensor:
    r"""Zero-moment point (T, 2) [m] on the floor plane z = floor_z, from full multibody dynamics.

    Gravity is g = (0, 0, -gravity). Newton-Euler for the whole robot with the ground
    reaction (force f, moment n about the world origin) as the only external wrench
    besides gravity::

        f + M g = dP/dt                  =>  f = dP/dt - M g
        n + c_M x M g = dL/dt            =>  n = dL/dt - c_M x M g

    where P, L are the total linear momentum and the angular momentum about the world
    origin (:meth:`RigidBodyTree.momentum_rates`), M the total mass and c_M the whole-body
    COM (so c_M x M g = sum_i m_i c_i x g). The moment of the reaction about a floor point
    p = (p_x, p_y, z0) is n_p = n - p x f; the ZMP is the p where its horizontal
    components vanish::

        (n - p x f)_x = n_x - (p_y f_z - z0 f_y) = 0   =>  p_y = (n_x + z0 f_y) / f_z
        (n - p x f)_y = n_y - (z0 f_x - p_x f_z) = 0   =>  p_x = (z0 f_x - n_y) / f_z

    Written out (a_i COM acceleration of link i, H_i = I_i omega_dot_i + omega_i x I_i omega_i)::

        p_x = [ sum m_i (a_iz + g) c_ix - sum m_i (c_iz - z0) a_ix - sum H_iy ] / sum m_i (a_iz + g)
        p_y = [ sum m_i (a_iz + g) c_iy - sum m_i (c_iz - z0) a_iy + sum H_ix ] / sum m_i (a_iz + g)

    Static (qd = qdd = 0): p = (c_Mx, c_My). f_z <= 0 (flight phase) has no ZMP (inf/nan).

    Args:
        tree: the robot's :class:`RigidBodyTree`.
        q: (T, n_dof) configurations [m, rad].
        qd: (T, n_dof) velocities (time derivatives of q).
        qdd: (T, n_dof) accelerations.
        gravity: magnitude of gravity [m/s^2].
        floor_z: height of the floor plane [m].

    Returns:
        (T, 2) ZMP [p_x, p_y] [m], world frame; sample t depends on (q_t, qd_t, qdd_t) only.
    """
    lm = tree.link_motion(q, qd, qdd)
    dp, dl = tree.momentum_rates(q, qd, qdd, motion=lm)
    idx = tree._massive_idx
    mc = (tree.mass[idx].unsqueeze(-1) * lm.com[:, idx]).sum(1)  # (T, 3) M c_M
    g = torch.tensor([0.0, 0.0, -gravity], dtype=DTYPE)
    f = dp - tree.total_mass * g
    n = dl - torch.linalg.cross(mc, g.expand_as(mc), dim=-1)
    px = (floor_z * f[:, 0] - n[:, 1]) / f[:, 2]
    py = (floor_z * f[:, 1] + n[:, 0]) / f[:, 2]
    return torch.stack([px, py], -1)
