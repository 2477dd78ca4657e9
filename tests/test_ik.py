"""QP-based IK: golden known solutions, hard joint limits, key poses, racket IK."""

from __future__ import annotations

import math

import numpy as np
import pytest
from configs import conf
from omegaconf import OmegaConf

from swingopt.pipeline.errors import SolverError
from swingopt.robots.assembly import SWEET_SPOT_FRAME
from swingopt.robots.ik import FrameTarget, solve_ik
from swingopt.robots.racket_ik import solve_racket_ik
from swingopt.stages.keypose.config import KeyposeConf
from swingopt.stages.keypose.stage import fit_root, sole_residuals, solve_key_poses


def _kp_conf(**changes) -> KeyposeConf:
    """The composed keypose group (conf/keypose/table1.yaml) with ``changes`` merged in."""
    base = OmegaConf.merge(OmegaConf.structured(conf().keypose), changes)
    return OmegaConf.to_object(base)


@pytest.fixture(scope="module")
def key_poses(swing_model):
    return solve_key_poses(_kp_conf(), swing_model)


def test_golden_known_solution_is_recovered(swing_model):
    """Targets generated from a known configuration; IK from a perturbed start reaches them exactly."""
    km = swing_model.kinematics
    rng = np.random.default_rng(7)
    half_range = (km.limits.upper - km.limits.lower) / 2
    mid = 0.5 * (km.limits.lower + km.limits.upper)
    q_true = np.r_[0.0, 0.0, 0.9, 0.0, 0.0, 0.2, mid + 0.2 * rng.uniform(-1, 1, km.n_joints) * half_range]
    poses = km.link_poses(q_true)
    targets = [FrameTarget(f, position=poses[f][0, :3, 3].numpy(), rotation=poses[f][0, :3, :3].numpy())
               for f in ("LLEG_END_COORDS", "RLEG_END_COORDS", SWEET_SPOT_FRAME)]
    start = q_true + np.r_[np.full(6, 0.02), rng.normal(0, 0.05, km.n_joints)]
    start[6:] = np.clip(start[6:], km.limits.lower, km.limits.upper)
    res = solve_ik(km, start, targets, tolerance=1e-12)
    assert res.converged
    assert res.max_position_residual < 1e-10 and res.max_rotation_residual < 1e-10
    assert res.limit_violation_rad == 0.0


def test_key_poses_have_flat_fixed_soles_and_hold_limits(swing_model, key_poses):
    table, soles, solved = key_poses
    km = swing_model.kinematics
    assert [s.name for s in solved] == ["initial", "hitting", "final"]
    for s in solved:
        assert max(s.residuals["left_sole_position_m"], s.residuals["right_sole_position_m"]) <= 1e-6
        assert max(s.residuals["left_sole_rotation_rad"], s.residuals["right_sole_rotation_rad"]) <= 1e-6
        assert np.all(s.q[6:] >= km.limits.lower) and np.all(s.q[6:] <= km.limits.upper)
        # soles on z = 0 and flat: check the sole frames directly
        for side in ("left", "right"):
            t = km.frame_pose(s.q, soles[side].frame)[0].numpy()
            assert abs(t[2, 3]) < 1e-9 and t[2, 2] > 1 - 1e-12


def test_held_joints_keep_table_values_and_unconstrained_joints_do_not_move(swing_model, key_poses):
    table, _, solved = key_poses
    km = swing_model.kinematics
    for k, s in enumerate(solved):
        dev = s.q[6:] - table.q[k, 6:]
        assert np.all(np.abs(dev[table.held]) == 0.0)
        # torso and right arm are not coupled to the soles: least squares leaves them at Table I
        for name in swing_model.desc.groups["torso"] + swing_model.desc.groups["right_arm"]:
            assert abs(dev[km.joint_names.index(name)]) < 1e-7  # QP interior-point tolerance


def test_literal_table_final_pose_does_not_fit_the_feet(swing_model, key_poses):
    """Table I read literally tilts a sole in the final pose: this is what the stage fixes."""
    _, soles, solved = key_poses
    final = solved[2]
    worst_rot = max(final.table_residuals["left_sole_rotation_rad"], final.table_residuals["right_sole_rotation_rad"])
    assert worst_rot > math.radians(5)
    # ... while the deviation needed to fix it is moderate and confined to the legs
    legs = [swing_model.kinematics.joint_names.index(n) for n in swing_model.desc.groups["left_leg"] + swing_model.desc.groups["right_leg"]]
    dev = np.abs(final.q[6:] - final.table_q[6:])
    assert np.degrees(dev.max()) < 15 and set(np.flatnonzero(dev > 1e-6)) <= set(legs)


