"""Tests for swingopt.robots.dynamics (full multibody ZMP), against independent references.

References: finite differences of positions / rotations / momenta along smooth
trajectories, PyBullet's floating-base inverse dynamics, torch's gradcheck, and closed
forms for a single rigid body.
"""

from __future__ import annotations

import re

import numpy as np
import pybullet
import pytest
import torch
from scipy.spatial.transform import Rotation

from swingopt.pipeline.errors import RobotModelError
from swingopt.robots.dynamics import STANDARD_GRAVITY, RigidBodyTree, center_of_mass, zmp
from swingopt.robots.model import RobotModel

DT = torch.float64
G = STANDARD_GRAVITY


def _random_states(n_dof: int, count: int, seed: int, scale: float = 0.3) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    q = scale * torch.randn(count, n_dof, generator=g, dtype=DT)
    q[:, 2] += 1.0
    qd = torch.randn(count, n_dof, generator=g, dtype=DT)
    qdd = 3.0 * torch.randn(count, n_dof, generator=g, dtype=DT)
    return q, qd, qdd


class _Sine:
    """q(t) = q0 + a sin(w t + phi) per DoF, with exact derivatives."""

    def __init__(self, n_dof: int, seed: int) -> None:
        g = torch.Generator().manual_seed(seed)
        self.q0 = 0.3 * torch.randn(n_dof, generator=g, dtype=DT)
        self.q0[2] = 1.0
        self.a = 0.4 * torch.rand(n_dof, generator=g, dtype=DT)
        self.w = 1.0 + 4.0 * torch.rand(n_dof, generator=g, dtype=DT)
        self.phi = 6.28 * torch.rand(n_dof, generator=g, dtype=DT)

    def __call__(self, t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        arg = self.w * t.reshape(-1, 1) + self.phi
        return self.q0 + self.a * torch.sin(arg), self.a * self.w * torch.cos(arg), -self.a * self.w**2 * torch.sin(arg)


def _d1(f, t: torch.Tensor, h: float) -> torch.Tensor:
    """Five-point central first derivative (error O(h^4))."""
    return (-f(t + 2 * h) + 8 * f(t + h) - 8 * f(t - h) + f(t - 2 * h)) / (12 * h)


def _d2(f, t: torch.Tensor, h: float) -> torch.Tensor:
    """Five-point central second derivative (error O(h^4))."""
    return (-f(t + 2 * h) + 16 * f(t + h) - 30 * f(t) + 16 * f(t - h) - f(t - 2 * h)) / (12 * h * h)


def _rel_err(a: torch.Tensor, b: torch.Tensor) -> float:
    return float((a - b).abs().max() / b.abs().max())


# ---------------------------------------------------------------------- 1. static pose
def test_static_zmp_is_com_projection(swing, tree):
    model = swing.kinematics
    q, _, _ = _random_states(model.n_dof, 8, seed=1)
    zero = torch.zeros_like(q)
    com = center_of_mass(tree, q)
    p = zmp(tree, q, zero, zero)
    assert float((p - com[:, :2]).abs().max()) < 1e-12
    # the floor height does not move a static ZMP, nor does the magnitude of gravity
    assert float((zmp(tree, q, zero, zero, gravity=3.7, floor_z=0.4) - com[:, :2]).abs().max()) < 1e-12
    # RobotModel (pytorch-kinematics) stores joint origins in float32 (~1e-8 m); the
    # float64 comparison at 1e-12 is against PyBullet in test_zmp_matches_pybullet.
    assert float((com - model.center_of_mass(q)).abs().max()) < 1e-7
    rot, pos = tree.link_poses(q)
    poses = model.link_poses(q, tree.link_names)
    for i, name in enumerate(tree.link_names):
        assert float((rot[:, i] - poses[name][:, :3, :3]).abs().max()) < 1e-6
        assert float((pos[:, i] - poses[name][:, :3, 3]).abs().max()) < 1e-6
    assert tree.total_mass == pytest.approx(model.total_mass, rel=1e-14)


# ---------------------------------------------------------------------- 2. link motion
def test_link_motion_matches_finite_differences(swing, tree):
    traj = _Sine(swing.kinematics.n_dof, seed=2)
    t = torch.linspace(0.0, 1.0, 7, dtype=DT)
    h = 1e-3
    lm = tree.link_motion(*traj(t))
    idx = tree.massive

    def com(tt):
        return tree.link_motion(traj(tt)[0], *[torch.zeros_like(x) for x in traj(tt)[1:]]).com[:, idx]

    def motion(tt):
        return tree.link_motion(*traj(tt))

    assert _rel_err(lm.com_vel[:, idx], _d1(com, t, h)) < 1e-6
    assert _rel_err(lm.com_acc[:, idx], _d2(com, t, h)) < 1e-6
    assert _rel_err(lm.omega_dot, _d1(lambda tt: motion(tt).omega, t, h)) < 1e-6

    # world angular velocity from the rotation log map: log(R(t+h) R(t-h)^T) / 2h = omega + O(h^2),
    # odd in h, so one Richardson step gives O(h^4)
    def log_rate(step: float) -> torch.Tensor:
        r_plus, r_minus = motion(t + step).rotation, motion(t - step).rotation
        rel = (r_plus @ r_minus.transpose(-1, -2)).reshape(-1, 3, 3).numpy()
        return torch.from_numpy(Rotation.from_matrix(rel).as_rotvec()).reshape(r_plus.shape[:-1]) / (2 * step)

    omega_fd = (4 * log_rate(h) - log_rate(2 * h)) / 3
    assert _rel_err(lm.omega, omega_fd) < 1e-6
    # the FD is sensitive: a 1 % error in one joint rate is detected
    _, qd, _ = traj(t)
    qd_bad = qd.clone()
    qd_bad[:, 10] *= 1.01
    assert _rel_err(tree.link_motion(traj(t)[0], qd_bad, traj(t)[2]).omega, omega_fd) > 1e-4


# ---------------------------------------------------------------------- 3. momentum rates
def _momentum_reference(swing, tree, q, qd):
    """Total P and L about the origin, summed link by link from COM velocities and omegas (numpy)."""
    lm = tree.link_motion(q, qd, torch.zeros_like(qd))
    com, vel, omega, rot = (x.numpy() for x in (lm.com, lm.com_vel, lm.omega, lm.rotation))
    p_tot = np.zeros((q.shape[0], 3))
    l_tot = np.zeros((q.shape[0], 3))
    for i, name in enumerate(tree.link_names):
        li = swing.kinematics.inertias.get(name)
        if li is None or li.mass == 0:
            continue
        inertia_world = rot[:, i] @ li.inertia @ rot[:, i].transpose(0, 2, 1)
        p_tot += li.mass * vel[:, i]
        l_tot += np.cross(com[:, i], li.mass * vel[:, i]) + np.einsum("tij,tj->ti", inertia_world, omega[:, i])
    return torch.from_numpy(np.concatenate([p_tot, l_tot], -1))


def test_momentum_rates_match_finite_differences(swing, tree):
    traj = _Sine(swing.kinematics.n_dof, seed=3)
    t = torch.linspace(0.0, 1.0, 5, dtype=DT)
    dp, dl = tree.momentum_rates(*traj(t))
    fd = _d1(lambda tt: _momentum_reference(swing, tree, *traj(tt)[:2]), t, 1e-3)
    assert _rel_err(dp, fd[:, :3]) < 1e-6
    assert _rel_err(dl, fd[:, 3:]) < 1e-6
    # linear momentum rate is the total mass times the whole-body COM acceleration
    com_acc = _d2(lambda tt: center_of_mass(tree, traj(tt)[0]), t, 1e-3)
    assert _rel_err(dp, tree.total_mass * com_acc) < 1e-6
    # momentum() agrees with the link-by-link reference
    p_tot, l_tot = tree.momentum(*traj(t)[:2])
    assert _rel_err(torch.cat([p_tot, l_tot], -1), _momentum_reference(swing, tree, *traj(t)[:2])) < 1e-12


# ---------------------------------------------------------------------- 4. PyBullet
class _BulletZmp:
    """ZMP from PyBullet's floating-base inverse dynamics (``calculateInverseDynamics``, flags=0).

    Conventions found for pybullet 3.2.x (a wrong choice gives O(0.1 m) errors, not 1e-6):
    the base of a URDF multibody is its *inertial* frame (base COM, principal axes of the
    URDF inertia); positions are 7 + n (base xyz, quaternion xyzw, movable joints in
    PyBullet joint-index order), velocities/accelerations 6 + n with the base part
    [angular (3), linear (3)] in base axes (classical acceleration of the base COM); the
    returned base part is [force (3), moment about the base COM (3)] in base axes. A base
    orientation other than identity is applied in the wrong order, so the computation is
    done in the frame of the base's inertial frame itself: identity base pose, gravity
    rotated into that frame with ``setGravity``.
    """

    def __init__(self, swing, tmp_path) -> None:
        path = tmp_path / "swing.urdf"
        path.write_text(swing.urdf)
        self.model: RobotModel = swing.kinematics
        self.cid = pybullet.connect(pybullet.DIRECT)
        self.body = pybullet.loadURDF(str(path), flags=pybullet.URDF_USE_INERTIA_FROM_FILE, physicsClientId=self.cid)
        n = pybullet.getNumJoints(self.body, physicsClientId=self.cid)
        self.movable, self.child_of = [], {}
        for j in range(-1, n):
            pybullet.changeDynamics(self.body, j, linearDamping=0, angularDamping=0, jointDamping=0, physicsClientId=self.cid)
        for j in range(n):
            info = pybullet.getJointInfo(self.body, j, physicsClientId=self.cid)
            self.child_of[info[12].decode()] = j
            if info[2] != pybullet.JOINT_FIXED:
                self.movable.append((j, self.model.index(info[1].decode())))
        dyn = pybullet.getDynamicsInfo(self.body, -1, physicsClientId=self.cid)
        self.base_com = np.array(dyn[3])
        self.base_inertial_rot = np.array(pybullet.getMatrixFromQuaternion(dyn[4])).reshape(3, 3)

    def close(self) -> None:
        pybullet.disconnect(self.cid)

    def _root(self, q, qd, qdd):
        """Root rotation, world omega / omega_dot from rpy rates (independent of the module's code)."""
        roll, pitch, yaw = q[3:6]
        rot = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()  # Rz Ry Rx

        def basis(rpy):
            _, p, y = rpy
            return np.array([[np.cos(y) * np.cos(p), -np.sin(y), 0], [np.sin(y) * np.cos(p), np.cos(y), 0], [-np.sin(p), 0, 1]])

        h = 1e-5  # dE/dt by a central difference along the rpy rate (E is smooth; error ~1e-11)
        e_dot = (basis(q[3:6] + h * qd[3:6]) - basis(q[3:6] - h * qd[3:6])) / (2 * h)
        omega = basis(q[3:6]) @ qd[3:6]
        return rot, omega, basis(q[3:6]) @ qdd[3:6] + e_dot @ qd[3:6]

    def wrench_and_zmp(self, q, qd, qdd):
        """World ground-reaction force f (3,), moment about the origin n (3,), ZMP (2,) on z = 0."""
        rot0, omega, omega_dot = self._root(q, qd, qdd)
        r = rot0 @ self.base_com
        c_base = q[:3] + r
        v_base = qd[:3] + np.cross(omega, r)
        a_base = qdd[:3] + np.cross(omega_dot, r) + np.cross(omega, np.cross(omega, r))
        rf = rot0 @ self.base_inertial_rot  # base inertial frame -> world
        pybullet.setGravity(*(rf.T @ np.array([0.0, 0.0, -G])), physicsClientId=self.cid)
        pos = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0] + [q[k] for _, k in self.movable]
        vel = list(rf.T @ omega) + list(rf.T @ v_base) + [qd[k] for _, k in self.movable]
        acc = list(rf.T @ omega_dot) + list(rf.T @ a_base) + [qdd[k] for _, k in self.movable]
        tau = np.array(pybullet.calculateInverseDynamics(self.body, pos, vel, acc, flags=0, physicsClientId=self.cid))
        f = rf @ tau[:3]
        n = rf @ tau[3:6] + np.cross(c_base, f)
        return f, n, np.array([-n[1] / f[2], n[0] / f[2]])

    def link_coms(self, q) -> dict[str, np.ndarray]:
        """World COM of every link after placing the robot at ``q``."""
        rot0, _, _ = self._root(q, np.zeros_like(q), np.zeros_like(q))
        quat = Rotation.from_matrix(rot0 @ self.base_inertial_rot).as_quat()  # xyzw
        pybullet.resetBasePositionAndOrientation(self.body, q[:3] + rot0 @ self.base_com, quat, physicsClientId=self.cid)
        for j, k in self.movable:
            pybullet.resetJointState(self.body, j, q[k], physicsClientId=self.cid)
        out = {self.model.root_link: np.array(pybullet.getBasePositionAndOrientation(self.body, physicsClientId=self.cid)[0])}
        for name, j in self.child_of.items():
            out[name] = np.array(pybullet.getLinkState(self.body, j, computeForwardKinematics=True, physicsClientId=self.cid)[0])
        return out


