"""Floating-base kinematics: Jacobians against finite differences, rotations, COM."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from swingopt.robots.assembly import SWEET_SPOT_FRAME
from swingopt.robots.rotations import matrix_to_rpy, rotation_log, rpy_rate_basis, rpy_to_matrix

FRAMES = [SWEET_SPOT_FRAME, "LLEG_END_COORDS", "RLEG_END_COORDS"]


def _random_q(km, seed):
    rng = np.random.default_rng(seed)
    return np.r_[rng.normal(0, 0.3, 3), rng.uniform(-0.6, 0.6, 3), rng.uniform(km.limits.lower, km.limits.upper)]


@pytest.mark.parametrize("frame", FRAMES)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_jacobian_matches_central_differences(swing_model, frame, seed):
    km = swing_model.kinematics
    q = _random_q(km, seed)
    jac = km.jacobian(q, frame)[0].numpy()
    h = 1e-6
    fd = np.zeros_like(jac)
    for i in range(km.n_dof):
        dq = np.zeros(km.n_dof)
        dq[i] = h
        tp = km.frame_pose(q + dq, frame)[0].numpy()
        tm = km.frame_pose(q - dq, frame)[0].numpy()
        fd[:3, i] = (tp[:3, 3] - tm[:3, 3]) / (2 * h)
        # angular velocity: log(R+ R-^T) / (2h), in world axes
        fd[3:, i] = rotation_log(torch.tensor(tp[:3, :3] @ tm[:3, :3].T)).numpy() / (2 * h)
    assert np.max(np.abs(jac - fd)) < 1e-6
    # the sweet-spot Jacobian is not trivially zero / identity: the arm columns matter
    if frame == SWEET_SPOT_FRAME:
        arm = [km.index(f"RARM_JOINT{k}") for k in range(8)]
        assert np.linalg.norm(jac[:3, arm]) > 0.5


def test_jacobian_is_differentiable_and_batched(swing_model):
    km = swing_model.kinematics
    q = torch.tensor(np.stack([_random_q(km, s) for s in range(4)]), requires_grad=True)
    jac = km.jacobian(q, SWEET_SPOT_FRAME)
    assert jac.shape == (4, 6, km.n_dof)
    jac[:, :3].sum().backward()
    assert torch.isfinite(q.grad).all() and q.grad.abs().sum() > 0
    single = km.jacobian(q[2].detach(), SWEET_SPOT_FRAME)[0]
    assert torch.allclose(single, jac[2].detach(), atol=1e-14)


def test_rpy_roundtrip_and_rate_basis():
    rng = np.random.default_rng(3)
    rpy = torch.tensor(rng.uniform(-1.2, 1.2, (20, 3)))
    assert torch.allclose(matrix_to_rpy(rpy_to_matrix(rpy)), rpy, atol=1e-12)
    # omega = E(rpy) rpy_dot, checked by differentiating R(rpy(t))
    h = 1e-6
    for k in range(5):
        rate = torch.tensor(rng.normal(size=3))
        rp, rm = rpy_to_matrix(rpy[k] + h * rate), rpy_to_matrix(rpy[k] - h * rate)
        omega_fd = rotation_log(rp @ rm.T) / (2 * h)
        assert torch.allclose(rpy_rate_basis(rpy[k]) @ rate, omega_fd, atol=1e-8)


def test_rotation_log_closed_form():
    axis = torch.tensor([0.3, -0.4, 0.866])
    axis = axis / axis.norm()
    for angle in (1e-9, 0.1, 1.0, 3.0):
        k = torch.tensor([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]], dtype=torch.float64)
        r = torch.eye(3, dtype=torch.float64) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k
        assert torch.allclose(rotation_log(r), angle * axis.double(), atol=1e-9)


def test_center_of_mass_is_mass_weighted_mean(swing_model):
    km = swing_model.kinematics
    q = _random_q(km, 5)
    poses = km.link_poses(q)
    total = sum(li.mass * (poses[n][0, :3, :3].numpy() @ li.com + poses[n][0, :3, 3].numpy()) for n, li in km.inertias.items())
    assert np.allclose(km.center_of_mass(q)[0].numpy(), total / km.total_mass, atol=1e-12)


def test_wrong_q_size_and_unknown_frame_raise(swing_model):
    from swingopt.pipeline.errors import RobotModelError

    km = swing_model.kinematics
    with pytest.raises(ValueError, match="39 entries"):
        km.link_poses(np.zeros(12))
    with pytest.raises(RobotModelError, match="unknown frame 'NOPE'"):
        km.jacobian(np.zeros(km.n_dof), "NOPE")
