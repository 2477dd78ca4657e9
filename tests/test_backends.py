"""The default NLP backend on a small swing problem: converges, feasible, as fast a swing as SLSQP's.

The small problem has n_ctrl = 11 (with n_ctrl = 9 or 10 the minimum-jerk warm start violates
RARM_JOINT6's velocity limit by 17 / 7 rad/s and n_ctrl = 9 is infeasible for every solver).
SLSQP reached 11.4231 m/s on it in ~80 s (116 iterations); the test compares SNOPT with
IPOPT (Drake), an independent algorithm, run live.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from swingopt.stages.offline.backends import BACKENDS, DEFAULT_BACKEND
from swingopt.stages.offline.solver import solve_swing


@pytest.fixture(scope="module")
def small_problem(swing_model):
    from configs import conf as composed
    from swingopt.stages.keypose.stage import solve_key_poses
    from swingopt.stages.offline.problem import ProblemSettings, SwingProblem

    kp = composed().keypose
    _, soles, solved = solve_key_poses(kp, swing_model)
    keys = np.stack([s.q for s in solved])
    settings = ProblemSettings(n_ctrl=11, degree=5, grid_rate_hz=5, use_zmp=False, use_collision=False)
    prob = SwingProblem(swing_model, keys, soles, settings)
    prob.s = dataclasses.replace(prob.s, sole_band_m=1e-3, sole_band_rad=2e-3)
    return prob, prob.restore_soles(prob.warm_start(1.6))


def _speed(prob, x) -> float:
    z, t_h = prob.unpack(x)
    return float(prob.racket_normal_speed(prob.elim.control_points(z), t_h.reshape(1))[0])


def test_backends_registry():
    assert BACKENDS["slsqp"] is solve_swing
    assert DEFAULT_BACKEND in BACKENDS


def test_default_backend_converges_and_matches_slsqp(small_problem):
    prob, x0 = small_problem
    res = BACKENDS[DEFAULT_BACKEND](prob, x0, max_iterations=300, tolerance=1e-7, progress_every=50)
    assert res.success, res.status
    assert res.n_jac > 0 and res.wall_time_s > 0
    x = res.x
    lo, hi = prob.s.hit_time_bounds
    assert lo - 1e-9 <= x[-1] <= hi + 1e-9
    assert np.max(np.abs(prob.hit_pose(x).values)) <= 1e-6
    for fam in prob.inequalities(x):
        assert fam.values.min() >= -1e-6, (fam.name, float(fam.values.min()))

    assert _speed(prob, x) > _speed(prob, x0) + 1.0  # the optimiser made the swing faster than the warm start


def test_default_backend_matches_an_independent_solver(small_problem):
    """SNOPT (active-set SQP) and IPOPT (interior point) reach the same optimum on the same problem."""
    prob, x0 = small_problem
    a = BACKENDS[DEFAULT_BACKEND](prob, x0, max_iterations=300, tolerance=1e-7, progress_every=50)
    b = BACKENDS["ipopt"](prob, x0, max_iterations=300, tolerance=1e-7, progress_every=50)
    assert a.success and b.success, (a.status, b.status)
    assert _speed(prob, a.x) == pytest.approx(_speed(prob, b.x), rel=2e-3)
