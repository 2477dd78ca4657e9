"""Online modification, Sec. IV-A: the racket-arm chain (FK, Jacobian) and the hitting-pose IK (Eq. 16).

The references are independent of the code under test: :class:`RobotModel` (pytorch-kinematics FK
and its own Jacobian), central finite differences, the general QP-based IK
:func:`solve_racket_ik`, and SciPy's SLSQP for a problem with an active joint limit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.optimize
import yaml

import swingopt.conf
from swingopt.pipeline.errors import RobotModelError
from swingopt.robots.assembly import SWEET_SPOT_FRAME
from swingopt.robots.racket_ik import solve_racket_ik
from swingopt.stages.online import arm_kernel
from swingopt.stages.online.arm_chain import ArmChain
from swingopt.stages.online.hit_pose import HIT_POSE_STATUSES, HitPoseSolver


def _table1_deg() -> dict[str, list[float]]:
    """Table I key poses [deg] (initial, hitting, final) from the packaged keypose config."""
    return yaml.safe_load((Path(swingopt.conf.__file__).parent / "keypose" / "table1.yaml").read_text())["angles_deg"]


@pytest.fixture(scope="module")
def hit(swing_model):
    """(model, full theta_h (Table I hitting pose, standing root), arm chain, arm indices in q, IK solver)."""
    km = swing_model.kinematics
    q = np.zeros(km.n_dof)
    q[:3] = swing_model.desc.root_initial_xyz
    for name, angles in _table1_deg().items():
        q[km.index(name)] = np.radians(angles[1])
    arm = swing_model.desc.racket_arm
    chain = ArmChain.from_model(km, q, arm, SWEET_SPOT_FRAME)
    idx = np.array([km.index(j) for j in arm])
    solver = HitPoseSolver(chain, km.limits.lower[idx - 6], km.limits.upper[idx - 6])
    return km, q, chain, idx, solver


def _sweet_spot(km, q) -> tuple[np.ndarray, np.ndarray]:
    """Sweet-spot position and face normal (z axis) from RobotModel (the independent FK)."""
    pose = km.frame_pose(q, SWEET_SPOT_FRAME)[0].numpy()
    return pose[:3, 3], pose[:3, 2]


def _rotation_vector(r: np.ndarray) -> np.ndarray:
    """log(R) as a rotation vector (small angles)."""
    w = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]) / 2.0
    s = np.linalg.norm(w)
    return w if s < 1e-12 else w * np.arcsin(min(1.0, s)) / s


# ---------------------------------------------------------------------- arm chain
def test_chain_runs_from_the_arm_base_to_the_sweet_spot(hit):
    km, q, chain, _, _ = hit
    assert chain.joint_names == tuple(f"RARM_JOINT{i}" for i in range(8))
    assert chain.base_frame == "CHEST_LINK2" and chain.end_frame == SWEET_SPOT_FRAME
    base = km.frame_pose(q, "CHEST_LINK2")[0].numpy()
    assert np.array_equal(chain.base_pose, base)
    with pytest.raises(ValueError):
        chain.base_pose[0, 0] = 2.0  # read-only


def test_chain_fk_matches_robot_model_over_random_configurations(hit):
    km, q, _, idx, _ = hit
    rng = np.random.default_rng(7)
    lo, hi = km.limits.lower, km.limits.upper
    worst_p = worst_r = worst_j = 0.0
    for _ in range(25):
        base_q = q.copy()
        base_q[:6] += rng.normal(scale=[0.05, 0.05, 0.02, 0.1, 0.1, 0.3])  # another base pose too
        base_q[6:] = rng.uniform(lo, hi) * 0.8
        chain = ArmChain.from_model(km, base_q, [km.dof_names[i] for i in idx], SWEET_SPOT_FRAME)
        theta = rng.uniform(lo[idx - 6], hi[idx - 6])
        full = chain.full_configuration(km, base_q, theta)
        pose = km.frame_pose(full, SWEET_SPOT_FRAME)[0].numpy()
        jac = km.jacobian(full, SWEET_SPOT_FRAME)[0].numpy()[:, idx]
        kin = chain.forward(theta, with_jacobian=True)
        worst_p = max(worst_p, float(np.abs(kin.position - pose[:3, 3]).max()))
        worst_r = max(worst_r, float(np.abs(kin.rotation - pose[:3, :3]).max()))
        worst_j = max(worst_j, float(np.abs(kin.jacobian - jac).max()))
    assert worst_p < 1e-9 and worst_r < 1e-9
    assert worst_j < 1e-9


def test_rebased_chain_matches_a_chain_built_at_the_new_base(hit):
    km, q, chain, idx, _ = hit
    moved = q.copy()
    moved[:6] += [0.03, -0.02, 0.01, 0.05, -0.04, 0.2]
    moved[6:9] += [0.05, -0.03, 0.1]  # torso joints: CHEST_JOINT0..2
    base = km.frame_pose(moved, chain.base_frame)[0].numpy()
    rebuilt = ArmChain.from_model(km, moved, chain.joint_names, chain.end_frame)
    rebased = chain.rebased(base)
    theta = q[idx] + 0.1
    a, b = rebased.forward(theta, with_jacobian=True), rebuilt.forward(theta, with_jacobian=True)
    assert np.abs(a.position - b.position).max() < 1e-12 and np.abs(a.rotation - b.rotation).max() < 1e-12
    assert np.abs(a.jacobian - b.jacobian).max() < 1e-12
    assert np.abs(chain.forward(theta).position - a.position).max() > 1e-2  # it did move
    with pytest.raises(ValueError, match="rotation"):
        chain.rebased(np.diag([1.0, 1.0, -1.0, 1.0]))


def test_chain_jacobian_matches_central_differences(hit):
    _, _, chain, _, _ = hit
    rng = np.random.default_rng(3)
    eps = 1e-6
    for _ in range(5):
        theta = rng.uniform(-1.0, 1.0, size=8)
        kin = chain.forward(theta, with_jacobian=True)
        fd = np.zeros((6, 8))
        for i in range(8):
            d = np.zeros(8)
            d[i] = eps
            plus, minus = chain.forward(theta + d), chain.forward(theta - d)
            fd[:3, i] = (plus.position - minus.position) / (2 * eps)
            fd[3:, i] = _rotation_vector(plus.rotation @ minus.rotation.T) / (2 * eps)
        assert np.abs(kin.jacobian - fd).max() < 1e-7


def _task(chain, theta, point, normal, tangents):
    """The compiled task residual r (5,), its Jacobian, world axes and [-n]x at theta."""
    return arm_kernel.evaluate(*chain.kernel_arrays(), theta, point, normal, tangents, 2)[:4]


def test_task_jacobian_and_curvature_match_central_differences(hit):
    """The IK's exact Lagrangian Hessian (arm_kernel.curvature: sum_k nu_k d^2 r_k / dtheta^2) against central
    differences of nu^T J(theta), and the task Jacobian (position rows and the t_i . n rows) against differences of r."""
    _, _, chain, _, _ = hit
    rng = np.random.default_rng(11)
    eps = 1e-6
    for _ in range(4):
        theta = rng.uniform(-1.0, 1.0, size=8)
        point = rng.normal(size=3)
        normal = rng.normal(size=3)
        normal /= np.linalg.norm(normal)
        tangents = arm_kernel.orthonormal_pair(normal)
        assert np.abs(tangents @ tangents.T - np.eye(2)).max() < 1e-14 and np.abs(tangents @ normal).max() < 1e-14
        nu = rng.normal(size=5)
        r, jac, axes, minus_skew = _task(chain, theta, point, normal, tangents)
        hess = arm_kernel.curvature(jac, axes, minus_skew, nu, tangents)
        fd_jac, fd_hess = np.zeros((5, 8)), np.zeros((8, 8))
        for i in range(8):
            d = np.zeros(8)
            d[i] = eps
            plus, minus = _task(chain, theta + d, point, normal, tangents), _task(chain, theta - d, point, normal, tangents)
            fd_jac[:, i] = (plus[0] - minus[0]) / (2 * eps)
            fd_hess[:, i] = (nu @ plus[1] - nu @ minus[1]) / (2 * eps)
        assert np.abs(jac - fd_jac).max() < 1e-8
        assert np.abs(hess - hess.T).max() == 0.0 and np.abs(hess - fd_hess).max() < 1e-7, np.abs(hess - fd_hess).max()


def test_kernel_linear_solve_matches_lapack_and_falls_back_to_least_squares():
    """arm_kernel._solve (LU with partial pivoting) against numpy's solve, and its minimum-norm least-squares answer
    for an exactly singular system against np.linalg.lstsq."""
    rng = np.random.default_rng(5)
    for n in (5, 13):
        a, b = rng.normal(size=(n, n)), rng.normal(size=n)
        assert np.abs(arm_kernel._solve(a, b) - np.linalg.solve(a, b)).max() < 1e-10
    a = rng.normal(size=(6, 6))
    a[:, 2] = 0.0  # a zero column: the LU meets an exact zero pivot
    b = rng.normal(size=6)
    x = arm_kernel._solve(a, b)
    assert np.abs(x - np.linalg.lstsq(a, b, rcond=None)[0]).max() < 1e-10 and abs(x[2]) < 1e-15  # no part in the null space


def test_chain_rejects_bad_joint_lists_and_shapes(hit):
    km, q, chain, _, _ = hit
    arm = list(chain.joint_names)
    with pytest.raises(RobotModelError, match="chain order"):
        ArmChain.from_model(km, q, arm[::-1], SWEET_SPOT_FRAME)
    with pytest.raises(RobotModelError, match="not on the path"):
        ArmChain.from_model(km, q, arm + ["LARM_JOINT0"], SWEET_SPOT_FRAME)
    with pytest.raises(RobotModelError, match="not in the chain"):
        ArmChain.from_model(km, q, arm[:4] + arm[5:], SWEET_SPOT_FRAME)  # RARM_JOINT4 left out
    with pytest.raises(RobotModelError, match="unknown"):
        ArmChain.from_model(km, q, ["RARM_JOINT9"], SWEET_SPOT_FRAME)
    with pytest.raises(ValueError, match="duplicates"):
        ArmChain.from_model(km, q, arm + arm[:1], SWEET_SPOT_FRAME)
    with pytest.raises(ValueError, match="configuration"):
        ArmChain.from_model(km, q[:-1], arm, SWEET_SPOT_FRAME)
    with pytest.raises(ValueError, match="theta"):
        chain.forward(np.zeros(7))


# ---------------------------------------------------------------------- IK
TARGET_SHIFTS = [(0.0, 0.0, -0.013), (0.03, 0.0, 0.0), (-0.02, 0.01, 0.02), (0.0, 0.0, -0.1)]


@pytest.mark.parametrize("shift", TARGET_SHIFTS)
def test_ik_meets_the_target_and_matches_the_reference_ik(hit, swing_model, shift):
    km, q, chain, idx, solver = hit
    theta_h = q[idx]
    p0, n0 = _sweet_spot(km, q)
    target = p0 + np.asarray(shift)
    res = solver.solve(theta_h, target, n0)
    assert res.status == "ok" and res.ok
    assert res.position_residual_m < 1e-6 and res.normal_residual_rad < 1e-6
    # the task, checked with RobotModel's FK, not the chain's
    p, n = _sweet_spot(km, chain.full_configuration(km, q, res.theta))
    assert np.linalg.norm(p - target) < 1e-6
    assert np.arccos(np.clip(n @ n0, -1, 1)) < 1e-6
    assert np.array_equal(res.delta_theta, res.theta - theta_h)  # Eq. 16
    assert np.all(res.theta >= km.limits.lower[idx - 6]) and np.all(res.theta <= km.limits.upper[idx - 6])
    ref = solve_racket_ik(swing_model, q, target, n0, max_iterations=200)
    assert ref.converged
    assert abs(res.position_residual_m - ref.max_position_residual) < 1e-6
    assert abs(res.normal_residual_rad - ref.max_rotation_residual) < 1e-6
    # the same optimum (closest to theta_h), not only some solution of the 5 task rows
    assert np.abs(res.theta - ref.q[idx]).max() < 1e-5
    assert np.abs(res.delta_theta).max() > 1e-3


def test_ik_warm_start_converges_in_few_iterations(hit):
    """A 13 mm target step (the paper's -0.2 m/s over dt = 65 ms) from the previous solution."""
    km, q, _, idx, solver = hit
    p0, n0 = _sweet_spot(km, q)
    prev = q[idx]
    for i in range(1, 6):
        res = solver.solve(prev, p0 + np.array([0.0, 0.0, -0.013 * i]), n0, initial_guess=prev)
        assert res.ok and res.iterations <= 3, res
        prev = res.theta
    same = solver.solve(prev, p0 + np.array([0.0, 0.0, -0.013 * 5]), n0, initial_guess=prev)
    assert same.ok and same.iterations == 0 and not same.delta_theta.any() and np.array_equal(same.theta, prev)  # met: theta_h itself


def test_the_first_order_prediction_starts_newton_a_step_closer(hit):
    """predict() moves the last solution along the task's least-norm direction: the sweet spot's miss at the guess is
    second order in the target's step (1.3e-4 m for 13 mm, a quarter of that for half the step), the solve from it
    needs fewer iterations than from the last solution, and both reach the same optimum."""
    km, q, _, idx, solver = hit
    p0, n0 = _sweet_spot(km, q)
    start = p0 + np.array([0.0, 0.0, -0.013])
    first = solver.solve(q[idx], start, n0)
    assert first.ok and first.task_jacobian is not None and first.task_jacobian.shape == (5, 8)
    misses = []
    for step in (0.013, 0.0065):
        to = start + np.array([0.0, 0.0, -step])
        misses.append(np.linalg.norm(solver.chain.forward(solver.predict(first, start, to)).position - to))
    assert misses[0] < 0.02 * 0.013 and 3.0 < misses[0] / misses[1] < 5.0, misses
    target = start + np.array([0.0, 0.0, -0.013])
    guess = solver.predict(first, start, target)
    cold = solver.solve(first.theta, target, n0, initial_guess=first.theta)
    warm = solver.solve(first.theta, target, n0, initial_guess=guess)
    assert cold.ok and warm.ok and warm.iterations < cold.iterations
    assert np.abs(warm.theta - cold.theta).max() < 1e-8


def test_a_solve_beyond_its_iteration_budget_is_not_converged(hit):
    """online.ik_max_iterations: a target that needs more Newton steps than the budget ends not_converged (the plan is
    then kept), inside the limits; the same target with the default budget is met."""
    km, q, chain, idx, solver = hit
    p0, n0 = _sweet_spot(km, q)
    far = p0 + np.array([0.0, 0.0, -0.15])
    tight = HitPoseSolver(chain, km.limits.lower[idx - 6], km.limits.upper[idx - 6], max_iterations=1)
    res = tight.solve(q[idx], far, n0)
    assert res.status == "not_converged" and not res.ok and res.iterations == 1
    assert np.all(res.theta >= km.limits.lower[idx - 6]) and np.all(res.theta <= km.limits.upper[idx - 6])
    assert solver.solve(q[idx], far, n0).ok


def test_out_of_reach_target_is_a_status_not_an_exception(hit):
    km, q, chain, idx, solver = hit
    p0, n0 = _sweet_spot(km, q)
    res = solver.solve(q[idx], p0 + np.array([3.0, 0.0, 0.0]), n0)
    assert res.status == "out_of_reach" and not res.ok
    assert res.iterations == 0  # beyond the stretched chain: no iterations needed
    assert res.position_residual_m > 1.0
    # inside the stretched chain's sphere, but not reachable with the face normal kept: the residual stalls
    near = solver.solve(q[idx], chain.root_origin + 0.95 * chain.reach_m * np.array([1.0, 0.0, 0.0]), n0)
    assert near.status == "out_of_reach" and near.iterations > 0
    assert near.position_residual_m > 0.1
    for r in (res, near):
        assert np.all(r.theta >= km.limits.lower[idx - 6]) and np.all(r.theta <= km.limits.upper[idx - 6])
        assert r.status in HIT_POSE_STATUSES


def test_target_needing_a_joint_beyond_its_limits_is_joint_limit(hit):
    km, q, chain, idx, _ = hit
    theta_h = q[idx]
    narrow = HitPoseSolver(chain, theta_h - 0.02, theta_h + 0.02)
    p0, n0 = _sweet_spot(km, q)
    res = narrow.solve(theta_h, p0 + np.array([0.0, 0.0, -0.1]), n0)
    assert res.status == "joint_limit" and not res.ok
    assert res.limited_joints
    assert np.all(res.theta >= theta_h - 0.02) and np.all(res.theta <= theta_h + 0.02)
    assert res.position_residual_m > 1e-3


def test_active_joint_limit_gives_the_constrained_optimum(hit):
    """One joint capped just above theta_h: the optimum holds it at its limit (checked with SLSQP)."""
    km, q, chain, idx, solver = hit
    theta_h = q[idx]
    p0, n0 = _sweet_spot(km, q)
    target = p0 + np.array([0.0, 0.0, -0.05])
    free = solver.solve(theta_h, target, n0)
    j = int(np.argmax(np.abs(free.delta_theta)))  # the joint that moves most without the cap
    lower = km.limits.lower[idx - 6].copy()
    upper = km.limits.upper[idx - 6].copy()
    cap = 0.25 * free.delta_theta[j]
    if cap > 0:
        upper[j] = theta_h[j] + cap
    else:
        lower[j] = theta_h[j] + cap
    capped = HitPoseSolver(chain, lower, upper).solve(theta_h, target, n0)
    assert capped.ok and chain.joint_names[j] in capped.limited_joints
    assert capped.theta[j] == pytest.approx(theta_h[j] + cap, abs=1e-12)
    assert np.all(capped.theta >= lower) and np.all(capped.theta <= upper)

    tangents = np.linalg.svd(n0.reshape(1, 3))[2][1:]

    def task(theta):
        kin = chain.forward(theta)
        return np.r_[kin.position - target, tangents @ kin.rotation[:, 2]]

    ref = scipy.optimize.minimize(lambda t: 0.5 * np.sum((t - theta_h) ** 2), free.theta, jac=lambda t: t - theta_h,
                                  constraints=[{"type": "eq", "fun": task}], bounds=list(zip(lower, upper)),
                                  method="SLSQP", options={"ftol": 1e-14, "maxiter": 500})
    assert ref.success
    assert np.abs(capped.theta - ref.x).max() < 1e-5


def test_a_warm_start_on_a_limit_is_released_when_the_optimum_leaves_it(hit):
    """Start exactly on a lower limit that the free optimum moves away from: the limit must let go."""
    km, q, chain, idx, solver = hit
    theta_h = q[idx]
    p0, n0 = _sweet_spot(km, q)
    target = p0 + np.array([0.0, 0.0, -0.05])
    free = solver.solve(theta_h, target, n0)
    j = int(np.argmax(free.delta_theta))
    assert free.delta_theta[j] > 1e-3
    lower = km.limits.lower[idx - 6].copy()
    lower[j] = theta_h[j]  # theta_h sits on this joint's lower limit
    res = HitPoseSolver(chain, lower, km.limits.upper[idx - 6]).solve(theta_h, target, n0)
    assert res.ok and res.limited_joints == ()
    assert np.abs(res.theta - free.theta).max() < 1e-6


def test_ik_rejects_bad_arguments(hit):
    km, q, chain, idx, solver = hit
    p0, n0 = _sweet_spot(km, q)
    with pytest.raises(ValueError, match="target_normal"):
        solver.solve(q[idx], p0, np.zeros(3))
    with pytest.raises(ValueError, match="hit_pose"):
        solver.solve(q[idx][:7], p0, n0)
    with pytest.raises(ValueError, match="target_position"):
        solver.solve(q[idx], [np.nan, 0.0, 0.0], n0)
    with pytest.raises(ValueError, match="lower <= upper"):
        HitPoseSolver(chain, np.ones(8), np.zeros(8))
    with pytest.raises(ValueError, match="max_iterations"):
        HitPoseSolver(chain, -np.ones(8), np.ones(8), max_iterations=0)
