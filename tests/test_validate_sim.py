"""PyBullet set-up of the validate stage: weight on the soles, ZMP from contact forces, motors, torque limits,
collision filters, and the stabiliser's polygon geometry. Real PyBullet, no mocks."""

from __future__ import annotations

import dataclasses
from dataclasses import replace

import numpy as np
import pybullet as p
import pytest
import torch
from configs import conf as composed

from swingopt.pipeline.artefacts import read_artefact
from swingopt.pipeline.config import validate
from swingopt.pipeline.errors import ConfigError
from swingopt.robots import contact
from swingopt.robots.dynamics import RigidBodyTree, zmp
from swingopt.robots.link_pairs import candidate_pairs
from swingopt.robots.support import signed_distance
from swingopt.stages.keypose.messages import KeyPose, SupportPolygon
from swingopt.stages.validate.config import ValidateConf
from swingopt.stages.validate.reference import sole_poses, sole_wrenches
from swingopt.stages.validate.settings import BallSpec, FailureLimits, ReferenceSettings, RunSpec, SimSettings, StabiliserGains, mirror
from swingopt.stages.validate.simulation import GRAVITY, Simulation
from swingopt.stages.validate.stabiliser import HalfPlanes, project_into
from swingopt.stages.validate.tracking import block_inertias, joint_gains, tracking_torque
from swingopt.stages.validate.world import foot_links


@pytest.fixture(scope="module")
def standing(pipeline_run, swing_model):
    """The initial key pose (feet flat on the floor) and the fixed soles, from the keypose artefact."""
    kp = read_artefact(pipeline_run / "keypose.mcap", expected_stage="keypose")
    q0 = np.array(kp.read("/keypose/poses", KeyPose)[0][1].q)
    return q0, sole_poses(kp.read_first("/keypose/support", SupportPolygon), swing_model)


def _sim(sm, pairs=(), **settings):
    km = sm.kinematics
    return Simulation(sm.urdf, list(km.joint_names), km.root_link, foot_links(sm), list(pairs),
                      replace(SimSettings.of(composed().validate), **settings))


def _hold(sim, sm, q0, soles, steps):
    """Stand in q0 with the feed-forward torques of rest plus the configured PD (validate.gains)."""
    km = sm.kinematics
    tree = RigidBodyTree(km, sm.urdf)
    q = torch.as_tensor(q0)[None]
    z = torch.zeros_like(q)
    feet, _ = sole_wrenches(tree, q, z, z, soles)
    tau_ff = contact.joint_torques(tree, q, z, z, feet, {s: sp.frame for s, sp in soles.items()}, centers=soles)[0].numpy()
    gains = joint_gains(km.joint_names, sm.desc.groups, composed().validate.gains)
    sim.reset(q0)
    for _ in range(steps):
        qj, qdj = sim.joint_state()
        inertias = block_inertias(gains, sim.joint_mass_matrix_inverse(qj))
        sim.apply_torques(tracking_torque(tau_ff, q0[6:], np.zeros_like(qj), qj, qdj, gains, inertias))
        sim.step()
    return tree


def test_standing_soles_carry_the_weight_and_the_measured_zmp_matches_the_model(swing_model, standing):
    q0, soles = standing
    with _sim(swing_model) as sim:
        tree = _hold(sim, swing_model, q0, soles, 500)
        floor = [c for c in sim.contacts() if c.other == "floor"]
        assert {c.link for c in floor} == set(foot_links(swing_model).values())  # only the soles touch
        fz = sum(c.normal_force for c in floor)
        weight = sim.total_mass() * GRAVITY
        assert sim.total_mass() == pytest.approx(swing_model.kinematics.total_mass, rel=1e-12)  # no phantom 1 kg links
        assert abs(fz - weight) / weight < 0.01, (fz, weight)
        cop = sum(c.normal_force * c.position[:2] for c in floor) / fz
        q = torch.as_tensor(sim.q())[None]
        model_zmp = zmp(tree, q, torch.zeros_like(q), torch.zeros_like(q))[0].numpy()  # at rest: the COM projection
        assert np.linalg.norm(cop - model_zmp) < 0.005, (cop, model_zmp)
        assert np.abs(sim.q()[6:] - q0[6:]).max() < 0.02  # it stands where it was put


