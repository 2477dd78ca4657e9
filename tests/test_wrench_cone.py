"""Tests for swingopt.robots.wrench_cone: the face form (Qhull) against the span form (an LP), a closed form
of the friction a sliding push needs, the grid certificate against the LP bisection, the corner-force split."""

from __future__ import annotations

import numpy as np
import pytest

from swingopt.robots.description import SoleSpec
from swingopt.robots.support import SolePose
from swingopt.robots.wrench_cone import ContactWrenchCone, _corners, _feasible, friction_needed, required_friction

SPECS = {"left": SoleSpec("left", "LLEG_SOLE", (-0.1, 0.13), (-0.065, 0.075)),
         "right": SoleSpec("right", "RLEG_SOLE", (-0.1, 0.13), (-0.075, 0.065))}
SOLES = {"left": SolePose("left", "LLEG_SOLE", np.array([-0.12, 0.45, 0.0]), 0.88),
         "right": SolePose("right", "RLEG_SOLE", np.array([0.06, -0.29, 0.0]), 0.10)}
W = 1100.0  # vertical load [N]


def _at(point_xy, force):
    """(f, n about the world origin) of ``force`` (3,) applied at a floor point."""
    p = np.r_[point_xy, 0.0]
    return np.asarray(force, float), np.cross(p, force)


def test_face_form_agrees_with_the_span_form_on_random_wrenches():
    cone = ContactWrenchCone.of(SOLES, SPECS, 0.8)
    corners, rng = _corners(SOLES, SPECS), np.random.default_rng(3)
    inside = 0
    for _ in range(300):
        f = np.r_[rng.normal(0, 250, 2), rng.uniform(200, 1500)]
        n = np.cross(np.r_[rng.uniform(-0.3, 0.3), rng.uniform(-0.4, 0.6), 0.0], f) + np.r_[0, 0, rng.normal(0, 80)]
        lp = _feasible(corners, cone.origin, 0.8, np.r_[f, n - np.cross(cone.origin, f)])
        face = bool(cone.contains(f, n, tol=1e-6)[0])
        assert face == lp
        inside += lp
    assert 30 < inside < 270  # both outcomes were exercised
    assert cone.faces.shape[1] == 6 and len(cone.faces) >= 20


def test_a_sliding_push_needs_sqrt2_f_over_w():
    """A horizontal force F at a point inside the support: every corner gives |f_x| <= mu/sqrt(2) f_z
    (the inscribed square pyramid), so the least mu is sqrt(2) F / W."""
    for point, push in (((0.0, 0.0), 200.0), ((-0.05, 0.2), 350.0), ((0.05, -0.28), 120.0)):
        f, n = _at(point, [push, 0.0, W])
        mu = required_friction(f[None], n[None], SOLES, SPECS, tol=1e-5)[0]
        assert mu == pytest.approx(np.sqrt(2) * push / W, abs=2e-5)


def test_standing_still_needs_no_friction_and_outside_the_polygon_is_infinite():
    f, n = _at((0.0, 0.05), [0.0, 0.0, W])
    assert required_friction(f[None], n[None], SOLES, SPECS)[0] < 2e-3
    f, n = _at((0.6, 0.0), [0.0, 0.0, W])  # the ZMP 0.4 m beyond the right toe
    assert np.isinf(required_friction(f[None], n[None], SOLES, SPECS)[0])


def test_a_yaw_couple_between_the_feet_counts():
    """A pure yaw moment the two feet can resist together (a couple of opposite forces)
    but one sole alone could not: the cone of both soles holds it at mu 0.8."""
    cone = ContactWrenchCone.of(SOLES, SPECS, 0.8)
    f, n = _at(0.5 * (SOLES["left"].position[:2] + SOLES["right"].position[:2]), [0.0, 0.0, W])
    n = n + np.r_[0.0, 0.0, 150.0]  # 150 N m; one sole with all the load: mu W rho ~ 0.8 * 1100 * 0.08 = 70 N m
    assert cone.contains(f, n)[0]
    assert not cone.contains(f, n + np.r_[0.0, 0.0, 400.0])[0]


def test_bad_friction_is_rejected():
    with pytest.raises(ValueError, match="friction coefficient"):
        ContactWrenchCone.of(SOLES, SPECS, 0.0)


@pytest.mark.slow
def test_the_grid_version_rounds_the_lp_bisection_up_to_the_grid():
    rng = np.random.default_rng(11)
    f = np.c_[rng.normal(0, 200, (25, 2)), rng.uniform(600, 1400, 25)]
    n = (np.array([np.cross(np.r_[rng.uniform(-0.2, 0.2), rng.uniform(-0.3, 0.5), 0.0], fi) for fi in f])
         + np.c_[np.zeros((25, 2)), rng.normal(0, 60, 25)])
    lp = required_friction(f, n, SOLES, SPECS, mu_max=3.0, tol=1e-4)
    grid = friction_needed(f, n, SOLES, SPECS)
    finite = np.isfinite(lp)
    assert finite.sum() > 15 and np.array_equal(finite, np.isfinite(grid))
    assert np.all(grid[finite] >= lp[finite] - 1e-4) and np.all(grid[finite] <= lp[finite] + 0.01 + 1e-4)


def test_distribution_reproduces_the_wrench_and_takes_yaw_as_a_couple():
    """Inside the cone the two sole wrenches sum to the total; a pure yaw moment between the feet is taken
    partly by opposite horizontal forces on them (a couple), and no sole's force leaves its friction pyramid."""
    from swingopt.robots.wrench_cone import distribute_wrench

    mid = 0.5 * (SOLES["left"].position[:2] + SOLES["right"].position[:2])
    f, n = _at(mid, [0.0, 0.0, W])
    n = n + np.r_[0.0, 0.0, 120.0]
    d = distribute_wrench(f[None], n[None], SOLES, SPECS, 0.7)
    total_f = d.force["left"][0] + d.force["right"][0]
    total_n = sum(d.moment[s][0] + np.cross(SOLES[s].position, d.force[s][0]) for s in SOLES)
    np.testing.assert_allclose(total_f, f, atol=0.05)
    np.testing.assert_allclose(total_n, n, atol=0.05)
    assert d.residual[0] < 0.05
    fl, fr = d.force["left"][0], d.force["right"][0]
    assert np.linalg.norm(fl[:2]) > 20 and np.dot(fl[:2], fr[:2]) < 0  # a couple of opposite horizontal forces
    for side in SOLES:
        fs = d.force[side][0]
        assert fs[2] > 100 and np.abs(fs[:2]).max() <= 0.7 / np.sqrt(2) * fs[2] + 1e-6


def test_distribution_outside_the_cone_fits_the_closest_wrench():
    from swingopt.robots.wrench_cone import distribute_wrench

    f, n = _at((0.0, 0.05), [0.9 * W, 0.0, W])  # needs mu = 1.27 > 0.7
    d = distribute_wrench(f[None], n[None], SOLES, SPECS, 0.7)
    fx, fz = (d.force["left"][0, i] + d.force["right"][0, i] for i in (0, 2))
    assert d.residual[0] > 100 and fx <= 0.7 / np.sqrt(2) * fz + 1e-3  # the fit stays in the pyramids (and trades some f_z)