def test_zmp_matches_pybullet(swing, tree, tmp_path):
    q, qd, qdd = _random_states(swing.kinematics.n_dof, 6, seed=4)
    q[0, 3:6] = 0.0  # one sample with a level root
    qd[1, :6] = 0.0  # one with the root at rest
    qdd[1, :6] = 0.0
    p = zmp(tree, q, qd, qdd)
    dp, dl = tree.momentum_rates(q, qd, qdd)
    mc = tree.total_mass * center_of_mass(tree, q)
    g = torch.tensor([0.0, 0.0, -G], dtype=DT)
    f_ours = dp - tree.total_mass * g
    n_ours = dl - torch.linalg.cross(mc, g.expand_as(mc), dim=-1)
    bullet = _BulletZmp(swing, tmp_path)
    try:
        worst_zmp = worst_f = worst_n = worst_com = 0.0
        for k in range(q.shape[0]):
            f, n, p_ref = bullet.wrench_and_zmp(q[k].numpy(), qd[k].numpy(), qdd[k].numpy())
            worst_zmp = max(worst_zmp, float(np.abs(p[k].numpy() - p_ref).max()))
            worst_f = max(worst_f, float(np.abs(f_ours[k].numpy() - f).max() / np.abs(f).max()))
            worst_n = max(worst_n, float(np.abs(n_ours[k].numpy() - n).max() / np.abs(n).max()))
        coms_ref = bullet.link_coms(q[2].numpy())
        coms = tree.link_motion(q[2:3], qd[2:3], qdd[2:3]).com[0].numpy()
        for i, name in enumerate(tree.link_names):
            worst_com = max(worst_com, float(np.abs(coms[i] - coms_ref[name]).max()))
    finally:
        bullet.close()
    assert worst_zmp < 1e-6, worst_zmp  # measured ~1e-11 m
    assert worst_f < 1e-9 and worst_n < 1e-9, (worst_f, worst_n)
    assert worst_com < 1e-12, worst_com
    # the samples are dynamic: the ZMP is far from the COM projection
    assert float((p - mc[:, :2] / tree.total_mass).abs().max()) > 0.05


