"""A reference that changes while the simulation runs (stages/validate/live.py, the online stage's interface):
a window of the plan built from t_c on equals the whole build's samples, a reference spliced with itself leaves the
run bit-identical, and a spliced, changed arm reference is what the robot tracks (joint targets, feed-forward torques
and the stabiliser's planned ZMP follow it). Real PyBullet on a gentle hand-made plan, no mocks."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from configs import conf
from validate_plans import gentle_spline, reference_settings, run_spec

from swingopt.pipeline.artefacts import read_artefact
from swingopt.robots.bspline import UniformBSpline
from swingopt.stages.keypose.messages import KeyPose, SupportPolygon
from swingopt.stages.validate.live import LiveReference
from swingopt.stages.validate.reference import SAMPLED, ReferenceBuilder, sole_poses
from swingopt.stages.validate.run import simulate
from swingopt.stages.validate.settings import BallAim, BallSpec, mirror

ARM_JOINT = "RARM_JOINT3"
"""The elbow the changed plan moves."""


@pytest.fixture(scope="module")
def plan(pipeline_run, swing_model):
    """The gentle plan on the keypose artefact's initial pose and soles: (swing model, builder, spline, reference)."""
    kp = read_artefact(pipeline_run / "keypose.mcap", expected_stage="keypose")
    q0 = np.array(kp.read("/keypose/poses", KeyPose)[0][1].q)
    builder = ReferenceBuilder(swing_model, sole_poses(kp.read_first("/keypose/support", SupportPolygon), swing_model),
                               reference_settings())
    spline = gentle_spline(swing_model, q0, n_ctrl=11)
    return swing_model, builder, spline, builder.build(spline)


@pytest.fixture(scope="module")
def unchanged(plan):
    sm, _, _, ref = plan
    return simulate(sm, ref, run_spec(hold_s=0.2))


def changed_arm(spline, sm):
    """The plan with the elbow moved 0.4 rad (towards the middle of its range) on the control points that act from
    the third knot interval on, and the time they start acting (a knot: position, velocity unchanged there)."""
    curve = UniformBSpline(spline.n_ctrl, spline.degree, spline.duration_s)
    first = spline.degree + 2  # p_i acts from t_(i) = (i - degree) h
    ctrl = np.array(spline.control_points)
    j = sm.kinematics.index(ARM_JOINT)
    lo, hi = sm.kinematics.limits.lower[j - 6], sm.kinematics.limits.upper[j - 6]
    ctrl[first:, j] += 0.4 if ctrl[0, j] < 0.5 * (lo + hi) else -0.4
    return replace(spline, control_points=ctrl.tolist()), float((first - spline.degree) * curve.spacing)


@pytest.mark.parametrize("window", [(0.5, None), (1.2, 1.265), (0.0, 0.004), (2.5, None)])
def test_a_window_of_the_plan_has_the_whole_builds_samples(plan, window):
    _, builder, spline, ref = plan
    part = builder.build(spline, *window)
    dt = ref.time_step_s
    first = int(round(window[0] / dt))
    stop = len(ref.t) if window[1] is None else int(round(window[1] / dt)) + 1
    assert (part.start, part.stop) == (first, stop) and part.t[0] == ref.t[first]
    whole = ref.window(first, stop)
    for name in SAMPLED:
        np.testing.assert_allclose(getattr(part, name), getattr(whole, name), rtol=1e-10, atol=1e-10, err_msg=name)
    for side in ref.leg_map:
        np.testing.assert_allclose(part.leg_map[side], whole.leg_map[side], rtol=1e-10, atol=1e-10)


def test_a_reference_spliced_with_itself_leaves_the_run_bit_identical(plan, unchanged):
    """Every 65 ms (the paper's update period) the hook splices the plan's own next 65 ms, the last one to the end."""
    sm, _, _, ref = plan
    every = int(round(0.065 / ref.time_step_s))

    def itself(state, live):
        if state.swing and state.k % every == 0 and state.k < len(ref.t) - 1:
            live.splice(ref.window(state.k, None if state.k + 2 * every > len(ref.t) else state.k + every))

    res = simulate(sm, ref, run_spec(hold_s=0.2), hook=itself)
    assert len(res.splices) == int(np.ceil((len(ref.t) - 1) / every)) and res.splices[0].first == 0
    assert res.arrays.keys() == unchanged.arrays.keys()
    for key in res.arrays:
        assert res.arrays[key].tobytes() == unchanged.arrays[key].tobytes(), key
    assert res.summary == unchanged.summary and res.verdict == unchanged.verdict
    for name in SAMPLED:
        assert getattr(res.reference, name).tobytes() == getattr(ref, name).tobytes(), name


