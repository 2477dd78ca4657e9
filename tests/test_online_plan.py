"""The online loop's pieces that need no simulation: the plan at t_h, the batched arm FK, the schedule, the methods.

References independent of the code under test: :class:`RobotModel` (pytorch-kinematics FK and Jacobian on the full
39-DoF configuration), the unbatched :meth:`ArmChain.forward`, and closed-form schedules.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from configs import conf

import swingopt.conf
from swingopt.pipeline.errors import ArtefactError, ConfigError
from swingopt.robots.assembly import SWEET_SPOT_FRAME
from swingopt.robots.bspline import UniformBSpline
from swingopt.stages.offline.messages import BSplineMessage
from swingopt.stages.online.hit_pose import HitPoseSolver
from swingopt.stages.online.modifier import ModifierContext, Target, available_methods, make_modifier, modifier_class
from swingopt.stages.online.plan import check_racket_arm, load_plan
from swingopt.stages.online.schedule import TargetPath, make_schedule

HIT = 1.3


@pytest.fixture(scope="module")
def spline_msg(swing_model) -> BSplineMessage:
    """A swing through Table I's hitting pose with the arm moving (control points spread around it), t_h = 1.3 s."""
    km = swing_model.kinematics
    angles = yaml.safe_load((Path(swingopt.conf.__file__).parent / "keypose" / "table1.yaml").read_text())["angles_deg"]
    q = np.zeros(km.n_dof)
    q[:3] = swing_model.desc.root_initial_xyz
    for name, a in angles.items():
        q[km.index(name)] = np.radians(a[1])
    curve = UniformBSpline(14, 5, 2.6)
    rng = np.random.default_rng(3)
    ctrl = np.tile(q, (14, 1))
    for j in swing_model.desc.racket_arm + ("CHEST_JOINT2", "RLEG_JOINT2"):
        ctrl[:, km.index(j)] += np.cumsum(rng.normal(0.0, 0.08, 14))
    ctrl[:, 5] += np.linspace(0.0, 0.1, 14)  # the root turns: the arm's base moves at t_h
    return BSplineMessage(dof_names=list(km.dof_names), degree=5, n_ctrl=14, knots=curve.knots.tolist(), control_points=ctrl.tolist(),
                          hit_time_s=HIT, duration_s=2.6, root_convention="xyz rpy",
                          velocity_limits_rad_s=list(map(float, km.limits.velocity)),
                          lower_rad=list(map(float, km.limits.lower)), upper_rad=list(map(float, km.limits.upper)))