# ---------------------------------------------------------------------- 5. gradients
@pytest.mark.slow
def test_gradients_match_finite_differences(swing, tree):
    q, qd, qdd = _random_states(swing.kinematics.n_dof, 3, seed=5)
    inputs = tuple(x.clone().requires_grad_(True) for x in (q, qd, qdd))
    # the full (6 x 3*3*n_dof) Jacobian, including the zero blocks between samples
    assert torch.autograd.gradcheck(lambda a, b, c: zmp(tree, a, b, c), inputs, eps=1e-6, atol=1e-6, rtol=1e-6)
    # batching: each sample of a batch equals the sample on its own
    single = torch.cat([zmp(tree, q[k : k + 1], qd[k : k + 1], qdd[k : k + 1]) for k in range(3)])
    assert float((single - zmp(tree, q, qd, qdd)).abs().max()) < 1e-14


# ---------------------------------------------------------------------- 6. closed forms
_BOX_URDF = """<robot name="box">
  <link name="box">
    <inertial>
      <origin xyz="{cx} {cy} {cz}" rpy="0 0 0"/>
      <mass value="{m}"/>
      <inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/>
    </inertial>
  </link>
  <link name="tip"><inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <joint name="tip_joint" type="revolute">
    <parent link="box"/><child link="tip"/><origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" velocity="1" effort="1"/>
  </joint>
</robot>"""