def test_velocity_motors_are_disabled_and_torques_are_clipped_at_the_peak(swing_model, standing):
    q0, _ = standing
    q = q0  # standing: with zero torque the knees buckle, unless a motor holds them
    km = swing_model.kinematics
    j = km.joint_names.index("LLEG_JOINT3")
    with _sim(swing_model) as sim:
        sim.reset(q)
        for _ in range(200):
            sim.apply_torques(np.zeros(km.n_joints))
            sim.step()
        free_motion = abs(sim.joint_state()[0][j] - q0[6 + j])
        applied = sim.apply_torques(2.0 * sim.effort)
        np.testing.assert_array_equal(applied, sim.effort)
        np.testing.assert_array_equal(sim.clipped_steps, np.ones(km.n_joints))
        np.testing.assert_allclose(sim.effort, km.limits.effort)  # the figures' peak torques, from the URDF
    with _sim(swing_model) as sim:  # PyBullet's default velocity motors switched back on hold the arm still
        p.setJointMotorControlArray(sim.body, sim.joints, p.VELOCITY_CONTROL, forces=list(sim.effort), physicsClientId=sim.cid)
        sim.reset(q)
        for _ in range(200):
            sim.step()
        held_motion = abs(sim.joint_state()[0][j] - q0[6 + j])
    assert free_motion > 0.05 and held_motion < 0.01, (free_motion, held_motion)


def test_collision_filters_keep_exactly_the_chosen_pairs(swing_model, standing):
    q0, _ = standing
    pair = ("RARM_LINK2", "RARM_LINK5")  # their boxes overlap in the initial key pose
    for pairs, expect in (([pair], {pair}), ([], set())):
        with _sim(swing_model, pairs) as sim:
            sim.reset(q0)
            p.performCollisionDetection(physicsClientId=sim.cid)
            seen = {tuple(sorted((c.link, c.other))) for c in sim.contacts() if c.other not in ("floor", "ball")}
            assert seen == expect
            assert sim.kept_pairs == sorted(pairs)
    with pytest.raises(ValueError, match="adjacent"):
        _sim(swing_model, [("RARM_LINK4", "RARM_LINK5")])
    cand = candidate_pairs(swing_model)
    assert ("LARM_LINK5", "RACKET") in cand and ("CHEST_LINK2", "RARM_LINK5") in cand
    assert not any({a, b} == {"RARM_LINK4", "RARM_LINK5"} or {a, b} == {"BODY", "LLEG_LINK0"} for a, b in cand)


def test_support_polygon_margin_and_projection_match_an_independent_distance():
    hull = np.array([[-0.1, -0.3], [0.15, -0.3], [0.15, 0.4], [-0.1, 0.4]])
    poly = HalfPlanes.of(hull)
    rng = np.random.default_rng(0)
    for point in rng.uniform([-0.09, -0.29], [0.14, 0.39], size=(50, 2)):
        assert poly.margin(point) == pytest.approx(signed_distance(hull, point), abs=1e-12)
    moved, did = project_into(poly, np.array([0.5, 0.05]), 0.01)
    assert did and signed_distance(hull, moved) == pytest.approx(0.01, abs=1e-12)
    point, did = project_into(poly, np.array([0.0, 0.0]), 0.01)
    assert not did and np.array_equal(point, [0.0, 0.0])


@pytest.mark.parametrize("key, value", [("friction_mu", -0.1), ("time_scale", 9.0), ("collision_scope", "some"),
                                        ("variants", ["stabiliser_off", "wind"])])
def test_bad_validate_values_raise_config_errors_naming_the_key(key, value):
    conf = composed()
    setattr(conf.validate, key, value)
    with pytest.raises(ConfigError) as err:
        validate(conf)
    assert err.value.key == f"validate.{key}" and str(value if not isinstance(value, list) else value[1]) in str(err.value)


def _names(cls) -> set[str]:
    return {f.name for f in dataclasses.fields(cls)}


