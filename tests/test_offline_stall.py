"""``offline.stall_iterations``: a solve that dithers ends at its best feasible iterate (stages/offline/backends/stall.py).

The monitor on iterate sequences whose verdict is known by construction; the real IPOPT stopped by it on the small
problem, its returned point checked against the problem's own rows (not the callback's values)."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from configs import conf
from test_offline_starts import SMALL, keys, problem  # noqa: F401  (keys: a module fixture)

from swingopt.stages.offline.backends import get_backend
from swingopt.stages.offline.backends.common import FamilyCache, SolveOptions, worst_violation
from swingopt.stages.offline.backends.stall import StallMonitor

LOG = logging.getLogger("test")


def monitor(window=4, tol=1e-3, feas=1e-6):
    """Two rows 0 <= g <= 1, one variable bounded in [0, 2]."""
    return StallMonitor(window, tol, feas, np.zeros(2), np.ones(2), np.array([-np.inf, 0.0]), np.array([np.inf, 2.0]))


def step(m, f, viol=0.0, x=None):
    """One iterate with objective f whose worst row violation is ``viol`` (g[0] = 1 + viol)."""
    x = np.array([f, 1.0]) if x is None else x
    return m.update(x, f, np.array([1.0 + viol, 0.5]), np.array([f, f]), np.zeros(2))


def test_violation_counts_rows_and_bounds():
    m = monitor()
    assert m.violation(np.array([5.0, 1.0]), np.array([0.5, 0.5])) == 0.0
    assert m.violation(np.array([5.0, 1.0]), np.array([-0.25, 1.5])) == pytest.approx(0.5)
    assert m.violation(np.array([5.0, 2.75]), np.array([0.5, 0.5])) == pytest.approx(0.75)


def test_a_dithering_solve_stalls_after_the_window_at_its_best_feasible_iterate():
    """Objectives within 2e-4 of -10 (band 1e-3 x 10), violations jumping: the stall comes at the window's end and
    returns the lowest-objective iterate among the feasible ones, not the lowest overall (infeasible) one."""
    m = monitor(window=4)
    seq = [(-10.0000, 1e-4), (-10.0001, 1e-9), (-10.0002, 1e-5), (-10.00005, 0.0)]
    verdicts = [step(m, f, v) for f, v in seq]
    assert verdicts == [False, False, False, True] and m.stalled
    assert m.best is not None and m.best.iteration == 2 and m.best.objective == -10.0001 and m.best.violation <= 1e-6


def test_a_solve_still_improving_does_not_stall():
    m = monitor(window=4)
    assert not any(step(m, -10.0 - 0.01 * k) for k in range(20))  # 0.01 per iteration: the window spans 0.03 > 0.01


def test_no_feasible_iterate_no_stall():
    m = monitor(window=3)
    assert not any(step(m, -10.0, 1e-3) for _ in range(10)) and m.best is None


def test_a_feasible_point_worse_than_the_band_does_not_stall():
    """The solve left a feasible point for a better, still infeasible region: no stall until a feasible iterate there."""
    m = monitor(window=3)
    step(m, -9.0)  # feasible, 1.0 above the band that follows
    assert not any(step(m, -10.0, 1e-3) for _ in range(5))
    assert step(m, -10.0, 0.0) and m.best is not None and m.best.objective == -10.0


def test_window_below_two_is_refused():
    with pytest.raises(ValueError, match="stall window"):
        monitor(window=1)


def test_a_stopped_solve_returns_the_monitors_best_iterate_not_ipopts_last():
    from swingopt.stages.offline.backends.ipopt_casadi import outcome

    m = monitor(window=3)
    for f, v in [(-10.0, 0.0), (-10.0001, 1e-3), (-10.00002, 1e-4)]:
        step(m, f, v, x=np.array([f, 1.5]))
    assert m.stalled
    last = {"x": np.array([-10.00002, 1.5]), "lam_g": np.ones(2), "lam_x": np.ones(2)}
    x, lam_g, _, success, status = outcome(last, {"success": False, "return_status": "User_Requested_Stop"}, m)
    assert x.tolist() == [-10.0, 1.5] and lam_g.tolist() == [-10.0, -10.0] and success and "stalled" in status
    x, _, _, success, status = outcome(last, {"success": False, "return_status": "User_Requested_Stop"}, None)
    assert x.tolist() == [-10.00002, 1.5] and not success and status == "IPOPT (casadi) User_Requested_Stop"


def nlp_violation(prob, x):
    """Worst violation of every row of the problem at x, from the families themselves."""
    eq, ineq = FamilyCache(prob).get(x)
    viol, _ = worst_violation(eq, ineq)
    lo, hi = prob.settings.hit_time_bounds_s
    return max(viol, lo - x[-1], x[-1] - hi)


def test_ipopt_stopped_by_a_stall_returns_its_best_feasible_iterate(swing_model, keys):  # noqa: F811
    """The real IPOPT on the small problem: with a wide band the monitor stops it before it converges; the point it
    returns is feasible by the problem's own rows, its objective is the monitor's best, and the solve took fewer
    iterations than the unstalled one from the same start."""
    prob = problem(swing_model, keys, *SMALL)
    x0 = prob.start(1.6, LOG)
    backend = get_backend("casadi_ipopt")
    plain = backend.solve(prob, x0, SolveOptions(300, 1e-6, None, 10**6))
    stalled = backend.solve(prob, x0, SolveOptions(300, 1e-6, None, 10**6, stall_iterations=3, stall_tolerance=0.5))
    assert plain.success and "stalled" not in plain.status
    assert stalled.success and "stalled" in stalled.status, stalled.status
    assert stalled.iterations < plain.iterations
    assert nlp_violation(prob, stalled.x) <= 1e-6
    f, _ = prob.objective(stalled.x)
    f_opt, _ = prob.objective(plain.x)
    assert f_opt - 1e-6 <= f <= f_opt + 0.5 * abs(f_opt)  # no better than the optimum, within the band of it


def test_the_stall_keys_reach_the_solves():
    off = conf("offline.stall_iterations=25", "offline.stall_tolerance=1e-5").offline
    assert (off.stall_iterations, off.stall_tolerance) == (25, 1e-5)