def _box(com=(0.0, 0.0, 0.0), mass=2.0, size=(0.3, 0.2, 0.5)) -> tuple[RigidBodyTree, np.ndarray]:
    a, b, c = size
    inertia = mass / 12 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    urdf = _BOX_URDF.format(cx=com[0], cy=com[1], cz=com[2], m=mass, ixx=inertia[0], iyy=inertia[1], izz=inertia[2])
    return RigidBodyTree(RobotModel(urdf), urdf), np.diag(inertia)


def test_single_body_accelerating_horizontally():
    tree, _ = _box(com=(0.05, -0.02, 0.1), mass=3.0)
    q = torch.zeros(4, 7, dtype=DT)
    q[:, :3] = torch.tensor([0.2, 0.1, 0.8], dtype=DT)
    q[:, 3:6] = torch.tensor([0.1, -0.2, 0.3], dtype=DT)  # tilted, but not rotating
    qdd = torch.zeros_like(q)
    qdd[:, 0] = torch.tensor([1.5, -2.0, 0.0, 3.0], dtype=DT)  # a_x
    qdd[:, 1] = torch.tensor([0.0, 0.7, 0.0, 0.0], dtype=DT)  # a_y
    qdd[3, 2] = 2.0  # a_z
    qd = torch.zeros_like(q)
    qd[:, :3] = 0.9  # a constant velocity changes nothing
    c = center_of_mass(tree, q)
    h = c[:, 2] - 0.0
    g_eff = G + qdd[:, 2]
    expected = torch.stack([c[:, 0] - h * qdd[:, 0] / g_eff, c[:, 1] - h * qdd[:, 1] / g_eff], -1)
    assert float((zmp(tree, q, qd, qdd) - expected).abs().max()) < 1e-14
    # on a raised floor, the lever arm is the height above that floor
    expected_raised = c[0, 0] - (c[0, 2] - 0.3) * 1.5 / G
    assert float(zmp(tree, q, qd, qdd, floor_z=0.3)[0, 0]) == pytest.approx(float(expected_raised), abs=1e-14)


