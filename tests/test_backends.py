"""The NLP backends behind one interface, on a small swing problem: registry, convergence, an independent solver.

The small problem has n_ctrl = 11 (with n_ctrl = 9 or 10 the minimum-jerk warm start violates
RARM_JOINT6's velocity limit by 17 / 7 rad/s and n_ctrl = 9 is infeasible for every solver),
ZMP and collision off. SLSQP reached 11.4231 m/s on it in ~80 s (116 iterations); the tests
compare the default backend (IPOPT through CasADi) with IPOPT through Drake and with SNOPT,
run live.
"""

from __future__ import annotations

import inspect
import logging

import numpy as np
import pytest
from configs import conf

from swingopt.stages.keypose.stage import solve_key_poses
from swingopt.stages.offline.backends import BACKEND_MODULES, DEFAULT_BACKEND, backend_names, get_backend
from swingopt.stages.offline.backends.common import Backend, SolveOptions
from swingopt.stages.offline.problem import build_problem

OPTIONS = SolveOptions(max_iterations=300, tolerance=1e-7, optimality_tolerance=None, progress_every=50)


@pytest.fixture(scope="module")
def small_problem(swing_model):
    _, soles, solved = solve_key_poses(conf().keypose, swing_model)
    keys = np.stack([s.q for s in solved])
    off = conf("offline=paper", "offline.n_ctrl=11", "offline.grid_rate_hz=5", "offline.zmp=false", "offline.collision=false",
               "offline.sole_band_m=1e-3", "offline.sole_band_rad=2e-3").offline
    prob = build_problem(swing_model, keys, soles, off)
    return prob, prob.start(1.6, logging.getLogger("test"))


def test_every_backend_has_the_one_signature():
    """Each registered module gives a Backend named as registered, with the interface's solve signature."""
    assert DEFAULT_BACKEND in BACKEND_MODULES and set(backend_names()) == set(BACKEND_MODULES)
    reference = inspect.signature(Backend.solve)
    warm = set()
    for name in BACKEND_MODULES:
        b = get_backend(name)
        assert isinstance(b, Backend) and b.name == name
        assert inspect.signature(type(b).solve) == reference, name
        if b.supports_warm_start:
            warm.add(name)
    assert warm == {"casadi_ipopt"}


def _check_feasible(prob, x):
    assert np.max(np.abs(prob.equalities(x).values)) <= 1e-6
    for fam in prob.inequalities(x):
        assert fam.values.min() >= -1e-6, (fam.name, float(fam.values.min()))


def test_default_backend_converges_to_a_feasible_swing_faster_than_the_warm_start(small_problem):
    prob, x0 = small_problem
    res = get_backend(DEFAULT_BACKEND).solve(prob, x0, OPTIONS)
    assert res.success, res.status
    assert res.solver == DEFAULT_BACKEND and res.n_jac > 0 and res.wall_time_s > 0
    _check_feasible(prob, res.x)
    assert prob.speed_at_hit(res.x) > prob.speed_at_hit(x0) + 1.0  # the optimiser made the swing faster than the warm start
    assert res.warm_start is not None and len(res.warm_start.keys) == len(res.warm_start.lam_g)


def test_default_backend_matches_independent_solvers(small_problem):
    """IPOPT (CasADi), IPOPT (Drake) and SNOPT (active-set SQP) reach the same optimum on the same problem."""
    prob, x0 = small_problem
    a = get_backend(DEFAULT_BACKEND).solve(prob, x0, OPTIONS)
    for other in ("ipopt", "snopt"):
        b = get_backend(other).solve(prob, x0, OPTIONS)
        assert a.success and b.success, (a.status, b.status)
        _check_feasible(prob, b.x)
        assert prob.speed_at_hit(a.x) == pytest.approx(prob.speed_at_hit(b.x), rel=2e-3), other


def test_warm_start_restarts_at_the_optimum(small_problem):
    """From its own primal-dual point, the warm-started IPOPT stays at the optimum in far fewer iterations."""
    prob, x0 = small_problem
    backend = get_backend(DEFAULT_BACKEND)
    cold = backend.solve(prob, x0, OPTIONS)
    warm = backend.solve(prob, cold.x, OPTIONS, cold.warm_start)
    assert warm.success, warm.status
    assert warm.iterations < cold.iterations / 3, (warm.iterations, cold.iterations)
    assert prob.speed_at_hit(warm.x) == pytest.approx(prob.speed_at_hit(cold.x), rel=1e-6)
