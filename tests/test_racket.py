"""Tests for swingopt.robots.racket."""

from __future__ import annotations

import dataclasses
import io

import numpy as np
import pytest
import trimesh

from swingopt.pipeline.errors import ConfigError
from swingopt.robots.racket import RacketSpec, build_parts, build_racket, export_obj


@pytest.fixture(scope="module")
def model():
    return build_racket(RacketSpec())


def test_mass_equals_spec(model):
    assert model.mass == pytest.approx(0.300, rel=1e-9)
    heavy = build_racket(RacketSpec(mass=0.345, handle_mass=0.115))
    assert heavy.mass == pytest.approx(0.345, rel=1e-9)
    assert heavy.inertia == pytest.approx(model.inertia * 0.345 / 0.300, rel=1e-9)


def test_mesh_watertight_and_length(model):
    assert model.mesh.is_watertight and model.mesh.is_volume
    lo, hi = model.mesh.bounds
    assert hi[0] - lo[0] == pytest.approx(model.spec.length, abs=1e-6)
    assert lo[0] == pytest.approx(-model.spec.grip_offset, abs=1e-9)
    assert hi[1] - lo[1] == pytest.approx(model.spec.head_width, abs=1e-6)


def test_com_on_axis_and_balance(model):
    assert abs(model.com[1]) < 1e-9 and abs(model.com[2]) < 1e-9
    # a real racket balances 0.32-0.36 m from the butt; the default handle mass puts it there
    assert 0.32 < model.balance_from_butt < 0.36


def test_inertia_symmetric_positive_definite(model):
    inertia = model.inertia
    np.testing.assert_allclose(inertia, inertia.T, atol=1e-15)
    eig = np.linalg.eigvalsh(inertia)
    assert np.all(eig > 0)
    # triangle inequality of principal moments of a physical body
    assert eig[0] + eig[1] >= eig[2] - 1e-12
    # flat body: I_zz ~ I_xx + I_yy, and rotation about the axis is the easiest
    assert inertia[0, 0] < inertia[1, 1] < inertia[2, 2]


def test_handle_inertia_matches_solid_cylinder(model):
    spec = model.spec
    handle = model.parts["handle"]
    m = model.density * handle.volume
    r, h = spec.handle_radius, spec.handle_length
    # mass of the faceted cylinder is within 0.1 % of the ideal one
    assert m == pytest.approx(model.density * np.pi * r**2 * h, rel=1e-3)
    i_axis = 0.5 * m * r**2
    i_trans = m * (3 * r**2 + h**2) / 12.0
    got = model.density * np.asarray(handle.moment_inertia)
    np.testing.assert_allclose(np.diag(got), [i_axis, i_trans, i_trans], rtol=1e-3)
    np.testing.assert_allclose(got - np.diag(np.diag(got)), 0.0, atol=1e-12)
    np.testing.assert_allclose(handle.center_mass, [h / 2 - spec.grip_offset, 0, 0], atol=1e-12)


def test_combined_inertia_matches_concatenated_mesh():
    """Golden case: with the handle's share of the mass equal to its share of the volume the density is
    uniform, and the mass properties equal trimesh's for the concatenated mesh."""
    parts = build_parts(RacketSpec())
    share = parts["handle"].volume / sum(p.volume for p in parts.values())
    model = build_racket(RacketSpec(handle_mass=0.300 * share))
    whole = model.mesh.copy()
    whole.density = model.mass / whole.volume
    assert whole.mass == pytest.approx(model.mass, rel=1e-9)
    np.testing.assert_allclose(whole.center_mass, model.com, atol=1e-9)
    np.testing.assert_allclose(whole.moment_inertia, model.inertia, rtol=1e-7, atol=1e-12)


def test_combined_inertia_about_grip_by_point_masses(model):
    """Independent check: inertia about the grip from per-part trimesh values at the origin."""
    total = np.zeros((3, 3))
    for name, part in build_parts(model.spec).items():
        part = part.copy()
        part.density = model.spec.handle_mass / part.volume if name == "handle" else model.density
        c = np.asarray(part.center_mass)
        total += part.moment_inertia + part.mass * (c @ c * np.eye(3) - np.outer(c, c))
    c = model.com
    about_grip = model.inertia + model.mass * (c @ c * np.eye(3) - np.outer(c, c))
    np.testing.assert_allclose(about_grip, total, rtol=1e-9, atol=1e-15)


def test_sweet_spot_inside_head(model):
    spec = model.spec
    head = next(b for b in model.collision_boxes if b.name == "head")
    lo, hi = head.center - head.size / 2, head.center + head.size / 2
    assert np.all(model.sweet_spot >= lo) and np.all(model.sweet_spot <= hi)
    np.testing.assert_allclose(model.sweet_spot, [spec.sweet_spot_from_butt - spec.grip_offset, 0, 0])
    np.testing.assert_allclose(model.face_normal, [0, 0, 1])


def test_collision_boxes_cover_mesh(model):
    names = [b.name for b in model.collision_boxes]
    assert names == ["handle", "throat", "head"]
    lo = np.min([b.center - b.size / 2 for b in model.collision_boxes], axis=0)
    hi = np.max([b.center + b.size / 2 for b in model.collision_boxes], axis=0)
    np.testing.assert_allclose(lo[0], -model.spec.grip_offset)
    np.testing.assert_allclose(hi[0], model.spec.length - model.spec.grip_offset)


@pytest.mark.parametrize(
    "changes, key",
    [
        ({"length": 0.0}, "robot.racket.length"),
        ({"length": -0.5}, "robot.racket.length"),
        ({"mass": 0.0}, "robot.racket.mass"),
        ({"handle_radius": -1e-3}, "robot.racket.handle_radius"),
        ({"length": 0.50}, "robot.racket.length"),  # handle + head >= length
        ({"grip_offset": 0.25}, "robot.racket.grip_offset"),
        ({"sweet_spot_from_butt": 0.30}, "robot.racket.sweet_spot_from_butt"),
        ({"sweet_spot_from_butt": 0.70}, "robot.racket.sweet_spot_from_butt"),
        ({"frame_thickness": 0.2}, "robot.racket.frame_thickness"),
    ],
)
def test_validate_raises_config_error(changes, key):
    spec = dataclasses.replace(RacketSpec(), **changes)
    with pytest.raises(ConfigError) as info:
        spec.validate()
    assert info.value.key == key
    assert key in str(info.value)
    assert info.value.value == changes[key.rsplit(".", 1)[1]]
    with pytest.raises(ConfigError):
        build_racket(spec)


def test_validate_message_states_allowed():
    with pytest.raises(ConfigError, match=r"> 0"):
        RacketSpec(mass=-1.0).validate()
    RacketSpec().validate()


def test_export_obj_round_trip(model):
    text = export_obj(model)
    assert text.count("\nv ") == len(model.mesh.vertices)
    loaded = trimesh.load(io.StringIO(text), file_type="obj", process=False)
    assert len(loaded.vertices) == len(model.mesh.vertices)
    assert len(loaded.faces) == len(model.mesh.faces)
    np.testing.assert_allclose(loaded.bounds, model.mesh.bounds, atol=1e-6)