def test_single_body_spinning_about_vertical():
    tree, inertia = _box(mass=2.0)
    q = torch.zeros(3, 7, dtype=DT)
    q[:, :3] = torch.tensor([0.3, -0.1, 0.9], dtype=DT)
    qd = torch.zeros_like(q)
    qdd = torch.zeros_like(q)
    qd[:, 5] = torch.tensor([5.0, -8.0, 12.0], dtype=DT)  # yaw rate about the vertical principal axis
    qdd[:, 5] = torch.tensor([0.0, 4.0, -30.0], dtype=DT)  # and yaw acceleration
    p = zmp(tree, q, qd, qdd)
    assert float((p - q[:, :2]).abs().max()) < 1e-14
    # tilted by a pitch theta and spinning about the vertical at rate w: the gyroscopic
    # moment w x (I w) = w^2 (-I_yz, I_xz, 0) shifts the ZMP by -I_xz w^2 / (m g) in x
    theta, w = 0.4, 6.0
    q_tilt = q[:1].clone()
    q_tilt[0, 4] = theta
    qd_tilt = torch.zeros_like(q_tilt)
    qd_tilt[0, 5] = w
    r = Rotation.from_euler("y", theta).as_matrix()
    i_xz = (r @ inertia @ r.T)[0, 2]
    p_tilt = zmp(tree, q_tilt, qd_tilt, torch.zeros_like(q_tilt))
    assert abs(i_xz * w * w / (2.0 * G)) > 1e-3  # the shift is not negligible
    assert float(p_tilt[0, 0]) == pytest.approx(float(q_tilt[0, 0]) - i_xz * w * w / (2.0 * G), abs=1e-14)
    assert float(p_tilt[0, 1]) == pytest.approx(float(q_tilt[0, 1]), abs=1e-14)


@pytest.mark.parametrize("tag", ["parent", "child"])
def test_a_joint_without_its_parent_or_child_link_is_named(swing, tag):
    urdf = swing.urdf
    joint = re.search(r'<joint name="RARM_JOINT2".*?</joint>', urdf, re.S)
    assert joint is not None
    cut = re.sub(rf"<{tag} [^>]*/>", "", joint.group(0))
    with pytest.raises(RobotModelError, match=rf"joint 'RARM_JOINT2' has no <{tag} link=\.\.\.>"):
        RigidBodyTree(swing.kinematics, urdf.replace(joint.group(0), cut))