def test_a_spliced_changed_arm_reference_is_tracked(plan, unchanged):
    sm, builder, spline, ref = plan
    new, t_c = changed_arm(spline, sm)
    part = builder.build(new, from_time=t_c)
    j = sm.kinematics.index(ARM_JOINT)

    def online(state, live):
        if state.swing and state.k == part.start:
            live.splice(part)

    res = simulate(sm, ref, run_spec(hold_s=0.2), hook=online)
    assert res.verdict.success, res.verdict
    assert [(s.first, s.stop) for s in res.splices] == [(part.start, len(ref.t))]
    t, before = res.arrays["t"], res.arrays["t"] < t_c
    for key in res.arrays:  # identical until t_c
        assert res.arrays[key][before].tobytes() == unchanged.arrays[key][before].tobytes(), key
    for name in ("q", "qd", "tau_ff", "zmp", "com"):  # the executed plan is the new one from t_c on
        assert getattr(res.reference, name)[part.start:].tobytes() == getattr(part, name).tobytes(), name
        assert getattr(res.reference, name)[:part.start].tobytes() == getattr(ref, name)[:part.start].tobytes(), name
    assert np.abs(part.tau_ff - ref.tau_ff[part.start:]).max() > 1.0  # the feed-forward of the new plan differs
    swing = t <= ref.duration_s
    k = np.round(t / ref.time_step_s).astype(int)[swing]
    np.testing.assert_array_equal(res.arrays["zmp_ref"][swing], res.reference.zmp[k])  # the stabiliser's planned ZMP
    after = (t >= t_c + 0.3) & swing
    moved = np.abs(res.reference.q[k, j][after[swing]] - ref.q[k, j][after[swing]])
    error = np.abs(res.arrays["q"][after, j] - res.reference.q[k, j][after[swing]])
    assert moved.max() > 0.3 and error.max() < 0.03, (moved.max(), error.max())
    assert np.abs(unchanged.arrays["q"][after, j] - res.arrays["q"][after, j]).max() > 0.3
    assert res.summary.joint_error_max_rad < 0.03  # judged against the plan it executed (the original is 0.3 away)


def test_the_tracker_the_feed_forward_and_the_stabiliser_read_a_splice_at_the_step_it_is_made(plan, unchanged):
    """A splice at step k changes that very step's torques: +1 N m of feed-forward on a torso joint gives +1 N m,
    the planned ZMP moved 2 cm in x moves the stabiliser's ZMP target 2 cm, an arm joint target moved 0.01 rad
    changes the arm's PD torque."""
    sm, _, _, ref = plan
    km = sm.kinematics
    k0, torso, arm = 1000, km.index("CHEST_JOINT1") - 6, km.index("RARM_JOINT2") - 6
    part = ref.window(k0, k0 + 50)
    part.tau_ff[:, torso] += 1.0
    part.zmp[:, 0] += 0.02
    part.q[:, 6 + arm] += 0.01

    def splice_once(state, live):
        if state.swing and state.k == k0:
            live.splice(part)

    res = simulate(sm, ref, run_spec(hold_s=0.2), hook=splice_once)
    i = int(np.flatnonzero(np.round(res.arrays["t"] / ref.time_step_s).astype(int) == k0)[0])
    a, b = res.arrays, unchanged.arrays
    for key in a:  # the state measured at the start of the step is the unchanged run's
        assert a[key][:i].tobytes() == b[key][:i].tobytes(), key
    assert a["q"][i].tobytes() == b["q"][i].tobytes()
    assert a["tau"][i, torso] - b["tau"][i, torso] == pytest.approx(1.0, abs=1e-9)
    np.testing.assert_allclose(a["zmp_target"][i] - b["zmp_target"][i], [0.02, 0.0], atol=1e-12)
    np.testing.assert_allclose(a["zmp_ref"][i] - b["zmp_ref"][i], [0.02, 0.0], atol=1e-12)
    assert abs(a["tau"][i, arm] - b["tau"][i, arm]) > 0.05
    assert res.splices[0].step == i + int(round(conf().validate.settle_s / ref.time_step_s))


def test_a_splice_refuses_executed_samples_and_another_plan(plan):
    _, builder, spline, ref = plan
    live = LiveReference(ref)
    live.open_from = 800
    with pytest.raises(ValueError, match="already executed"):
        live.splice(ref.window(700))
    live.splice(ref.window(800, 900))
    with pytest.raises(ValueError, match="another t_h"):
        live.splice(builder.build(replace(spline, hit_time_s=1.0), from_time=1.0))
    faster = ReferenceBuilder(builder.sm, builder.soles, replace(builder.settings, time_scale=1.3)).build(spline, from_time=1.0)
    with pytest.raises(ValueError, match="another t_h"):
        live.splice(faster)
    with pytest.raises(ValueError, match="start 0"):
        LiveReference(ref.window(5))
    assert [(s.first, s.stop) for s in live.splices] == [(800, 900)]
    assert conf().validate.time_step_s == ref.time_step_s


def test_the_ball_back_drives_the_wrist_and_can_be_aimed_at_a_moved_target(plan):
    """The ball's contact opens the monitor's impact window (the wrist's overspeed is an impact, not a failure), and an
    explicit aim (the online stage's moved target) sets where the ball crosses the racket plane at t_h."""
    sm, _, _, ref = plan
    ball = mirror(BallSpec, conf().validate.ball)
    res = simulate(sm, ref, run_spec(ball=ball, min_end_s=ref.hit_time_s + 0.3))
    assert res.verdict.success and res.ball.hit, res.verdict
    assert res.impacts and {i.contact_s for i in res.impacts} == {res.ball.touched_at_s}
    assert all(i.peak_rad_s > 1.1 * i.limit_rad_s and 0 < i.duration_s <= 0.05 for i in res.impacts)
    assert "impact_overspeed" in res.verdict.detail
    k_h = ref.index(ref.hit_time_s)
    moved = ref.sweet_spot[k_h] + np.array([0.0, 0.0, 0.3])  # 30 cm above the racket: the ball misses it
    at = BallAim(tuple(moved), tuple(ref.normal[k_h]))
    res = simulate(sm, ref, run_spec(ball=ball, ball_aim=at, min_end_s=ref.hit_time_s + 0.3))
    offset = (ball.radius_m + ball.face_half_thickness_m) * ref.normal[k_h]
    np.testing.assert_allclose(res.ball.planned_hit_position_m, moved + offset, atol=1e-12)
    assert not res.ball.hit and res.impacts == []
