"""The balance-aware online modification (stages/online/balance*.py) on a plan that needs no offline solve.

The plan: the keypose artefact's initial pose held with the racket arm's shoulder moving and back (validate_plans.py's
gentle swing) on the paper's 14 control points, t_h = 1.3 s, under ``offline.contact_wrench_mu=0.7`` (so the contact
wrench family's rows are in the QP beside the ZMP and collision rows). References independent of the code under test:
the spline evaluated by :class:`UniformBSpline` (continuity), the full :class:`RobotModel`'s forward kinematics and
Jacobian (the task rows), the families' own rows at the modified plan (the first-order model), cvxpy as a peer QP solver.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from configs import conf
from online_fixtures import write_gentle_offline
from validate_plans import gentle_spline

import swingopt.stages.online.balance as balance
from swingopt.pipeline.artefacts import read_artefact
from swingopt.robots.assembly import SWEET_SPOT_FRAME
from swingopt.stages.keypose.messages import KeyPose, SupportPolygon
from swingopt.stages.online.balance import BalanceModifier, balance_columns
from swingopt.stages.online.balance_qp import ClarabelQP, CvxpyQP, DaqpQP, QPData
from swingopt.stages.online.balance_task import speed_gradient
from swingopt.stages.online.case import CaseSpec, load_world, run_case
from swingopt.stages.online.modifier import ModifierContext, Target, make_modifier
from swingopt.stages.online.plan import NORMAL_AXIS, load_plan
from swingopt.stages.validate.reference import sole_poses
from swingopt.stages.validate.run import simulate
from swingopt.stages.validate.settings import RunSpec

HIT = 1.3
DT = torch.float64


@pytest.fixture(scope="module")
def ctx(swing_model, pipeline_run: Path) -> ModifierContext:
    kp = read_artefact(pipeline_run / "keypose.mcap", expected_stage="keypose")
    q0 = np.array(kp.read("/keypose/poses", KeyPose)[0][1].q)
    plan = load_plan(swing_model, gentle_spline(swing_model, q0, n_ctrl=14, hit_time_s=HIT), 1.0)
    soles = sole_poses(kp.read_first("/keypose/support", SupportPolygon), swing_model)
    return ModifierContext(plan, swing_model, conf("offline.contact_wrench_mu=0.7"), soles)


def _fresh(ctx: ModifierContext) -> BalanceModifier:
    mod = make_modifier("balance", ctx)
    assert isinstance(mod, BalanceModifier)
    return mod


def _derivatives(ctx: ModifierContext, delta: np.ndarray, t: float) -> np.ndarray:
    """(3, K) Delta theta, theta', theta'' at t of a control-point change (UniformBSpline's own evaluation)."""
    c, tt = torch.as_tensor(delta), torch.tensor([t], dtype=DT)
    return np.stack([ctx.plan.spline.evaluate(c, tt, o)[0].numpy() for o in range(3)])


def test_continuity_at_t_c_the_ends_and_the_task_rows_hold_to_1e_9(ctx):
    mod, plan, km = _fresh(ctx), ctx.plan, ctx.sm.kinematics
    goal = plan.hit_position + np.array([0.0, 0.0, -0.02])
    axis = np.cross(plan.hit_normal, [0.0, 0.0, 1.0])
    normal = plan.hit_normal + 0.03 * axis / np.linalg.norm(axis)  # 1.7 deg off the plan's: the normal rows move too
    normal /= np.linalg.norm(normal)
    res = mod.update(0.9, Target(goal, normal))
    assert res.status == "applied" and res.qp_status == "optimal"
    delta = np.array(mod.ctrl) - np.array(plan.ctrl)
    moved = np.flatnonzero(np.abs(delta).max(0) > 0)
    assert set(moved) <= set(balance_columns(plan)) and set(plan.arm_columns) & set(moved)
    assert not set(range(6)) & set(moved)  # the root and the legs keep their splines exactly
    assert np.abs(_derivatives(ctx, delta, 0.9)).max() < 1e-9  # theta, theta', theta'' continuous at t_c
    assert np.abs(_derivatives(ctx, delta, plan.spline.duration)).max() < 1e-9  # Eq. 10 at t_f
    assert res.acceleration_jump < 1e-9
    # the task in the linearised model: the full model's Jacobian at the plan's theta(t_h) before the update
    q_h = torch.as_tensor(plan.spline.evaluate(torch.as_tensor(np.array(plan.ctrl)), torch.tensor([HIT], dtype=DT))[0])
    dq = _derivatives(ctx, delta, HIT)[0]
    pose = km.frame_pose(q_h, SWEET_SPOT_FRAME)[0].numpy()
    jac = km.jacobian(q_h, SWEET_SPOT_FRAME)[0].numpy()
    assert np.abs(pose[:3, 3] + jac[:3] @ dq - goal).max() < 1e-9
    n = pose[:3, NORMAL_AXIS]
    tangents = np.linalg.svd(normal[None])[2][1:]  # two unit vectors orthogonal to the target normal
    assert np.abs(tangents @ n).max() > 0.02  # the rows start away from the target normal
    assert np.abs(tangents @ (n + np.cross(jac[3:] @ dq, n))).max() < 1e-9
    # and the exact plan after one Newton step: within the step's second-order term
    assert 0 < np.linalg.norm(res.planned.position - goal) < 2e-3
    assert np.linalg.norm(mod.planned().position - plan.hit_position) > 0.018


def test_the_linearised_rows_decay_quadratically_against_the_families_own(ctx):
    lr = _fresh(ctx).model.rows
    rng = np.random.default_rng(7)
    d = rng.normal(size=lr.n_vars)
    d /= np.linalg.norm(d)

    def plan_at(z: np.ndarray) -> np.ndarray:
        ctrl = np.array(ctx.plan.ctrl)
        ctrl[:, lr.columns] += lr.null @ z.reshape(len(lr.columns), -1).T
        return ctrl

    for samples, base in ((lr.samples, np.zeros(lr.n_vars)), (None, 0.3 * rng.normal(size=lr.n_vars) / np.sqrt(lr.n_vars))):
        model = samples if samples is not None else lr.linearise(plan_at(base))
        assert np.abs(model.predict(base) - lr.exact_samples(plan_at(base))).max() < 1e-12  # exact at its own point
        errors = [np.abs(lr.exact_samples(plan_at(base + e * d)) - model.predict(base + e * d)).max() for e in (0.04, 0.02, 0.01)]
        assert errors[2] > 0.0
        for big, small in zip(errors, errors[1:]):
            assert 3.0 < big / small < 5.0, errors  # second order: halving the step quarters the error
    for lim in lr.limits:  # linear rows: the model is exact
        ctrl = plan_at(0.5 * d)
        np.testing.assert_allclose(lim.predict(0.5 * d, np.arange(len(lim.interval))), lim.exact(ctrl, lr.columns), atol=1e-12)


def test_a_zero_target_change_leaves_the_plan_bit_identical(ctx):
    mod, plan = _fresh(ctx), ctx.plan
    mod.prepare([0.0, 0.3, 0.9])
    assert mod.ctrl.tobytes() == np.array(plan.ctrl).tobytes()
    for t in (0.0, 0.3, 0.9):
        res = mod.update(t, Target(plan.hit_position.copy(), plan.hit_normal))
        assert res.status == "unchanged" and not res.flagged and res.qp_status == "not_run"
    assert mod.ctrl.tobytes() == np.array(plan.ctrl).tobytes()
    assert not mod.coordinates.any()


def test_a_plan_below_the_speed_floor_is_brought_back_to_it(ctx, monkeypatch):
    """With the floor put 10 % above the plan's own speed (the state the first-order speed row's error leaves after
    large partial steps), one update raises the planned normal speed at t_h to the floor, to the row's second-order
    error (the chain's own forward kinematics measure it), and still meets its target. The plan: the gentle swing
    with the shoulder (RARM_JOINT0) raised 0.3 rad on control points 7 and 8, so that the racket moves forward at
    t_h (0.15 m/s along the normal; the gentle swing's own is 0: no speed row). Without the floor the step gives
    0.161 m/s, below the 0.165 asked."""
    msg = gentle_spline(ctx.sm, np.array(ctx.plan.ctrl)[0], n_ctrl=14, hit_time_s=HIT)
    ctrl = np.array(msg.control_points)
    ctrl[7:9, ctx.sm.kinematics.index("RARM_JOINT0")] += 0.3
    plan = load_plan(ctx.sm, replace(msg, control_points=ctrl.tolist()), 1.0)
    mod = _fresh(replace(ctx, plan=plan))
    speed0 = mod.model.speed0
    assert speed0 > 0.1
    monkeypatch.setattr(balance, "SPEED_FLOOR", 1.1)
    goal = plan.hit_position + np.array([0.0, 0.0, -0.005])
    res = mod.update(0.9, Target(goal, plan.hit_normal))
    assert res.status == "applied" and res.qp_status == "optimal"
    assert abs(res.planned.speed - 1.1 * speed0) < 5e-3 * speed0  # measured 1.8e-3 (the row is first order); 2.7e-2 without it
    assert np.linalg.norm(res.planned.position - goal) < 1e-4


def test_a_screened_out_row_that_the_step_violates_is_brought_back(ctx, monkeypatch):
    plan = ctx.plan
    goal = Target(plan.hit_position + np.array([0.0, 0.0, -0.08]), plan.hit_normal)
    monkeypatch.setattr(balance, "WORKING_SET", False)
    monkeypatch.setattr(balance, "SCREEN", {})  # every row above its threshold (0): the first QP holds none that have slack
    mod = _fresh(ctx)
    ub = mod.basis_at(0.9)
    value = ub.rows.values(mod.coordinates, mod.model.rows.samples)
    res = mod.update(0.9, goal)
    assert res.status == "applied" and res.qp_status == "optimal" and mod.last_rounds >= 2
    after = ub.rows.values(mod.coordinates, mod.model.rows.samples)
    assert (after >= np.minimum(value, ub.headroom) - 1e-7).all()  # every row after t_c, screened out or not
    monkeypatch.setattr(balance, "MAX_ROUNDS", 1)  # without the check's second solve the step violates rows
    once = _fresh(ctx)
    res = once.update(0.9, goal)
    assert res.status == "qp_rows_violated" and res.flagged and once.ctrl.tobytes() == np.array(plan.ctrl).tobytes()


def test_an_out_of_reach_target_fails_with_its_named_status(ctx):
    mod, plan = _fresh(ctx), ctx.plan
    res = mod.update(0.3, Target(plan.hit_position + np.array([0.0, 0.0, 3.0]), plan.hit_normal))
    assert res.status == "ik_out_of_reach" and res.ik_status == "out_of_reach" and res.qp_status == "not_run" and res.flagged
    assert mod.ctrl.tobytes() == np.array(plan.ctrl).tobytes()
    assert np.array_equal(res.planned.position, mod.planned().position)


def test_a_task_the_rows_forbid_gets_the_closest_step_they_allow(ctx):
    mod, plan = _fresh(ctx), ctx.plan
    goal = plan.hit_position + np.array([0.0, 0.0, -0.05])
    ub = mod.basis_at(1.1)
    value = ub.rows.values(mod.coordinates, mod.model.rows.samples)
    res = mod.update(1.1, Target(goal, plan.hit_normal))
    assert res.status == "applied" and res.qp_status == "partial" and not res.flagged
    assert mod.last_blockers and mod.last_blockers[0][0].startswith("task")
    assert 0.005 < np.linalg.norm(res.planned.position - goal) < 0.045  # closer than before, not there
    after = ub.rows.values(mod.coordinates, mod.model.rows.samples)
    assert (after >= np.minimum(value, ub.headroom) - 1e-7).all()


class _Recorder:
    """A real backend (Clarabel by default), keeping the QPs it solved."""

    def __init__(self, inner=None) -> None:
        self.inner, self.seen = inner or ClarabelQP(), []

    def solve(self, qp):
        out = self.inner.solve(qp)
        self.seen.append((qp, out))
        return out


def test_clarabel_direct_and_cvxpy_give_the_same_step(ctx):
    mod, plan = _fresh(ctx), ctx.plan
    mod.qp = _Recorder()
    mod.update(0.9, Target(plan.hit_position + np.array([0.0, 0.0, -0.08]), plan.hit_normal))
    assert len(mod.qp.seen) >= 2
    peer = CvxpyQP(row_budget=64)
    for qp, out in mod.qp.seen:
        other = peer.solve(qp)
        assert out.status == other.status == "optimal"
        assert out.y is not None and other.y is not None
        # two interior-point solvers stop at their own ~1e-8 gaps: their steps agree to ~1e-6 of the step (measured up
        # to 1.1e-6 on the bound-active coordinates); the equality and bound checks below are the tight ones
        assert np.abs(out.y - other.y).max() < 1e-5 * max(1.0, np.abs(out.y).max())
        assert np.abs(qp.eq_matrix @ out.y - qp.eq_rhs).max() < 1e-9
        assert (qp.ineq_matrix @ out.y >= qp.ineq_rhs - 1e-9).all() and (np.abs(qp.trust_matrix() @ out.y) <= qp.half_widths() + 1e-9).all()


def test_daqp_warm_or_cold_gives_clarabels_step(ctx):
    """The default backend (DAQP, a dual active set) on the QPs of an update: its step is Clarabel's to 1e-5 of the step
    (Clarabel stops at its own ~1e-8 gap: 1.5e-6 measured, as between Clarabel and cvxpy above), the same to 1e-9
    from no working-set hint, from the rows that truly bind (Clarabel's multipliers) and from a wrong hint (every
    other row), and its equalities hold to 1e-9."""
    mod, plan = _fresh(ctx), ctx.plan
    mod.qp = _Recorder(DaqpQP())
    mod.update(0.9, Target(plan.hit_position + np.array([0.0, 0.0, -0.08]), plan.hit_normal))
    binding = 0
    for qp, out in mod.qp.seen:
        peer = ClarabelQP().solve(qp)
        assert out.status == peer.status == "optimal" and out.y is not None and peer.y is not None and peer.dual is not None
        z = peer.dual[len(qp.eq_rhs):len(qp.eq_rhs) + len(qp.ineq_rhs)]
        true_hint = z > 1e-6 * max(1.0, np.abs(z).max())
        binding += int(true_hint.sum())
        wrong = np.zeros(len(qp.ineq_rhs), bool)
        wrong[::2] = True
        scale = max(1.0, np.abs(peer.y).max())
        assert np.abs(out.y - peer.y).max() < 1e-5 * scale
        for hint in (None, true_hint, wrong):
            got = DaqpQP().solve(QPData(qp.hessian, qp.linear, qp.eq_matrix, qp.eq_rhs, qp.ineq_matrix, qp.ineq_rhs, qp.radius, hint))
            assert got.status == "optimal" and got.y is not None
            assert np.abs(got.y - out.y).max() < 1e-9 * scale
            assert np.abs(qp.eq_matrix @ got.y - qp.eq_rhs).max() < 1e-9
            assert (qp.ineq_matrix @ got.y >= qp.ineq_rhs - 1e-9).all()
            assert (np.abs(qp.trust_matrix() @ got.y) <= qp.half_widths() + 1e-9).all()
    assert binding > 0  # some rows bind, so the hint matters


def test_daqp_on_the_penalty_qp_gives_clarabels_step(ctx):
    """The QPs of an update whose task the rows forbid (the penalty QP, DAQP's slack form in whitened coordinates):
    DAQP's step is the same to 1e-9 as DAQP's on the folded QP without the caller's Hessian blocks (its own Cholesky,
    no slacks); against Clarabel (which folds the penalty into H and c) its cost is no higher (measured 6e-9 to 4e-7
    lower: the penalty's 1e3 / tolerance^2 leaves Clarabel's interior point up to 3.6e-4 from the vertex along flat
    directions, held to 1e-3); and the penalty rows' dual entries are w (e - E y)."""
    mod, plan = _fresh(ctx), ctx.plan
    mod.qp = _Recorder(DaqpQP())
    res = mod.update(1.1, Target(plan.hit_position + np.array([0.0, 0.0, -0.05]), plan.hit_normal))
    assert res.qp_status == "partial"
    penalised = [(qp, out) for qp, out in mod.qp.seen if qp.penalty is not None]
    assert penalised
    for qp, out in penalised:
        peer = ClarabelQP().solve(qp)
        folded = DaqpQP().solve(qp.folded())
        assert out.status == peer.status == folded.status == "optimal"
        assert out.y is not None and peer.y is not None and folded.y is not None
        assert out.dual is not None and peer.dual is not None
        scale = max(1.0, np.abs(peer.y).max())
        assert np.abs(out.y - folded.y).max() < 1e-9 * scale
        f = qp.folded()
        cost = [0.5 * y @ f.hessian @ y + f.linear @ y for y in (out.y, peer.y)]
        assert np.abs(out.y - peer.y).max() < 1e-3 * scale
        assert cost[0] <= cost[1] + 1e-9 * abs(cost[1])
        residual = qp.eq_rhs - qp.eq_matrix @ out.y
        assert np.abs(residual).max() > 1e-6  # the task is not met: the penalty is what the step trades against
        assert np.allclose(out.dual[:len(qp.eq_rhs)], qp.penalty * residual, rtol=1e-12, atol=0.0)
        assert (qp.ineq_matrix @ out.y >= qp.ineq_rhs - 1e-9).all() and (np.abs(qp.trust_matrix() @ out.y) <= qp.half_widths() + 1e-9).all()


def test_the_trust_region_is_a_box_on_r_y_in_every_backend():
    """-radius_i <= (R y)_i <= radius_i with H = R^T R (block by block, R upper triangular): on a random QP whose
    blocks are far from orthonormal and whose unconstrained optimum lies outside the box, DAQP (simple bounds in its
    whitened coordinates), Clarabel and cvxpy give the same step (to 1e-6), every bound holds and some bind; the box
    on y itself (the old trust region) is a different QP (its optimum differs by far more than that); the penalty
    form, folded into H, keeps the original's R."""
    rng = np.random.default_rng(7)
    b, f = 3, 4
    blocks = []
    for _ in range(b):
        m = rng.normal(size=(f, f))
        blocks.append(m.T @ m + 0.5 * np.eye(f))
    hessian = np.zeros((b * f, b * f))
    for i, blk in enumerate(blocks):
        hessian[i * f:(i + 1) * f, i * f:(i + 1) * f] = blk
    n = b * f
    root_blocks = np.stack([np.linalg.inv(np.linalg.cholesky(blk).T) for blk in blocks])
    radius = np.repeat([0.3, 0.5, 0.8], f)
    qp = QPData(hessian, -20.0 * rng.normal(size=n), rng.normal(size=(2, n)), rng.normal(size=2), rng.normal(size=(3, n)),
                -np.ones(3), radius, root_blocks=root_blocks)
    r = qp.trust_matrix()
    assert np.allclose(r.T @ r, hessian, atol=1e-10) and np.allclose(np.tril(r, -1), 0.0)
    steps = [backend.solve(qp) for backend in (DaqpQP(), ClarabelQP(), CvxpyQP(row_budget=8))]
    assert all(s.status == "optimal" and s.y is not None for s in steps)
    for s in steps:
        assert np.abs(s.y - steps[0].y).max() < 1e-6
        assert (np.abs(r @ s.y) <= radius + 1e-8).all() and np.abs(qp.eq_matrix @ s.y - qp.eq_rhs).max() < 1e-7
    assert (np.abs(np.abs(r @ steps[0].y) - radius) < 1e-9).sum() >= 2  # the box binds
    plain = ClarabelQP().solve(replace(qp, trust=np.eye(n)))
    assert plain.y is not None and np.abs(plain.y - steps[0].y).max() > 1e-3
    soft = replace(qp, penalty=np.full(2, 1e2))
    folded = soft.folded()
    assert np.allclose(folded.trust_matrix(), r)
    a, c = DaqpQP().solve(soft), ClarabelQP().solve(soft)
    assert a.y is not None and c.y is not None and np.abs(a.y - c.y).max() < 1e-5
    assert (np.abs(r @ a.y) <= radius + 1e-8).all()


def test_the_speed_gradient_matches_central_differences(ctx):
    """d v_n / d theta(t_h) of the task rows (closed form) against central differences of the chain's normal speed."""
    mod, plan = _fresh(ctx), ctx.plan
    task = mod.model.task
    rng = np.random.default_rng(3)
    theta = rng.uniform(-0.5, 0.5, task.chain.n_joints)
    theta_dot = rng.uniform(-3.0, 3.0, task.chain.n_joints)
    rows = task.rows(theta, theta_dot, plan.hit_position, plan.hit_normal)
    h, eye = 1e-6, np.eye(len(theta))
    fd = np.array([(task._speed(theta + h * e, theta_dot)[0] - task._speed(theta - h * e, theta_dot)[0]) / (2 * h) for e in eye])
    assert np.abs(rows.speed_position - fd).max() < 1e-6 * max(1.0, np.abs(fd).max())
    kin = task.chain.forward(theta, with_jacobian=True)
    n = kin.rotation[:, NORMAL_AXIS]
    zero = speed_gradient(kin.jacobian, n, np.zeros(3), np.zeros(3), np.zeros_like(theta))
    assert not zero.any()  # at rest (no velocity, no base rate) the normal speed's gradient vanishes


@pytest.mark.slow
def test_zero_drift_in_pybullet_runs_the_unmodified_swing(swing_model, pipeline_run, tmp_path):
    offline = write_gentle_offline(tmp_path / "offline.mcap", swing_model, pipeline_run / "keypose.mcap")
    world = load_world(conf("online.methods=[balance]"), offline)
    out = run_case(world, CaseSpec("balance", (0.0, 0.0), "single", None), keep_run=True)
    assert out.run is not None and not out.run.splices
    assert all(r.result.status == "unchanged" and r.reference_samples == 0 for r in out.records)
    plain = simulate(world.sm, world.physics.reference, replace(RunSpec.of(conf().validate, "nominal"), progress_every_s=0.0))
    for key in plain.arrays:
        assert out.run.arrays[key].tobytes() == plain.arrays[key].tobytes(), key
    assert out.message.success and out.message.updates_applied == 0


def test_the_most_violated_rows_join_first_by_their_family_scale(monkeypatch):
    """balance._most_violated: of the violated rows, the ROW_BATCH largest deficits over the family's SCREEN scale
    (a 10 N m torque deficit, scale 50, ranks below a 5 mm ZMP deficit, scale 0.02); all of them when no more."""
    deficit = np.array([0.005, 10.0, 0.0, 0.02, 0.001, 1.0])
    scale = np.array([0.02, 50.0, 0.02, 0.0, 0.02, 100.0])  # zmp, torque, zmp, a family without a scale (1), zmp, friction
    violated = np.array([True, True, False, True, True, True])
    monkeypatch.setattr(balance, "ROW_BATCH", 3)
    picked = balance._most_violated(deficit, scale, violated)
    assert picked.tolist() == [True, True, False, False, True, False]  # 0.25, 0.2, 0.05 above 0.02 and 0.01
    monkeypatch.setattr(balance, "ROW_BATCH", 5)
    assert balance._most_violated(deficit, scale, violated).tolist() == violated.tolist()
    monkeypatch.setattr(balance, "ROW_BATCH", None)
    assert balance._most_violated(deficit, scale, violated) is violated


def test_every_reduced_direction_keeps_t_c_and_moves_a_control_point_after_it(ctx):
    """K(t_c) keeps theta, theta', theta'' at t_c (UniformBSpline's own evaluation) and leaves out the null-space
    directions that only move control points before t_c (no row after t_c sees them): the Hessian is then positive
    definite on its own, not by the regularisation."""
    mod, plan = _fresh(ctx), ctx.plan
    lr, sp = mod.model.rows, plan.spline
    dropped = 0
    for tc in (0.0, 0.9, 1.2, 1.25):  # the fifth knot interval starts at 1.156 s
        ub = mod.basis_at(tc)
        for j in range(ub.kernel.shape[1]):
            delta = np.zeros((sp.n_ctrl, plan.ctrl.shape[1]))
            delta[:, balance_columns(plan)[0]] = ub.to_ctrl[:, j]
            assert np.abs(_derivatives(ctx, delta, tc)).max() < 1e-10
        sc = min(int(np.floor(tc / sp.spacing)), sp.n_intervals - 1)
        sv = np.linalg.svd(ub.to_ctrl[sc:], compute_uv=False)
        assert sv.min() > 1e-6 * sv.max()  # every direction moves a point active from t_c on
        assert np.linalg.eigvalsh(ub.hessian).min() > 1e3 * balance.REGULARISATION
        cont = np.vstack([sp.basis(torch.tensor([tc], dtype=DT), o).numpy() @ lr.null for o in range(3)])
        s_cont = np.linalg.svd(cont, compute_uv=False)
        dropped += lr.null.shape[1] - int(np.sum(s_cont > 1e-10 * max(1.0, s_cont.max()))) - ub.kernel.shape[1]
    assert dropped > 0  # some t_c had directions that only move the past


def test_the_kept_row_values_follow_the_model_over_updates(ctx):
    """The per-sample rows' values the method keeps (each update adds its step's change) equal the first-order model
    evaluated afresh at the plan, after every update, from the update's t_c on."""
    mod, plan = _fresh(ctx), ctx.plan
    for k, tc in enumerate((0.3, 0.5, 0.7, 0.9)):
        res = mod.update(tc, Target(plan.hit_position + np.array([0.01, 0.0, -0.02]) * (k + 1), plan.hit_normal))
        assert res.status == "applied"
        samples, kept = mod._sample_values  # the cache under test
        first = mod.basis_at(tc).rows.first
        np.testing.assert_allclose(kept[first:], samples.predict(mod.coordinates)[first:], rtol=0, atol=1e-10)


def test_the_pairs_the_offline_nlp_joined_are_the_balance_rows_pairs_too(ctx):
    """/offline/collision_pairs' joined pairs (not the listed ones) reach the plan and the balance QP's Eq. 13 rows."""
    from swingopt.stages.offline.families.collision import Collision
    from swingopt.stages.offline.messages import CollisionPair, CollisionPairs
    from swingopt.stages.online.balance_rows import plan_problem
    from swingopt.stages.online.plan import joined_pairs

    record = CollisionPairs("all", [CollisionPair("RACKET-CHEST_LINK0", 0.03, "listed"), CollisionPair("LARM_LINK7-RACKET", 0.03,
                                    "exchange"), CollisionPair("LLEG_LINK2-RLEG_LINK2", 0.02, "start")], 300)
    assert joined_pairs(record) == (("LARM_LINK7", "RACKET"), ("LLEG_LINK2", "RLEG_LINK2")) and joined_pairs(None) == ()

    def names(plan):
        fam = next(f for f in plan_problem(plan, ctx.sm, ctx.soles, ctx.conf.offline).families if isinstance(f, Collision))
        return set(fam.pairs.names), fam.pool

    before, pool = names(ctx.plan)
    after, _ = names(replace(ctx.plan, collision_pairs=joined_pairs(record)))
    assert pool is None and "LARM_LINK7-RACKET" not in before and after - before == {"LARM_LINK7-RACKET", "LLEG_LINK2-RLEG_LINK2"}


def test_a_plan_without_per_sample_families_is_modified_on_the_limit_rows_alone(ctx):
    """offline.zmp=false, collision=false, no contact wrench cone, no floor links (as the pattern tests' small problem): no
    per-sample row; the method prepares and updates on the joint-limit rows (regression: the reduced matrix of zero rows)."""
    bare = replace(ctx, plan=replace(ctx.plan), conf=conf("offline.zmp=false", "offline.collision=false", "offline.contact_wrench_mu=null",
                                                          "offline.floor_links=[]"))
    # (a plan object of its own: the linearised rows are shared per plan object, shared_model)
    mod = _fresh(bare)
    assert len(mod.model.rows.samples.values) == 0
    mod.prepare([0.3, 0.9])
    res = mod.update(0.9, Target(ctx.plan.hit_position + np.array([0.0, 0.0, -0.02]), ctx.plan.hit_normal))
    assert res.status == "applied" and res.qp_status == "optimal"
    assert np.linalg.norm(res.planned.position - (ctx.plan.hit_position + np.array([0.0, 0.0, -0.02]))) < 1e-3



def test_the_floor_rows_stop_a_racket_sent_towards_the_floor(swing_model, ctx, monkeypatch):
    """The floor family's rows (3 racket boxes, refined to 250 Hz around t_h) are in the balance QP: with the floor
    raised to 1 cm below the racket's lowest corner at t_h, a target 2 cm lower is met only in part (a floor row among
    the certificate's blockers) and the exact floor rows of the new plan stay within 1 mm of the first-order bound;
    without the raised floor the same step is met exactly."""
    import swingopt.stages.online.balance_rows as balance_rows

    lr = _fresh(ctx).model.rows
    floor = lr.samples.family == "floor"
    assert floor.sum() > 100 and all(str(lab).startswith("floor: RACKET box") for lab in lr.samples.labels[floor])
    spacing = np.diff(np.unique(lr.samples.times[floor]))
    assert np.median(spacing) == pytest.approx(1.0 / balance_rows.FAST_GRID_RATE_HZ, abs=1e-9)
    assert spacing.min() > 1e-3  # the 20 Hz grid's times are not repeated by the refinement (no duplicate rows)
    fam = next(f for f in lr.problem.families if f.name == "floor")
    t_h = torch.tensor([ctx.plan.hit_time], dtype=DT)
    with torch.no_grad():
        lowest = float(fam.heights(ctx.plan.spline.evaluate(torch.as_tensor(np.array(ctx.plan.ctrl)), t_h)).min()) + fam.clearance_m
    goal = Target(ctx.plan.hit_position + np.array([0.0, 0.0, -0.02]), ctx.plan.hit_normal)

    def fresh_context() -> ModifierContext:  # a new plan object: the linearised rows are built per plan
        spline = gentle_spline(swing_model, np.array(ctx.plan.ctrl)[0], n_ctrl=14, hit_time_s=HIT)
        return replace(ctx, plan=load_plan(swing_model, spline, 1.0))

    np.testing.assert_array_equal(np.array(fresh_context().plan.ctrl), np.array(ctx.plan.ctrl))  # the same plan
    free = make_modifier("balance", fresh_context()).update(0.6, goal)
    assert free.status == "applied" and free.qp_status == "optimal"
    monkeypatch.setitem(balance_rows.ONLINE_MARGINS, "floor_clearance_m", lowest - 0.01)
    mod = make_modifier("balance", fresh_context())
    assert isinstance(mod, BalanceModifier)
    res = mod.update(0.6, goal)
    assert res.status == "applied" and res.qp_status == "partial"
    assert any(name.startswith("floor: RACKET") for name, _ in mod.last_blockers)
    rows = mod.model.rows
    later = (rows.samples.family == "floor") & (rows.samples.times > 0.6)  # the rows the update plans (after t_c)
    before, after = rows.exact_samples(np.array(ctx.plan.ctrl))[later], rows.exact_samples(np.array(mod.ctrl))[later]
    assert (after >= np.minimum(before, 0.0) - 1e-3).all()  # none crosses the raised floor (nor gets worse below it)
    assert after.min() < 0.005  # the floor is what held the step


def test_a_qp_on_which_daqp_cycles_is_solved_by_clarabel(monkeypatch):
    """tests/data/daqp_cycling_qp.npz: an exact balance QP of paper_cwc's 200 Hz sweep (t_c 1.095 s, 74 rows, 95
    variables) on which DAQP 0.11 cycles, warm or cold (exit flag -2, once in 8829 solves). Clarabel finds it
    infeasible, so the update falls back to its penalty QP instead of failing with qp_solver_error."""
    import swingopt.stages.online.balance_qp as balance_qp

    with np.load(Path(__file__).parent / "data" / "daqp_cycling_qp.npz") as f:
        qp = QPData(**{k: f[k] for k in f.files}, box_hint=None, penalty=None, trust=None)
    peer = ClarabelQP().solve(qp)
    assert peer.status == "infeasible"
    monkeypatch.setattr(balance_qp, "_CYCLING", None)  # DAQP alone: the fixture still makes it cycle
    for warm in (qp, replace(qp, ineq_hint=None)):
        alone = DaqpQP().solve(warm)
        assert alone.status == "solver_error" and alone.solver_status == "DAQP exit flag -2"
    monkeypatch.undo()
    out = DaqpQP().solve(qp)
    assert out.status == "infeasible" and out.y is None
    assert out.solver_status.startswith("DAQP exit flag -2 (cycling)") and out.solver_status.endswith("by clarabel")
