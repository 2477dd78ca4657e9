"""PyBullet set-up of the validate stage: weight on the soles, ZMP from contact forces, motors, torque limits,
collision filters, and the stabiliser's polygon geometry. Real PyBullet, no mocks."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest
import torch

from swingopt.pipeline.artefacts import read_artefact
from swingopt.pipeline.config import validate
from configs import conf as composed
from swingopt.pipeline.errors import ConfigError
from swingopt.robots import contact
from swingopt.robots.dynamics import RigidBodyTree, zmp
from swingopt.robots.support import signed_distance
from swingopt.stages.validate.reference import sole_poses, sole_wrenches
from swingopt.stages.validate.run import DEFAULT_GAINS, _foot_links, candidate_pairs
from swingopt.stages.validate.simulation import GRAVITY, SimSettings, Simulation
from swingopt.stages.validate.stabiliser import HalfPlanes, project_into
from swingopt.stages.validate.tracking import block_inertias, joint_gains, tracking_torque


@pytest.fixture(scope="module")
def standing(pipeline_run, swing_model):
    """The initial key pose (feet flat on the floor) and the fixed soles, from the keypose artefact."""
    kp = read_artefact(pipeline_run / "keypose.mcap", expected_stage="keypose")
    q0 = np.array([m["q"] for _, m in kp.messages("/keypose/poses")][0])
    return q0, sole_poses(kp.first("/keypose/support"), swing_model)


def _sim(sm, pairs=(), **settings):
    km = sm.kinematics
    return Simulation(sm.urdf, list(km.joint_names), km.root_link, _foot_links(sm), list(pairs), SimSettings(**settings))


def _hold(sim, sm, q0, soles, steps):
    """Stand in q0 with the feed-forward torques of rest plus the default PD."""
    km = sm.kinematics
    tree = RigidBodyTree(km, sm.urdf)
    q = torch.as_tensor(q0)[None]
    z = torch.zeros_like(q)
    feet, _ = sole_wrenches(tree, q, z, z, soles)
    tau_ff = contact.joint_torques(tree, q, z, z, feet, {s: sp.frame for s, sp in soles.items()}, centers=soles)[0].numpy()
    gains = joint_gains(km.joint_names, sm.desc.groups, DEFAULT_GAINS)
    sim.reset(q0)
    for _ in range(steps):
        qj, qdj = sim.joint_state()
        sim.apply_torques(tracking_torque(tau_ff, q0[6:], np.zeros_like(qj), qj, qdj, gains, block_inertias(gains, sim.joint_mass_matrix_inverse(qj))))
        sim.step()
    return tree


def test_standing_soles_carry_the_weight_and_the_measured_zmp_matches_the_model(swing_model, standing):
    q0, soles = standing
    with _sim(swing_model) as sim:
        tree = _hold(sim, swing_model, q0, soles, 500)
        floor = [c for c in sim.contacts() if c.other == "floor"]
        assert {c.link for c in floor} == set(_foot_links(swing_model).values())  # only the soles touch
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