def test_run_settings_mirror_the_config_under_its_keys_and_hold_no_defaults():
    """RunSpec and its parts are built from conf/validate/default.yaml (no second copy of a default): the field names
    are the config keys, no field has a default, and an override reaches the run."""
    for cls, section in ((StabiliserGains, "stabiliser"), (FailureLimits, "limits"), (BallSpec, "ball")):
        assert _names(cls) == _names(type(getattr(composed().validate, section))), cls
    top = _names(ValidateConf)
    assert _names(SimSettings) - top == {"mass_scale"} and _names(ReferenceSettings) <= top
    own = {"label", "delay_s", "push", "ball_aim", "min_end_s"}  # the run's own, set by whoever builds the run; sim: SimSettings
    assert _names(RunSpec) - top == own | {"sim", "model"} and "ball" in top  # model: the controller's SimSettings
    for cls in (RunSpec, SimSettings, StabiliserGains, FailureLimits, BallSpec, ReferenceSettings):
        assert all(f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING for f in dataclasses.fields(cls)), cls
    v = composed("validate.limits.max_slip_m=0.07", "validate.stabiliser.k_hip=3.5", "validate.gains.legs.kp=1234",
                 "validate.tail_s=0.2", "validate.ball.speed_m_s=12").validate
    spec = RunSpec.of(v, "x")
    assert (spec.limits.max_slip_m, spec.stabiliser.k_hip, spec.gains["legs"]["kp"], spec.tail_s) == (0.07, 3.5, 1234, 0.2)
    assert mirror(BallSpec, v.ball).speed_m_s == 12 and (spec.ball, spec.push, spec.delay_s, spec.sim.mass_scale) == (None, None, 0.0, 1.0)
    assert spec.model == spec.sim  # the controller's model is the config's physics; a perturbed run changes sim only
    for key in _names(FailureLimits):
        assert getattr(spec.limits, key) == getattr(v.limits, key)


def test_the_ball_is_launched_to_meet_the_racket_face_at_t_h():
    """plan_launch's ballistic path (gravity on) reaches the sweet spot plus (r + half the frame) n at t_h, at the
    incoming speed against n; an explicit aim (the online stage's moved target) replaces the plan's sweet spot."""
    from swingopt.stages.validate.ball import plan_launch

    spec = mirror(BallSpec, composed().validate.ball)
    n = np.array([0.6, 0.0, 0.8])
    launch = plan_launch(spec, 1.3, np.array([0.5, -0.4, 1.1]), n)
    t = spec.lead_time_s
    g = np.array([0.0, 0.0, -GRAVITY])
    np.testing.assert_allclose(launch.position + launch.velocity * t + 0.5 * g * t * t,
                               [0.5, -0.4, 1.1] + (spec.radius_m + spec.face_half_thickness_m) * n, atol=1e-12)
    np.testing.assert_allclose(launch.velocity + g * t, -spec.speed_m_s * n, atol=1e-12)
    assert launch.time_s == pytest.approx(1.3 - t)


def test_the_block_inertia_floor_raises_only_the_eigenvalues_below_it():
    """validate.gains.<group>.min_inertia_kg_m2: a group whose inertia has a nearly null direction (two aligned joint
    axes) gets that direction's eigenvalue raised to the floor, the others and the eigenvectors kept; no floor (or a
    floor below every eigenvalue) leaves inv((M^-1)_gg) bit for bit."""
    rng = np.random.default_rng(5)
    v = np.linalg.qr(rng.standard_normal((3, 3)))[0]
    inertia = (v * np.array([1e-4, 0.3, 1.2])) @ v.T  # one direction 3000 times lighter
    mass_inverse = np.eye(5)
    mass_inverse[1:4, 1:4] = np.linalg.inv(inertia)
    plain = joint_gains(["j0", "j1", "j2", "j3", "j4"], {"right_arm": ["j1", "j2", "j3"], "left_arm": ["j0", "j4"]},
                        {"legs": {"kp": 1.0, "kd": 1.0}, "ankles": {"kp": 1.0, "kd": 1.0}, "torso": {"kp": 1.0, "kd": 1.0},
                         "arms": {"frequency_hz": 10.0, "damping_ratio": 1.0}, "head": {"frequency_hz": 5.0, "damping_ratio": 1.0}})
    assert plain.min_inertias == (0.0, 0.0)
    floored = dataclasses.replace(plain, min_inertias=(0.02, 0.0))
    low = dataclasses.replace(plain, min_inertias=(1e-6, 0.0))
    base, = [b for b, (idx, _, _) in zip(block_inertias(plain, mass_inverse), plain.blocks) if len(idx) == 5]
    got, = [b for b, (idx, _, _) in zip(block_inertias(floored, mass_inverse), plain.blocks) if len(idx) == 5]
    same, = [b for b, (idx, _, _) in zip(block_inertias(low, mass_inverse), plain.blocks) if len(idx) == 5]
    w = np.linalg.eigvalsh(got)
    assert w.min() == pytest.approx(0.02, rel=1e-9) and np.linalg.eigvalsh(base).min() == pytest.approx(1e-4, rel=1e-6)
    assert np.allclose(np.sort(w)[1:], np.sort(np.linalg.eigvalsh(base))[1:], rtol=1e-9)
    assert np.allclose(same, base, rtol=1e-9, atol=1e-12)
    # max_inertia_ratio r: the light direction raised to min(floor, r w) = 1.5e-4 only, the others kept
    capped = dataclasses.replace(plain, min_inertias=(0.02, 0.0), max_inertia_ratios=(1.5, np.inf))
    got_capped, = [b for b, (idx, _, _) in zip(block_inertias(capped, mass_inverse), plain.blocks) if len(idx) == 5]
    w_capped = np.sort(np.linalg.eigvalsh(got_capped))
    assert w_capped[0] == pytest.approx(1.5e-4, rel=1e-6) and np.allclose(w_capped[1:], np.sort(np.linalg.eigvalsh(base))[1:], rtol=1e-9)