def _model_hit(sm, msg: BSplineMessage, arm_ctrl: np.ndarray, time_scale: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Sweet spot, normal and normal speed at t_h of the full model (swing time: qd x time scale)."""
    km = sm.kinematics
    curve = UniformBSpline(msg.n_ctrl, msg.degree, msg.duration_s)
    ctrl = np.array(msg.control_points)
    ctrl[:, [km.index(j) for j in sm.desc.racket_arm]] = arm_ctrl
    t = torch.tensor([msg.hit_time_s], dtype=torch.float64)
    q, qd = curve.evaluate(torch.as_tensor(ctrl), t), curve.evaluate(torch.as_tensor(ctrl), t, 1) * time_scale
    pose = km.frame_pose(q, SWEET_SPOT_FRAME)[0].numpy()
    jac = km.jacobian(q, SWEET_SPOT_FRAME)[0].numpy()
    return pose[:3, 3], pose[:3, 2], float(pose[:3, 2] @ (jac[:3] @ qd[0].numpy()))


@pytest.mark.parametrize("time_scale", [1.0, 1.3])
def test_the_planned_racket_at_t_h_is_the_full_models(swing_model, spline_msg, time_scale):
    plan = load_plan(swing_model, spline_msg, time_scale)
    rng = np.random.default_rng(7)
    for arm in (plan.arm_ctrl, plan.arm_ctrl + rng.normal(0.0, 0.1, plan.arm_ctrl.shape)):
        mine = plan.hit_state(arm)
        p, n, v = _model_hit(swing_model, spline_msg, arm, time_scale)
        np.testing.assert_allclose(mine.position, p, atol=1e-7)  # pytorch-kinematics parses the URDF in float32
        np.testing.assert_allclose(mine.normal, n, atol=1e-7)
        assert abs(mine.speed - v) < 1e-6 * max(1.0, abs(v)), (mine.speed, v)
    assert abs(plan.hit_time_s - HIT / time_scale) < 1e-15
    np.testing.assert_allclose(plan.velocity_limits * time_scale, swing_model.kinematics.limits.velocity[plan.arm_columns - 6])


def test_planned_curves_are_the_full_models(swing_model, spline_msg):
    plan = load_plan(swing_model, spline_msg, 1.0)
    arm = plan.arm_ctrl + 0.05
    speed, z = plan.planned_curves(swing_model, [plan.arm_ctrl, arm], np.array([HIT]))
    for i, a in enumerate((plan.arm_ctrl, arm)):
        p, _, v = _model_hit(swing_model, spline_msg, a, 1.0)
        assert abs(speed[i, 0] - v) < 1e-9 and abs(z[i, 0] - p[2]) < 1e-12


def test_the_batched_arm_kinematics_is_forward(swing_model, spline_msg):
    plan = load_plan(swing_model, spline_msg, 1.0)
    rng = np.random.default_rng(1)
    theta, theta_dot = rng.normal(0.0, 1.0, (5, 8)), rng.normal(0.0, 3.0, (5, 8))
    pos, rot, vel = plan.chain.forward_many(theta, theta_dot)
    for i in range(5):
        one = plan.chain.forward(theta[i], with_jacobian=True)
        np.testing.assert_allclose(pos[i], one.position, atol=1e-14)
        np.testing.assert_allclose(rot[i], one.rotation, atol=1e-14)
        np.testing.assert_allclose(vel[i], one.jacobian[:3] @ theta_dot[i], atol=1e-12)


def test_a_swing_without_the_racket_arm_is_refused(swing_model, spline_msg):
    arm = set(swing_model.desc.racket_arm)
    bad = replace(spline_msg, dof_names=[f"{n}_X" if n in arm else n for n in spline_msg.dof_names])
    with pytest.raises(ArtefactError, match="has no racket arm") as e:
        check_racket_arm("x/offline.mcap", swing_model, bad)
    assert "RARM_JOINT0" in str(e.value) and "offline.mcap" in str(e.value)
    check_racket_arm("x/offline.mcap", swing_model, spline_msg)


def test_the_schedule_runs_from_0_to_t_end_on_control_steps():
    s = make_schedule(1.2958, 0.166, 0.065, 0.001)
    assert s.samples[:3] == (0, 65, 130) and s.samples[-2:] == (1105, 1129) and s.last_update_s == pytest.approx(1.129)
    paper = make_schedule(1.596, 0.166, 0.065, 0.001)
    assert len(paper.samples) == 23 and paper.samples[-1] == 1430  # the paper's 1.43 s is 22 Delta t
    fast = make_schedule(1.2958, 0.05, 0.005, 0.001)
    assert fast.samples[1] == 5 and fast.samples[-1] == 1245 and len(fast.samples) == 250
    path = TargetPath(np.array([0.7, 0.7, 0.5]), (0.05, -0.2))
    np.testing.assert_allclose(path.at(1.43), [0.7715, 0.7, 0.214], atol=1e-12)


@pytest.mark.parametrize("stop", [1.2958, 2.0, 1.4])
def test_t_end_outside_0_t_h_names_the_key(stop):
    with pytest.raises(ConfigError, match="online.stop_before_hit_s") as e:
        make_schedule(1.2958, stop, 0.065, 0.001)
    assert "t_h = 1.2958 s" in str(e.value)


def test_an_update_period_off_the_control_grid_names_the_key():
    with pytest.raises(ConfigError, match="online.update_period_s"):
        make_schedule(1.2958, 0.166, 0.0655, 0.001)


def test_an_unknown_or_missing_method_names_the_key_and_the_methods():
    with pytest.raises(ConfigError, match="online.methods") as e:
        modifier_class("foo")
    assert "paper" in str(e.value)
    assert "paper" in available_methods()
    if "balance" not in available_methods():  # until the balance-aware method lands
        with pytest.raises(ConfigError, match="'balance'.*allowed: paper.*not installed yet"):
            modifier_class("balance")


def test_the_paper_method_meets_a_target_and_leaves_a_met_one_alone(swing_model, spline_msg):
    plan = load_plan(swing_model, spline_msg, 1.0)
    mod = make_modifier("paper", ModifierContext(plan, swing_model, conf(), {}))
    mod.prepare([0.0, 0.065, 0.13])
    same = mod.update(0.0, Target(plan.hit_position.copy(), plan.hit_normal))
    assert same.status == "unchanged" and not same.flagged and np.array_equal(mod.ctrl, plan.ctrl)
    goal = plan.hit_position + np.array([0.0, 0.0, -0.02])
    res = mod.update(0.065, Target(goal, plan.hit_normal))
    assert res.status == "applied" and res.ik_status == "ok" and res.qp_status == "optimal"
    assert np.linalg.norm(res.planned.position - goal) < 1e-8
    assert np.degrees(np.arccos(min(1.0, res.planned.normal @ plan.hit_normal))) < 1e-6
    moved = np.flatnonzero(np.any(mod.ctrl != plan.ctrl, axis=0))
    assert set(moved) <= set(plan.arm_columns) and len(moved) > 0
    far = mod.update(0.13, Target(plan.hit_position + np.array([0.0, 0.0, 3.0]), plan.hit_normal))
    assert far.status == "ik_out_of_reach" and far.flagged and far.qp_status == "not_run"
    assert np.array_equal(mod.ctrl[:, plan.arm_columns], mod.arm.ctrl[:, plan.arm_columns])
    assert np.linalg.norm(far.planned.position - goal) < 1e-8  # the previous plan kept


def test_hit_pose_returns_theta_h_itself_when_it_meets_the_target(swing_model, spline_msg):
    plan = load_plan(swing_model, spline_msg, 1.0)
    solver = HitPoseSolver(plan.chain, plan.lower, plan.upper)
    theta = plan.arm_ctrl.T @ UniformBSpline(14, 5, 2.6).basis(torch.tensor([HIT], dtype=torch.float64)).numpy()[0]
    res = solver.solve(theta, plan.hit_position, plan.hit_normal, initial_guess=theta + 0.1)
    assert res.ok and res.iterations == 0 and np.array_equal(res.theta, theta) and not res.delta_theta.any()
    moved = solver.solve(theta, plan.hit_position + 1e-6, plan.hit_normal)
    assert moved.ok and moved.iterations > 0 and moved.delta_theta.any()
