"""Tests for swingopt.robots.contact (ground / foot wrenches, margins, joint torques), against independent references.

References: the static closed forms f = (0, 0, M g) and tau = dV/dq - J^T w (potential
energy and sole-frame Jacobian by finite differences), PyBullet's floating-base inverse
dynamics, numerical integration (scipy) for the torsion radius, and central finite
differences of the whole constraint chain.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet
import pytest
import torch
from scipy import integrate
from scipy.spatial.transform import Rotation
from test_dynamics import _BulletZmp, _random_states

from swingopt.robots.contact import (
    foot_split,
    foot_wrenches,
    friction_margin,
    ground_wrench,
    joint_torques,
    smooth_clamp01,
    sole_torsion_radius,
    torque_margin,
    yaw_margin,
)
from swingopt.robots.dynamics import STANDARD_GRAVITY, center_of_mass
from swingopt.robots.rotations import rotation_log
from swingopt.robots.support import SolePose

DT = torch.float64
G = STANDARD_GRAVITY
MU = 0.5
SIDES = ("left", "right")
LEG_JOINTS = {side: [f"{p}LEG_JOINT{k}" for k in range(6)] for side, p in (("left", "L"), ("right", "R"))}


def _frame_index(tree, frame: str) -> int:
    return tree.link_names.index(frame)


def _upper_body_q(model, t: torch.Tensor, seed: int) -> torch.Tensor:
    """Root and upper-body joints (T, n_dof) along smooth sinusoids; legs at a bent-knee guess."""
    g = torch.Generator().manual_seed(seed)
    lo, hi = (torch.as_tensor(x, dtype=DT) for x in (model.limits.lower, model.limits.upper))
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    q = torch.zeros(t.shape[0], model.n_dof, dtype=DT)
    amp = torch.minimum(0.3 * torch.ones_like(half), 0.5 * half) * torch.rand(model.n_joints, generator=g, dtype=DT)
    w = 2.0 + 4.0 * torch.rand(model.n_joints, generator=g, dtype=DT)
    phi = 6.28 * torch.rand(model.n_joints, generator=g, dtype=DT)
    q[:, 6:] = mid + amp * torch.sin(w * t.unsqueeze(-1) + phi)
    root_amp = torch.tensor([0.02, 0.03, 0.01, 0.03, 0.04, 0.05], dtype=DT)
    root_w = torch.tensor([3.0, 2.0, 4.0, 3.5, 2.5, 3.0], dtype=DT)
    q[:, :6] = root_amp * torch.sin(root_w * t.unsqueeze(-1) + torch.arange(6, dtype=DT))
    q[:, 2] += 0.95
    for side in SIDES:
        idx = [model.index(n) for n in LEG_JOINTS[side]]
        q[:, idx] = torch.tensor([0.0, 0.0, -0.4, 0.8, -0.4, 0.0], dtype=DT)
    return q


def _solve_legs(tree, q: torch.Tensor, soles: dict[str, SolePose], iterations: int = 12) -> torch.Tensor:
    """Batched Newton IK of both legs: the sole frames at the (flat) sole poses, the rest of q kept."""
    model = tree.model
    idx = [model.index(n) for side in SIDES for n in LEG_JOINTS[side]]
    frames = [_frame_index(tree, soles[s].frame) for s in SIDES]
    targets_p = torch.stack([torch.as_tensor(soles[s].position, dtype=DT) for s in SIDES])
    targets_r = torch.stack([torch.as_tensor(soles[s].rotation, dtype=DT) for s in SIDES])

    def residual(qq: torch.Tensor) -> torch.Tensor:
        rot, pos = tree.link_poses(qq)
        dp = pos[:, frames] - targets_p
        dr = rotation_log(rot[:, frames] @ targets_r.transpose(-1, -2))
        return torch.cat([dp, dr], -1).reshape(qq.shape[0], 12)

    q = q.clone()
    h = 1e-6
    for _ in range(iterations):
        r = residual(q)
        shifted = q.unsqueeze(1).repeat(1, 24, 1)  # (T, 24, n_dof): +-h on each leg joint
        for k, j in enumerate(idx):
            shifted[:, 2 * k, j] += h
            shifted[:, 2 * k + 1, j] -= h
        rs = residual(shifted.reshape(-1, model.n_dof)).reshape(q.shape[0], 12, 2, 12)
        jac = ((rs[:, :, 0] - rs[:, :, 1]) / (2 * h)).transpose(1, 2)  # (T, 12 residuals, 12 joints)
        q[:, idx] -= torch.linalg.solve(jac, r)
    assert float(residual(q).abs().max()) < 1e-12
    return q


@pytest.fixture(scope="module")
def soles(swing, tree):
    """Flat sole poses under a bent-knee standing pose (as stages.keypose.foot_poses does)."""
    model = swing.kinematics
    q = torch.zeros(1, model.n_dof, dtype=DT)
    q[0, 2] = 0.95
    for side in SIDES:
        q[0, [model.index(n) for n in LEG_JOINTS[side]]] = torch.tensor([0.0, 0.0, -0.4, 0.8, -0.4, 0.0], dtype=DT)
    rot, pos = tree.link_poses(q)
    out = {}
    for side in SIDES:
        frame = swing.desc.soles[side].frame
        i = _frame_index(tree, frame)
        p = pos[0, i].numpy().copy()
        out[side] = SolePose(side, frame, np.array([p[0], p[1], 0.0]), math.atan2(float(rot[0, i, 1, 0]), float(rot[0, i, 0, 0])))
    return out


@pytest.fixture(scope="module")
def swing_motion(tree, soles):
    """A swing-like motion: smooth root / upper body, legs by IK so the soles stay on ``soles``.

    qd, qdd by five-point central differences of the IK solution (h = 1 ms); sample 0 is
    a static pose (qd = qdd = 0 exactly).
    """
    t = torch.linspace(0.0, 1.3, 27, dtype=DT)
    h = 1e-3
    shifts = torch.tensor([-2.0, -1.0, 0.0, 1.0, 2.0], dtype=DT) * h
    tt = (t.unsqueeze(0) + shifts.unsqueeze(1)).reshape(-1)
    q_all = _solve_legs(tree, _upper_body_q(tree.model, tt, seed=11), soles).reshape(5, t.shape[0], -1)
    q = q_all[2]
    qd = (q_all[0] - 8 * q_all[1] + 8 * q_all[3] - q_all[4]) / (12 * h)
    qdd = (-q_all[0] + 16 * q_all[1] - 30 * q_all[2] + 16 * q_all[3] - q_all[4]) / (12 * h * h)
    qd[0] = 0.0
    qdd[0] = 0.0
    return q, qd, qdd


def _frames(soles) -> dict[str, str]:
    return {s: p.frame for s, p in soles.items()}


def _centers(soles) -> dict[str, np.ndarray]:
    return {s: p.position for s, p in soles.items()}


# ---------------------------------------------------------------------- 1. static standing pose
def test_static_standing_wrench_and_split(swing, tree, soles, swing_motion):
    q = swing_motion[0][:1]  # the static sample
    zero = torch.zeros_like(q)
    mg = tree.total_mass * G
    f, n = ground_wrench(tree, q, zero, zero)
    assert float((f - torch.tensor([0.0, 0.0, mg], dtype=DT)).abs().max()) < 1e-9
    # n = c_M x (0, 0, M g): independent COM from pytorch-kinematics (float32 joint origins, ~1e-8 m)
    com = swing.kinematics.center_of_mass(q)
    n_ref = torch.stack([com[:, 1] * mg, -com[:, 0] * mg, torch.zeros_like(com[:, 0])], -1)
    assert float((n - n_ref).abs().max()) < 1e-4
    assert float(friction_margin(f, MU, eps=0.0)[0]) == pytest.approx(MU * mg, abs=1e-9)
    assert float(friction_margin(f, MU)[0]) == pytest.approx(MU * mg - 1e-3, abs=1e-9)  # conservative by eps

    feet = foot_wrenches(tree, q, zero, zero, soles)
    f_sum = feet["left"][0] + feet["right"][0]
    n_sum = sum(feet[s][1] + torch.linalg.cross(torch.as_tensor(soles[s].position, dtype=DT).expand_as(f), feet[s][0], dim=-1)
                for s in SIDES)
    assert float((f_sum - f).abs().max()) < 1e-9
    assert float((n_sum - n).abs().max()) < 1e-9
    # the static ZMP is the COM; well inside the segment the smooth clamp is the identity (to e^-k s / k)
    l_xy, r_xy = soles["left"].position[:2], soles["right"].position[:2]
    s_ref = float(np.dot(com[0, :2].numpy() - r_xy, l_xy - r_xy) / np.dot(l_xy - r_xy, l_xy - r_xy))
    assert 0.2 < s_ref < 0.8
    share = feet["left"][0][0, 2] / mg
    assert float(share) == pytest.approx(s_ref, abs=1e-6)
    assert float(feet["right"][0][0, 2] / mg) == pytest.approx(1.0 - s_ref, abs=1e-6)
    # per-foot friction margins add up (each foot has f_xy = 0)
    fm = sum(friction_margin(feet[s][0], MU, eps=0.0) for s in SIDES)
    assert float(fm[0]) == pytest.approx(MU * mg, abs=1e-9)
    # statics has no yaw moment about any vertical axis
    for s in SIDES:
        assert abs(float(feet[s][1][0, 2])) < 1e-9
    # flat feet carry the tilting moment with their vertical forces: each ankle's roll / pitch moment is only
    # its share of m g times the COM's perpendicular offset from the segment between the sole centres (closed form)
    d = l_xy - r_xy
    foot_pt = r_xy + s_ref * d
    perp = float(np.linalg.norm(com[0, :2].numpy() - foot_pt))
    for s, share in (("left", s_ref), ("right", 1.0 - s_ref)):
        moment_xy = float(feet[s][1][0, :2].norm())
        assert moment_xy == pytest.approx(share * mg * perp, rel=1e-4, abs=1e-6), (s, moment_xy, share * mg * perp)
        # never more than a copy of the total wrench with the CoP at the ZMP would put on the ankle
        c_xy = (l_xy if s == "left" else r_xy)
        assert moment_xy <= share * mg * float(np.linalg.norm(com[0, :2].numpy() - c_xy)) + 1e-9


def test_foot_split_and_smooth_clamp():
    left, right = torch.tensor([0.1, 0.2], dtype=DT), torch.tensor([-0.1, -0.2], dtype=DT)
    d = left - right
    s = torch.tensor([-3.0, -0.5, 0.0, 0.25, 0.5, 0.75, 1.0, 1.5, 4.0], dtype=DT)
    normal = torch.tensor([-d[1], d[0]], dtype=DT)
    p = right + s.unsqueeze(-1) * d + 0.37 * normal  # off the segment: only the projection counts
    a = foot_split(p, left, right)
    assert bool(((a >= 0) & (a <= 1)).all())  # (0, 1) mathematically; 1 - 1e-67 rounds to 1
    assert float(a[4]) == pytest.approx(0.5, abs=1e-15)
    k = 50.0
    assert float(a[2]) == pytest.approx(math.log(2) / k, rel=1e-6)  # largest deviation, at the ends
    assert float(a[6]) == pytest.approx(1 - math.log(2) / k, rel=1e-6)
    assert float((a[[3, 5]] - s[[3, 5]]).abs().max()) < 1e-5
    assert float(a[0]) < 1e-60 and float(1 - a[-1]) < 1e-60
    # symmetric: swapping the feet gives exactly the complement
    assert float((foot_split(p, right, left) - (1 - a)).abs().max()) < 1e-15
    # monotone and smooth: derivative finite, in [0, 1], positive inside the segment
    x = torch.linspace(-1.0, 2.0, 301, dtype=DT, requires_grad=True)
    c = smooth_clamp01(x)
    (grad,) = torch.autograd.grad(c.sum(), x)
    assert bool(torch.isfinite(grad).all()) and bool((grad >= 0).all()) and float(grad.max()) <= 1.0 + 1e-12
    assert bool((grad[(x > -0.2) & (x < 1.2)] > 0).all())
    assert bool((c[1:] >= c[:-1]).all())


def test_sole_torsion_radius(swing):
    for side in SIDES:
        spec = swing.desc.soles[side]
        (x0, x1), (y0, y1) = spec.x_range, spec.y_range
        for center in (None, (0.0, 0.0), (0.2, -0.1)):  # centre of the rectangle, sole frame origin, outside
            cx, cy = ((x0 + x1) / 2, (y0 + y1) / 2) if center is None else center
            ref = integrate.dblquad(lambda y, x, cx=cx, cy=cy: math.hypot(x - cx, y - cy), x0, x1, y0, y1, epsabs=1e-13, epsrel=1e-12)[0]
            ref /= (x1 - x0) * (y1 - y0)
            assert sole_torsion_radius(spec.x_range, spec.y_range, center) == pytest.approx(ref, rel=1e-10)
    assert sole_torsion_radius((-1, 1), (-1, 1)) == pytest.approx((math.sqrt(2) + math.log(1 + math.sqrt(2))) / 3, rel=1e-14)


# ---------------------------------------------------------------------- 2. PyBullet
class _BulletTorques(_BulletZmp):
    """PyBullet's floating-base inverse dynamics, joint torques in model joint order (see _BulletZmp)."""

    def torques(self, q, qd, qdd) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint torques (n_joints,) [N m] and the base wrench: force (3,), moment about the origin (3,), world."""
        rot0, omega, omega_dot = self._root(q, qd, qdd)
        r = rot0 @ self.base_com
        v_base = qd[:3] + np.cross(omega, r)
        a_base = qdd[:3] + np.cross(omega_dot, r) + np.cross(omega, np.cross(omega, r))
        rf = rot0 @ self.base_inertial_rot
        pybullet.setGravity(*(rf.T @ np.array([0.0, 0.0, -G])), physicsClientId=self.cid)
        pos = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0] + [q[k] for _, k in self.movable]
        vel = list(rf.T @ omega) + list(rf.T @ v_base) + [qd[k] for _, k in self.movable]
        acc = list(rf.T @ omega_dot) + list(rf.T @ a_base) + [qdd[k] for _, k in self.movable]
        tau = np.array(pybullet.calculateInverseDynamics(self.body, pos, vel, acc, flags=0, physicsClientId=self.cid))
        out = np.zeros(self.model.n_joints)
        for m, (_, k) in enumerate(self.movable):
            out[k - 6] = tau[6 + m]
        f = rf @ tau[:3]
        return out, f, rf @ tau[3:6] + np.cross(q[:3] + r, f)


def _upper_body(swing, tree, soles) -> list[int]:
    names = [n for g in ("torso", "head", "left_arm", "right_arm") for n in swing.desc.groups[g]]
    idx = [swing.kinematics.index(n) - 6 for n in names]
    # their subtrees hold no foot: no sole frame has the joint's link among its ancestors
    for s in SIDES:
        i = _frame_index(tree, soles[s].frame)
        chain = set()
        while i >= 0:
            if tree.dof[i] >= 0:
                chain.add(tree.dof[i] - 6)
            i = tree.parent[i]
        assert not chain & set(idx)
        assert {swing.kinematics.index(n) - 6 for n in LEG_JOINTS[s]} <= chain
    return idx


def test_upper_body_torques_match_pybullet(swing, tree, soles, tmp_path):
    q, qd, qdd = _random_states(swing.kinematics.n_dof, 5, seed=21)
    q[0, 3:6] = 0.0
    upper = _upper_body(swing, tree, soles)
    feet = foot_wrenches(tree, q, qd, qdd, soles)
    tau = joint_torques(tree, q, qd, qdd, feet, _frames(soles), centers=_centers(soles))
    none = {s: (torch.zeros(q.shape[0], 3, dtype=DT), torch.zeros(q.shape[0], 3, dtype=DT)) for s in SIDES}
    tau_free, residual_free = joint_torques(tree, q, qd, qdd, none, _frames(soles), return_root_residual=True)
    bullet = _BulletTorques(swing, tmp_path)
    try:
        ref = [bullet.torques(q[k].numpy(), qd[k].numpy(), qdd[k].numpy()) for k in range(q.shape[0])]
    finally:
        bullet.close()
    tau_ref = torch.from_numpy(np.stack([r[0] for r in ref]))
    base_ref = torch.from_numpy(np.stack([np.r_[r[1], r[2]] for r in ref]))
    worst_upper = float((tau[:, upper] - tau_ref[:, upper]).abs().max())
    worst_free = float((tau_free - tau_ref).abs().max())
    worst_base = float((residual_free - base_ref).abs().max() / base_ref.abs().max())
    assert worst_upper < 1e-6, worst_upper
    # with no foot loads every joint (legs included) and the root wrench match PyBullet
    assert worst_free < 1e-6, worst_free
    assert worst_base < 1e-9, worst_base
    # the states are dynamic and the torques large: the comparison is not trivially small
    assert float(tau_ref[:, upper].abs().max()) > 50.0
    # legs do feel the feet: their torques differ from PyBullet's (which loads the base instead)
    legs = [swing.kinematics.index(n) - 6 for s in SIDES for n in LEG_JOINTS[s]]
    assert float((tau[:, legs] - tau_ref[:, legs]).abs().max()) > 10.0


# ---------------------------------------------------------------------- 3. static single support
def _static_reference(tree, q: torch.Tensor, frame: str, force: np.ndarray, moment: np.ndarray) -> np.ndarray:
    """Generalized static forces dV/dq - J^T w (n_dof,) at q (1, n_dof), by finite differences.

    V = M g z_COM; J^T w = f . d(p_frame)/dq + n . d(phi_frame)/dq with the frame's
    rotation increments from log(R(q + h e_j) R(q - h e_j)^T) (Richardson-extrapolated).
    Joint rows are the joint torques; root rows vanish at equilibrium.
    """
    n_dof = q.shape[1]
    fi = _frame_index(tree, frame)
    h = 1e-3
    steps = torch.tensor([-2.0, -1.0, 1.0, 2.0], dtype=DT) * h
    qs = q.repeat(4 * n_dof, 1).reshape(n_dof, 4, n_dof)
    for j in range(n_dof):
        qs[j, :, j] += steps
    qs = qs.reshape(-1, n_dof)
    v = (tree.total_mass * G * center_of_mass(tree, qs)[:, 2]).reshape(n_dof, 4).numpy()
    rot, pos = tree.link_poses(qs)
    p = pos[:, fi].reshape(n_dof, 4, 3).numpy()
    r = rot[:, fi].reshape(n_dof, 4, 3, 3).numpy()

    def d1(x):  # five-point first derivative over the step axis
        return (x[:, 0] - 8 * x[:, 1] + 8 * x[:, 2] - x[:, 3]) / (12 * h)

    def log_rate(plus, minus, step):
        rel = np.einsum("jab,jcb->jac", r[:, plus], r[:, minus])
        return Rotation.from_matrix(rel).as_rotvec() / (2 * step)

    dphi = (4 * log_rate(2, 1, h) - log_rate(3, 0, 2 * h)) / 3  # (n_dof, 3)
    jtw = d1(p) @ force + dphi @ moment
    return d1(v) - jtw


@pytest.mark.parametrize("side", SIDES)
def test_static_single_support_torques(swing, tree, soles, swing_motion, side):
    q = swing_motion[0][:1]  # static, feet on the soles
    zero = torch.zeros_like(q)
    feet = foot_wrenches(tree, q, zero, zero, soles, ratio=1.0 if side == "left" else 0.0)
    other = "right" if side == "left" else "left"
    assert float(feet[other][0].abs().max()) == 0.0
    tau, residual = joint_torques(tree, q, zero, zero, feet, _frames(soles), return_root_residual=True)
    f, n = (x[0].numpy() for x in feet[side])
    ref = _static_reference(tree, q, soles[side].frame, f, n)
    worst = float(np.abs(tau[0].numpy() - ref[6:]).max())
    assert worst < 1e-6, worst
    assert float(np.abs(ref[:6]).max()) < 1e-6  # the reference is itself in equilibrium
    assert float(residual.abs().max()) < 1e-9
    # the loaded leg carries the weight: large torques, unlike the gravity-only other leg
    legs = {s: [swing.kinematics.index(nm) - 6 for nm in LEG_JOINTS[s]] for s in SIDES}
    assert float(tau[0, legs[side]].abs().max()) > 5 * float(tau[0, legs[other]].abs().max())


# ---------------------------------------------------------------------- 4. root residual
def test_root_residual_vanishes(swing, tree, soles, swing_motion):
    q, qd, qdd = _random_states(swing.kinematics.n_dof, 6, seed=41)
    feet = foot_wrenches(tree, q, qd, qdd, soles)
    tau, residual = joint_torques(tree, q, qd, qdd, feet, _frames(soles), centers=_centers(soles), return_root_residual=True)
    f, n = ground_wrench(tree, q, qd, qdd)
    assert float(f.abs().max()) > 1e3  # dynamic, large wrenches
    assert float(residual.abs().max()) < 1e-8, float(residual.abs().max())
    # centers given as SolePoses are the same thing
    _, res2 = joint_torques(tree, q, qd, qdd, feet, _frames(soles), centers=soles, return_root_residual=True)
    assert float(res2.abs().max()) < 1e-8
    # leaving the right foot out leaves exactly its wrench (about the origin) at the root
    _, res_l = joint_torques(tree, q, qd, qdd, {"left": feet["left"]}, _frames(soles), centers=_centers(soles), return_root_residual=True)
    c_r = torch.as_tensor(soles["right"].position, dtype=DT).expand_as(f)
    f_r, n_r = feet["right"]
    expected = torch.cat([f_r, n_r + torch.linalg.cross(c_r, f_r, dim=-1)], -1)
    assert float((res_l - expected).abs().max()) < 1e-8
    assert float(expected.abs().max()) > 100.0
    # swing-like motion with the feet on the soles: the default centres (sole frames at q) work too
    qs, qds, qdds = swing_motion
    feet_s = foot_wrenches(tree, qs, qds, qdds, soles)
    _, res_s = joint_torques(tree, qs, qds, qdds, feet_s, _frames(soles), return_root_residual=True)
    assert float(res_s.abs().max()) < 1e-8, float(res_s.abs().max())
    # a shared forward pass gives the same figures
    lm = tree.link_motion(qs, qds, qdds)
    feet_m = foot_wrenches(tree, qs, qds, qdds, soles, motion=lm)
    tau_m = joint_torques(tree, qs, qds, qdds, feet_m, _frames(soles), motion=lm)
    tau_s = joint_torques(tree, qs, qds, qdds, feet_s, _frames(soles))
    assert float((tau_m - tau_s).abs().max()) == 0.0


# ---------------------------------------------------------------------- 5. gradients
def _chain(tree, soles, rho, effort, q, qd, qdd) -> torch.Tensor:
    """All margins per sample (T, 2 + 2 + n_joints) through the whole chain (one shared forward pass)."""
    lm = tree.link_motion(q, qd, qdd)
    feet = foot_wrenches(tree, q, qd, qdd, soles, motion=lm)
    tau = joint_torques(tree, q, qd, qdd, feet, _frames(soles), centers=_centers(soles), motion=lm)
    fr = [friction_margin(feet[s][0], MU) for s in SIDES]
    ya = [yaw_margin(feet[s][0], feet[s][1], MU, rho) for s in SIDES]
    return torch.cat([torch.stack(fr + ya, -1), torque_margin(tau, effort, 0.8)], -1)


def test_gradients_match_finite_differences(swing, tree, soles, swing_motion):
    rho = sole_torsion_radius(swing.desc.soles["left"].x_range, swing.desc.soles["left"].y_range)
    effort = swing.kinematics.limits.effort
    x0 = torch.cat([v[[5, 17]] for v in swing_motion], -1)  # (2, 3 n_dof), two dynamic samples
    n_dof = swing.kinematics.n_dof

    def fn(x: torch.Tensor) -> torch.Tensor:  # (B, 3 n_dof) -> (B, m)
        return _chain(tree, soles, rho, effort, x[:, :n_dof], x[:, n_dof : 2 * n_dof], x[:, 2 * n_dof :])

    jac = torch.autograd.functional.jacobian(lambda x: fn(x.reshape(2, -1)).reshape(-1), x0.reshape(-1), vectorize=True)
    n_in = x0.numel()
    h = 1e-5  # central differences: truncation ~h^2, rounding ~1e-16 / h (rel 2e-9 measured; 2e-8 at h = 1e-6)
    eye = torch.eye(n_in, dtype=DT).reshape(n_in, 2, -1)
    xs = torch.cat([x0 + h * eye, x0 - h * eye]).reshape(-1, 3 * n_dof)  # every column's +-h, one batch
    ys = fn(xs).reshape(2, n_in, -1)
    jac_fd = ((ys[0] - ys[1]) / (2 * h)).T  # (2 m, n_in)
    row_scale = jac_fd.abs().amax(1, keepdim=True)
    rel = float(((jac - jac_fd).abs() / row_scale).max())
    assert rel < 1e-5, rel  # measured ~1e-9
    assert bool(torch.isfinite(jac).all())
    # samples do not couple (block diagonal) and the gradients are not trivially zero
    m = jac.shape[0] // 2
    assert float(jac[:m, n_in // 2 :].abs().max()) == 0.0
    assert float(row_scale.min()) > 1e-3


# ---------------------------------------------------------------------- 6. swing-like motion
def test_swing_motion_margins_finite_and_differentiable(swing, tree, soles, swing_motion):
    rho = sole_torsion_radius(swing.desc.soles["left"].x_range, swing.desc.soles["left"].y_range)
    leaves = [v.clone().requires_grad_(True) for v in swing_motion]
    out = _chain(tree, soles, rho, swing.kinematics.limits.effort, *leaves)
    assert bool(torch.isfinite(out).all())
    out.sum().backward()
    for v in leaves:
        assert bool(torch.isfinite(v.grad).all())
    # the static sample (zero velocity) has exactly zero tangential force and yaw moment: the smooth
    # norms keep the gradient finite there, where |x| or sqrt(x^2) would give NaN
    feet = foot_wrenches(tree, *(v[:1] for v in swing_motion), soles)
    assert float(feet["left"][0][0, :2].abs().max()) == 0.0
    assert abs(float(feet["left"][1][0, 2])) < 1e-12
    x = torch.zeros(1, 3, dtype=DT, requires_grad=True)
    friction_margin(x, MU).sum().backward()
    assert bool(torch.isfinite(x.grad).all())
    y = torch.zeros(1, 3, dtype=DT, requires_grad=True)
    torch.sqrt((y[:, :2] ** 2).sum(-1)).sum().backward()
    assert not bool(torch.isfinite(y.grad).all())  # the unsmoothed norm fails
    # physically plausible: both feet push, and the torques stay well inside the peak efforts
    fz = torch.stack([foot_wrenches(tree, *swing_motion, soles)[s][0][:, 2] for s in SIDES])
    assert bool((fz > 0).all())
    tau = joint_torques(tree, *swing_motion, foot_wrenches(tree, *swing_motion, soles), _frames(soles))
    assert bool((torque_margin(tau, swing.kinematics.limits.effort, 1.0) > 0).all())