def test_solution_is_a_kkt_point_of_the_weighted_least_squares(swing_model, key_poses):
    """Perturbing the solution along the constraint manifold does not decrease the objective."""
    table, soles, solved = key_poses
    km = swing_model.kinematics
    s = solved[2]
    from swingopt.robots.ik import task_residuals
    from swingopt.robots.racket_ik import sole_targets

    free = [i for i, n in enumerate(km.dof_names) if i < 6 or not table.held[i - 6]]
    _, jac, _ = task_residuals(km, s.q, sole_targets([soles["left"], soles["right"]]))
    a = jac[:, free]
    grad = (table.weights * (s.q - table.q[2]))[free]
    # the gradient lies in the row space of the constraint Jacobian: grad + A^T lambda = 0
    lam, *_ = np.linalg.lstsq(a.T, -grad, rcond=None)
    assert np.linalg.norm(grad + a.T @ lam) < 1e-8 * max(1.0, np.linalg.norm(grad))


def test_configured_feet_are_used(swing_model):
    kp = _kp_conf(feet={"from_initial_pose": False, "left": {"xyz": [0.0, 0.22, 0.0], "yaw_deg": 20.0},
                        "right": {"xyz": [0.05, -0.22, 0.0], "yaw_deg": -5.0}})
    _, soles, solved = solve_key_poses(kp, swing_model)
    assert soles["left"].yaw == pytest.approx(math.radians(20.0))
    t = swing_model.kinematics.frame_pose(solved[1].q, "RLEG_END_COORDS")[0].numpy()
    assert np.allclose(t[:3, 3], [0.05, -0.22, 0.0], atol=1e-9)


def test_racket_ik_arm_only_moves_only_the_arm(swing_model, key_poses):
    _, _, solved = key_poses
    km = swing_model.kinematics
    q_h = solved[1].q
    pose = km.frame_pose(q_h, SWEET_SPOT_FRAME)[0].numpy()
    target = pose[:3, 3] + np.array([0.0, 0.0, -0.05])
    res = solve_racket_ik(swing_model, q_h, target, normal=pose[:3, 2], arm_only=True)
    assert res.converged and res.max_position_residual < 1e-9 and res.max_rotation_residual < 1e-9
    arm = {km.index(n) for n in swing_model.desc.racket_arm}
    moved = {i for i in range(km.n_dof) if abs(res.q[i] - q_h[i]) > 0}
    assert moved and moved <= arm
    assert res.limit_violation_rad == 0.0


def test_racket_ik_whole_body_keeps_the_soles(swing_model, key_poses):
    _, soles, solved = key_poses
    km = swing_model.kinematics
    q_h = solved[1].q
    pose = km.frame_pose(q_h, SWEET_SPOT_FRAME)[0].numpy()
    res = solve_racket_ik(swing_model, q_h, pose[:3, 3] + [0.08, 0.0, -0.1], normal=pose[:3, 2], soles=list(soles.values()), arm_only=False)
    assert res.converged
    r = sole_residuals(swing_model, res.q, soles)
    assert max(r.values()) < 1e-9
    assert np.linalg.norm(km.frame_pose(res.q, SWEET_SPOT_FRAME)[0, :3, 3].numpy() - (pose[:3, 3] + [0.08, 0.0, -0.1])) < 1e-9


def test_unreachable_target_never_violates_limits(swing_model, key_poses):
    """A target 3 m away cannot be met: the IK fails loudly instead of clamping or breaking limits."""
    _, _, solved = key_poses
    q_h = solved[1].q
    try:
        res = solve_racket_ik(swing_model, q_h, np.array([3.0, 0.0, 1.0]), arm_only=True, max_iterations=30)
    except SolverError as exc:
        assert "CLARABEL" in str(exc)
    else:
        assert not res.converged and res.limit_violation_rad == 0.0


def test_fit_root_is_least_squares_optimal(swing_model, key_poses):
    table, soles, _ = key_poses
    q = fit_root(swing_model, table.q[2], soles)
    base = sum(v**2 for k, v in sole_residuals(swing_model, q, soles).items())
    for k in range(6):
        for d in (1e-4, -1e-4):
            qp = q.copy()
            qp[k] += d
            assert sum(v**2 for v in sole_residuals(swing_model, qp, soles).values()) >= base - 1e-12