@pytest.mark.parametrize("group, gains, key", [
    ("legs", {"kp": 1.0, "kd": 1.0, "min_inertia_kg_m2": 0.1}, "validate.gains.legs"),  # a floor only on a mass-matrix group
    ("arms", {"frequency_hz": 10.0, "damping_ratio": 1.0, "min_inertia_kg_m2": -0.1}, "validate.gains.arms.min_inertia_kg_m2"),
    ("arms", {"frequency_hz": 10.0, "damping_ratio": 1.0, "min_inertia": 0.1}, "validate.gains.arms"),  # misspelt
    ("arms", {"frequency_hz": 10.0, "damping_ratio": 1.0, "min_inertia_kg_m2": 0.02, "max_inertia_ratio": 0.5},
     "validate.gains.arms.max_inertia_ratio"),  # a ratio below 1 would lower the inertia
    ("arms", {"frequency_hz": 10.0, "damping_ratio": 1.0, "max_inertia_ratio": 1.5}, "validate.gains.arms"),  # a ratio without a floor
])
def test_a_bad_inertia_floor_is_refused_naming_the_key(group, gains, key):
    conf = composed()
    conf.validate.gains[group] = gains
    with pytest.raises(ConfigError) as err:
        validate(conf)
    assert err.value.key == key


def _prediction_error(sm, q0, soles, **plant_settings) -> tuple[float, float]:
    """A plant stands 50 steps in q0, then 10 pending commands (random torques, N(0, 20 N m) per joint) act on it;
    the nominal model's prediction of its joint positions after them against where it went: (the largest error, the
    largest joint motion over the 10 steps) [rad]."""
    from swingopt.stages.validate.controller_model import ControllerModel

    plant, model = _sim(sm, **plant_settings), ControllerModel(_sim(sm))
    try:
        _hold(plant, sm, q0, soles, 50)
        start, _ = plant.joint_state()
        rng = np.random.default_rng(0)
        pending = [rng.normal(0.0, 20.0, len(start)) for _ in range(10)]
        predicted, _ = model.predict(plant, pending)
        for tau in pending:
            plant.apply_torques(tau)
            plant.step()
        actual, _ = plant.joint_state()
        return float(np.abs(predicted - actual).max()), float(np.abs(actual - start).max())
    finally:
        plant.close()
        model.close()


def test_the_delay_predictor_is_the_nominal_plants_own_future(swing_model, standing):
    """validate.delay_compensation: model: the controller's nominal model, put in the plant's measured state and stepped
    through the pending commands, ends where the plant ends after them (the same equations; measured 1.8 mrad apart, in
    the loaded right leg, against 133 mrad of motion), and is
    the nominal model, not the plant: a plant 10 % heavier goes elsewhere (12.1 mrad from the prediction)."""
    q0, soles = standing
    err, moved = _prediction_error(swing_model, q0, soles)
    heavy_err, _ = _prediction_error(swing_model, q0, soles, mass_scale=1.1)
    assert moved > 0.05 and err < 0.02 * moved, (err, moved)
    assert heavy_err > 3 * err, (heavy_err, err, moved)
