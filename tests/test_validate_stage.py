"""The validate stage end to end: the verdicts it names, bit-for-bit determinism, validate.mcap read back, the report.

Plans come from the offline stage on the small problem of test_offline_stage.py (solved once per module, with and
without the feet constraint, in parallel), plus one gentle hand-made plan (a slow racket-arm motion with the feet
and the body still) that a correct validator must pass.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from configs import conf
from conftest import swingopt_cmd
from validate_plans import gentle_spline, reference_settings, run_spec

from swingopt.pipeline.artefacts import read_artefact
from swingopt.pipeline.messages import to_json
from swingopt.robots.loader import build_swing_model
from swingopt.stages.offline.messages import BSplineMessage, SupportPolygon, SwingSample
from swingopt.stages.validate.friction import plan_friction
from swingopt.stages.validate.messages import CHANNELS, ValidateRun, ValidateSummary
from swingopt.stages.validate.reference import build_reference, sole_poses
from swingopt.stages.validate.run import simulate
from swingopt.stages.validate.settings import BallSpec, mirror

SMALL = (
    "stages=[offline]", "offline=paper", "offline.n_ctrl=11", "offline.grid_rate_hz=10", "offline.sole_band_m=1e-3",
    "offline.sole_band_rad=2e-3",
    "offline.band_schedule=[]", "offline.max_sole_drift_m=5e-3", "offline.max_sole_drift_rad=1e-2", "offline.refinements=5",
    "offline.sample_rate_hz=100", "offline.render=false", "keypose.render=false",
    "offline.collision_scope=listed",  # the validator's known plans (the slip, the cwc swing): the listed pairs' problem
)


@pytest.fixture(scope="module", autouse=True)
def one_torch_thread():
    """As the CLI does per job (torch_threads=1): more threads only contend on these small batches."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def plans(tmp_path_factory) -> dict[str, Path]:
    """offline.mcap of the small problem, with the feet constraint (``soles``), without it (``no_soles``), and with
    the soles' contact wrench cone (``cwc``: offline=paper_cwc)."""
    base = tmp_path_factory.mktemp("validate")
    env = {**os.environ, "HYDRA_FULL_ERROR": "1"}
    runs = {"soles": (), "no_soles": ("offline.soles=false",), "cwc": ("offline=paper_cwc",)}
    procs = {name: subprocess.Popen([sys.executable, "-m", "swingopt.pipeline.cli", f"hydra.run.dir={base / name}", *SMALL, *extra],
                                    cwd=base, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
             for name, extra in runs.items()}
    for proc in procs.values():
        out, _ = proc.communicate(timeout=900)
        assert proc.returncode == 0, out[-3000:]
    return {name: base / name / "offline.mcap" for name in runs}


def _read(path: Path):
    """The swing model, the plan's spline and its soles of an offline.mcap (typed reads)."""
    art = read_artefact(path, expected_stage="offline")
    sm = build_swing_model(conf().robot, urdf=art.attachments["robot.urdf"].decode())
    return art, sm, art.read_first("/offline/spline", BSplineMessage), sole_poses(art.read_first("/offline/support", SupportPolygon), sm)


def _load(path: Path, time_scale: float = 1.0):
    _, sm, spline, soles = _read(path)
    return sm, build_reference(sm, spline, soles, reference_settings(time_scale=time_scale))


@pytest.fixture(scope="module")
def small(plans):
    return _load(plans["soles"])


def gentle_plan(path: Path):
    """The small plan's q(0) held still, with the racket arm's shoulder moving 0.3 rad and back."""
    art, sm, _, soles = _read(path)
    q0 = np.array(art.read("/offline/samples", SwingSample)[0][1].q)  # q(0) (the first control point is not: unclamped knots)
    return sm, build_reference(sm, gentle_spline(sm, q0), soles, reference_settings())


@pytest.fixture(scope="module")
def gentle(plans):
    return gentle_plan(plans["soles"])


@pytest.fixture(scope="module")
def nominal(small):
    sm, ref = small
    return simulate(sm, ref, run_spec())


def test_gentle_plan_succeeds_and_tracks_the_racket(gentle):
    sm, ref = gentle
    res = simulate(sm, ref, run_spec())
    s = res.summary
    assert res.verdict.success, res.verdict
    assert res.verdict.cause is None and res.failures == [] and res.self_contacts == [] and res.non_sole_contacts == []
    assert abs(s.speed_at_hit_m_s - s.speed_at_hit_plan_m_s) < 0.05 * max(s.speed_at_hit_plan_m_s, 1.0)
    assert s.racket_error_at_hit_m < 0.01
    assert s.min_zmp_margin_m > 0.02 and max(s.max_slip_m.values()) < 1e-3
    assert s.simulated_s == pytest.approx(ref.duration_s + conf().validate.hold_s, abs=1.5e-3)  # the whole swing and the hold


def test_the_ball_rebounds_off_the_racket_between_the_free_and_the_clamped_racket(gentle):
    """Ball (57 g, e = 0.75) at 10 m/s onto the nearly still racket face at t_h: it leaves along the face normal with
    a normal speed ratio between a free racket's, (e M - m) / (M + m) with M = 0.3 kg, and a clamped racket's, e."""
    sm, ref = gentle
    ball = mirror(BallSpec, conf().validate.ball)
    res = simulate(sm, ref, run_spec(ball=ball, min_end_s=ref.hit_time_s + 0.3))
    b, n = res.ball, ref.normal[ref.index(ref.hit_time_s)]
    assert res.verdict.success, res.verdict
    assert b.hit and abs(b.touched_at_s - ref.hit_time_s) < 0.005
    v_in, v_out = np.array(b.incoming_velocity_m_s), np.array(b.exit_velocity_m_s)
    ratio = -(v_out @ n) / (v_in @ n)
    m, big_m, e = ball.mass_kg, 0.3, ball.restitution
    assert (m, e) == (0.057, 0.75)
    assert (e * big_m - m) / (big_m + m) < ratio < e, ratio
    assert np.dot(b.exit_direction, n) > 0.99
    after = res.summary.after_hit
    assert max(after.slip_m.values()) < 1e-3 and after.min_zmp_margin_m > 0.02


def test_runs_are_identical_bit_for_bit(gentle):
    sm, ref = gentle
    spec = run_spec(settle_s=0.1, hold_s=0.0)
    a, b = simulate(sm, ref, spec), simulate(sm, ref, spec)
    assert a.arrays.keys() == b.arrays.keys()
    for key in a.arrays:
        assert a.arrays[key].tobytes() == b.arrays[key].tobytes(), key
    assert json.dumps(to_json(a.summary), sort_keys=True) == json.dumps(to_json(b.summary), sort_keys=True)


def test_a_delayed_run_starts_under_the_standing_command(gentle):
    """The commands an actuation delay holds back at the start are the standing command (the robot stands under
    control before the run), so the first delay_s of a 10 ms run moves the robot as the first step's command does:
    the joints' largest drift over those 10 steps matches the undelayed run's (1.28 mrad both, measured on this plan;
    zeros in the queue instead let it sag: 2.39 mrad)."""
    sm, ref = gentle
    drift = {}
    for delay in (0.0, 0.01):
        seen: list[np.ndarray] = []

        def hook(m, live, seen=seen):
            if m.step <= 10:
                seen.append(m.q_joints.copy())

        simulate(sm, ref, run_spec(settle_s=0.05, hold_s=0.0, stop_on_failure=True, delay_s=delay), hook)
        drift[delay] = float(np.abs(np.array(seen) - seen[0]).max())
    assert drift[0.01] < 1.2 * drift[0.0] + 1e-6, drift


def _tracking(sm, ref, **changes) -> tuple[float, float]:
    """The arms' and head's (the mass-matrix groups') largest |q - q_ref| over the swing of a run [rad], and its
    sweet spot's distance from the plan's at t_h [m]."""
    from swingopt.stages.validate.tracking import joint_gains

    spec = run_spec(settle_s=0.2, hold_s=0.0, stop_on_failure=False, **changes)
    blocks = np.concatenate([idx for idx, _, _ in joint_gains(sm.kinematics.joint_names, sm.desc.groups, spec.gains).blocks])
    worst = [0.0]

    def hook(m, live):
        if m.swing:
            worst[0] = max(worst[0], float(np.abs(m.q_joints[blocks] - live.reference.q[m.k, 6:][blocks]).max()))

    res = simulate(sm, ref, spec, hook)
    return worst[0], float(res.summary.racket_error_at_hit_m)


def test_first_order_delay_compensation_tracks_the_arms_as_if_there_were_no_delay(gentle):
    """validate.delay_compensation: first_order: under a 5 ms actuation delay the arms' commands are those for the step
    they act at: the arms' positions predicted 5 ms ahead (the delay adds about half the arms' tracking error it adds
    without the compensation) and the plan 5 ms ahead (the racket meets the plan's sweet spot at t_h instead of
    lagging by the delay). With the floor capped at 1.5 x, as that compensation needs (conf/validate/default.yaml)."""
    sm, ref = gentle
    capped = {**conf().validate.gains, "arms": {**conf().validate.gains["arms"], "max_inertia_ratio": 1.5}}
    plain, plain_hit = _tracking(sm, ref, gains=capped)
    compensated, compensated_hit = _tracking(sm, ref, gains=capped, delay_s=0.005, delay_compensation="first_order")
    lagging, lagging_hit = _tracking(sm, ref, gains=capped, delay_s=0.005, delay_compensation="none")
    # measured: 1.52 mrad undelayed, 1.89 compensated, 2.18 lagging (the excess over the undelayed run 0.36 / 0.66 mrad)
    assert plain < compensated < lagging and compensated - plain < 0.7 * (lagging - plain), (plain, compensated, lagging)


def test_the_model_delay_predictor_stands_and_swings_under_10_ms(gentle):
    """validate.delay_compensation: model (the default): under a 10 ms actuation delay the feedback acts on the state
    the nominal model predicts for the step the command lands at, so the loop keeps its undelayed phase margin: the
    robot stands and swings, its arms and racket tracking as without the delay, where the first-order prediction falls
    while standing."""
    sm, ref = gentle
    plain, plain_hit = _tracking(sm, ref)
    predicted, predicted_hit = _tracking(sm, ref, delay_s=0.01)
    res = simulate(sm, ref, run_spec(delay_s=0.01))
    assert res.verdict.success, res.verdict
    assert predicted < 1.2 * plain + 2e-4 and predicted_hit < plain_hit + 1e-3, (plain, predicted, plain_hit, predicted_hit)
    first = simulate(sm, ref, run_spec(delay_s=0.01, delay_compensation="first_order")).verdict
    assert first.cause == "fall" and first.time_s < 0, first


def test_the_delay_predictor_holds_the_nominal_model_whatever_the_run_perturbs(gentle):
    """The controller's model (RunSpec.model, the config's physics; its mass matrix sizes the PD, its steps predict the
    delayed state) stays nominal whatever the run perturbs: a run 10 % heavier on a floor of mu 0.5 leaves its masses
    (and so its mass matrix) and friction nominal."""
    from dataclasses import replace

    import pybullet as p

    from swingopt.stages.validate.controller_model import ControllerModel
    from swingopt.stages.validate.world import open_world

    sm, ref = gentle
    spec = run_spec(delay_s=0.01)
    perturbed = replace(spec, sim=replace(spec.sim, mass_scale=1.1, friction_mu=0.5))
    with open_world(sm, ref, perturbed) as world:
        plant_mass = world.sim.total_mass()
    predictor = ControllerModel.open(sm, ref, perturbed)
    try:
        model = predictor.sim
        assert model.total_mass() == pytest.approx(plant_mass / 1.1, rel=1e-9)
        assert p.getDynamicsInfo(model.floor, -1, physicsClientId=model.cid)[1] == pytest.approx(conf().validate.friction_mu)
    finally:
        predictor.close()


def test_a_heavier_robot_meets_a_controller_sized_on_the_nominal_masses(gentle):
    """Under mass x1.1 the arms' and head's PD takes its inertias from the controller's model (the nominal masses,
    whose inverse mass matrix is 1.1 times the plant's), not from the plant."""
    from dataclasses import replace

    from swingopt.stages.validate.control import ControlLoop
    from swingopt.stages.validate.live import LiveReference
    from swingopt.stages.validate.tracking import block_inertias
    from swingopt.stages.validate.world import open_world

    sm, ref = gentle
    spec = run_spec()
    heavy = replace(spec, sim=replace(spec.sim, mass_scale=1.1))
    with open_world(sm, ref, heavy) as world, ControlLoop(sm, world, LiveReference(ref), heavy, None) as loop:
        loop.step(0)
        q, _ = world.sim.joint_state()
        assert loop.model is not None
        model_inv, plant_inv = loop.model.sim.joint_mass_matrix_inverse(q), world.sim.joint_mass_matrix_inverse(q)
        assert np.allclose(model_inv, 1.1 * plant_inv, rtol=1e-6, atol=1e-9)  # the model's masses are 1/1.1 of the plant's
        nominal, plant = block_inertias(loop.gains, model_inv), block_inertias(loop.gains, plant_inv)
        assert len(loop.inertias) == len(nominal) == 2
        assert all(np.array_equal(u, n) for u, n in zip(loop.inertias, nominal))
        assert not any(np.allclose(u, o, rtol=1e-3) for u, o in zip(loop.inertias, plant))
    with open_world(sm, ref, spec) as world, ControlLoop(sm, world, LiveReference(ref), spec, None) as loop:
        assert loop.model is None  # the nominal run's plant is the model: no second world


def test_delay_compensation_applies_each_feedforward_torque_at_its_own_time(gentle):
    """With every PD gain zero the torques are the feed-forward alone: under a 5 ms delay with the compensation, each
    one acts at its own plan time (computed 5 ms ahead), so the run is bit-identical to the undelayed one over its first
    0.15 s of swing; without the compensation each acts 5 ms late and the joints part."""
    sm, ref = gentle
    zero = {g: ({"kp": 0.0, "kd": 0.0} if g in ("legs", "ankles", "torso") else {"frequency_hz": 0.0, "damping_ratio": 1.0})
            for g in ("legs", "ankles", "torso", "arms", "head")}

    def joints(**changes) -> np.ndarray:
        seen: list[np.ndarray] = []

        def hook(m, live):
            if m.swing and m.k <= 150:
                seen.append(m.q_joints.copy())

        simulate(sm, ref, run_spec(settle_s=0.05, hold_s=0.0, stop_on_failure=False, gains=zero, **changes), hook)
        return np.array(seen)

    undelayed = joints()
    assert np.array_equal(joints(delay_s=0.005), undelayed)
    assert np.abs(joints(delay_s=0.005, delay_compensation="none") - undelayed).max() > 1e-4


def test_the_small_swing_is_judged_to_slip(small, nominal):
    """The swing asks the soles for more yaw moment than friction gives: the left sole, nearly unloaded, slides."""
    sm, ref = small
    res = nominal
    assert not res.verdict.success
    assert res.verdict.cause == "slip" and "sole" in res.verdict.detail
    assert 0.5 < res.verdict.time_s < ref.hit_time_s
    # the controller-independent certificate agrees: the planned wrench needs more friction than the floor's 0.8
    fr = plan_friction(sm, ref, 0.8)
    assert fr.max_mu > 1.2 and fr.first_above_s is not None and fr.above_floor_s > 0.1


def test_the_cone_split_sums_to_the_planned_wrench(small):
    """The feed-forward's sole wrenches (corner forces in friction pyramids) add up to the plan's ground wrench
    at the QP samples wherever the plan is inside the cone, and the left share is the left sole's f_z over f_z."""
    import torch

    from swingopt.robots import contact
    from swingopt.robots.dynamics import RigidBodyTree
    from swingopt.stages.validate.reference import SPLIT_RATE_HZ, cone_split, split_grid

    sm, ref = small
    tree = RigidBodyTree(sm.kinematics, sm.urdf)
    q, qd, qdd = (torch.as_tensor(a) for a in (ref.q, ref.qd, ref.qdd))
    step = int(round(1000 / SPLIT_RATE_HZ))
    grid = split_grid(0, len(ref.t), len(ref.t), step)
    assert grid[0] == 0 and grid[-1] == len(ref.t) - 1 and set(np.diff(grid[:-1])) == {step}
    feet, share = cone_split(tree, q, qd, qdd, ref.soles, {s: sm.desc.soles[s] for s in ref.soles}, 0.8, ref.t, grid)
    with torch.no_grad():
        f, n = contact.ground_wrench(tree, q, qd, qdd)
    fr = plan_friction(sm, ref, 0.8)
    k = np.arange(0, len(ref.t), step)
    inside = np.interp(ref.t[k], fr.t, [9.0 if m is None else m for m in fr.mu]) < 0.75
    assert inside.sum() > 50
    total_f = (feet["left"][0] + feet["right"][0]).numpy()[k]
    total_n = sum(feet[s][1].numpy()[k] + np.cross(ref.soles[s].position, feet[s][0].numpy()[k]) for s in ref.soles)
    np.testing.assert_allclose(total_f[inside], f.numpy()[k][inside], atol=0.5)
    np.testing.assert_allclose(total_n[inside], n.numpy()[k][inside], atol=0.5)
    np.testing.assert_allclose(share.numpy(), (feet["left"][0][:, 2] / (total := feet["left"][0][:, 2] + feet["right"][0][:, 2])).numpy())
    assert float(total.min()) > 0


def test_an_optimised_friction_limited_plan_succeeds(plans):
    """The small problem with the contact wrench cone (mu 0.7): the certificate holds it within the floor's 0.8, and
    PyBullet runs it without fall, slip or self-collision at the planned speed; with the feed-forward's old CoP split
    (each sole's share of the yaw moment) the same plan misses, and 30 % faster it slips."""
    _, sm, spline, soles = _read(plans["cwc"])
    ref = build_reference(sm, spline, soles, reference_settings())
    fr = plan_friction(sm, ref, 0.8)
    assert fr.max_mu <= 0.71 and fr.first_above_s is None
    res = simulate(sm, ref, run_spec())
    s = res.summary
    assert res.verdict.success, res.verdict
    assert abs(s.speed_error_at_hit) < 0.05 and s.speed_at_hit_m_s > 8.0
    assert s.min_zmp_margin_m > 0 and not res.self_contacts and max(s.max_slip_m.values()) < 0.01
    cop = build_reference(sm, spline, soles, reference_settings(feedforward_split="cop"))
    assert not simulate(sm, cop, run_spec()).verdict.success
    fast = build_reference(sm, spline, soles, reference_settings(time_scale=1.3))
    assert simulate(sm, fast, run_spec()).verdict.cause == "slip"


def test_the_gentle_plan_needs_little_friction(gentle):
    sm, ref = gentle
    fr = plan_friction(sm, ref, 0.8)
    assert fr.max_mu < 0.2 and fr.first_above_s is None and fr.above_floor_s == 0.0
    assert len(fr.t) == len(fr.mu) == int(round(ref.duration_s * 50)) + 1


def test_a_30_percent_faster_swing_fails_earlier(small, nominal, plans):
    sm, _ = small
    _, fast = _load(plans["soles"], time_scale=1.3)
    res = simulate(sm, fast, run_spec())
    assert fast.duration_s == pytest.approx(2.0, abs=1e-3)
    assert res.verdict.cause == "slip" and res.verdict.time_s < nominal.verdict.time_s


def test_without_the_stabiliser_the_swing_also_slips(small):
    """Documented result: the stabiliser cannot create friction; switched off, the named cause is the same."""
    sm, ref = small
    res = simulate(sm, ref, run_spec("validate.stabiliser.enabled=false"))
    assert res.verdict.cause == "slip"


def test_a_plan_without_the_feet_constraint_is_rejected(plans):
    sm, ref = _load(plans["no_soles"])
    res = simulate(sm, ref, run_spec())
    assert res.verdict.cause in ("slip", "zmp_outside", "fall") and res.verdict.time_s < 0.6, res.verdict


def test_stage_writes_the_documented_artefact_and_report(plans, tmp_path):
    run = tmp_path / "run"
    small = [x for x in SMALL if not x.startswith("stages=")]  # the config the plan was made under
    proc = swingopt_cmd(f"hydra.run.dir={run}", "stages=[validate]", f"inputs.offline={plans['soles']}", *small,
                        "validate.robustness.enabled=true", "validate.robustness.mass_scales=[1.1]",
                        "validate.robustness.friction_mus=[1.0]", "validate.robustness.delays_s=[0.005]",
                        "validate.robustness.push_forces_n=[50]", cwd=tmp_path, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "validate [nominal]: FAILURE slip" in proc.stdout + proc.stderr
    art = read_artefact(run / "validate.mcap", expected_stage="validate")
    assert {"/tf", "/robot/scene"} | set(CHANNELS) == set(art.channels)
    typed = {topic: art.read(topic, cls) for topic, cls in CHANNELS.items()}  # every message follows its dataclass
    summary = art.read_first("/validate/summary", ValidateSummary)
    assert summary.verdict.cause == "slip" and summary.verdict.success is False
    assert summary.plan.friction.max_mu > summary.plan.friction.floor_mu == 0.8
    assert set(summary.variants) == {"nominal", "stabiliser_off", "ball"}
    assert len(summary.kept_pairs) > 100 and summary.realtime_factor > 0
    samples = [m for _, m in typed["/validate/samples"]]
    assert len(samples[0].q) == 39 and len(samples[0].tau_ratio) == 33
    assert samples[1].t - samples[0].t == pytest.approx(0.002)  # 500 Hz
    assert max(abs(r) for m in samples for r in m.tau_ratio) <= 1.0 + 1e-12  # applied torques respect the peaks
    runs = [m for _, m in art.read("/validate/runs", ValidateRun)]
    assert [r.kind for r in runs] == ["nominal", "variant", "variant"] + ["robustness"] * 4
    ball = next(r for r in runs if r.label == "ball").ball
    assert ball.spec.mass_kg == 0.057 and ball.spec.radius_m == 0.033
    (_, rob), = typed["/validate/robustness"]
    assert rob.runs == 4 and set(rob.families) == {"mass", "friction", "delay", "push"}
    assert "validate_strip.png" in art.attachments and art.attachments["validate_strip.png"][:4] == b"\x89PNG"
    html = (run / "report.html").read_text()
    assert "PyBullet validation: failure (slip)" in html and "Robustness" in html and "successes / runs" in html
    assert "Friction the plan needs" in html and "the plan must slip or tip" in html
    assert 'class="note malformed"' not in html and "does not follow" not in html  # every part of every section rendered
    from test_report_browser import _rendered_plots, _run_chromium  # the browser check of the report tests

    n_figures = html.count('class="plotly-graph-div"')
    assert n_figures >= 10
    dom = _run_chromium(tmp_path, "--dump-dom", (run / "report.html").resolve().as_uri()).stdout
    errors = re.search(r'<pre id="js-errors">(.*?)</pre>', dom, re.S)
    assert errors is not None and errors.group(1).strip() == "", errors.group(1) if errors else dom[:500]
    assert _rendered_plots(dom) == n_figures
