"""Issue 10's options of the offline NLP: the Bernstein hull of Eq. 12, row screening, starts (a solved swing, perturbed
starts, the best of several).

The hull is checked against the curve itself (LP vertices of the linear rows, sampled at 1 kHz), the screening against the
families' own values, the starts against the problem's own equalities and an independent single-start solve.
"""

from __future__ import annotations

import logging

import numpy as np
import pytest
import torch
from configs import conf
from scipy.optimize import linprog

from swingopt.stages.keypose.stage import solve_key_poses
from swingopt.stages.offline.artefact import spline_message
from swingopt.stages.offline.backends.sparse import SparseNLP
from swingopt.stages.offline.families.collision import Collision
from swingopt.stages.offline.families.limits import JointPosition, JointVelocity
from swingopt.stages.offline.problem import build_problem
from swingopt.stages.offline.stage import solve
from swingopt.stages.offline.starts import onto_hit_pose, perturbed_starts, solve_offline, spline_start

LOG = logging.getLogger("test")
LOOSE_CHECK = ("offline.max_sole_drift_m=5e-3", "offline.max_sole_drift_rad=1e-2")
"""The dense check's sole allowance above SMALL's 1 mm band (at 5 Hz the drift between grid times reaches ~2 mm)."""
SMALL = ("offline=paper",
    "offline.n_ctrl=11", "offline.grid_rate_hz=5", "offline.zmp=false", "offline.collision=false", "offline.sole_band_m=1e-3",
         "offline.sole_band_rad=2e-3", "offline.refinements=1")


@pytest.fixture(scope="module")
def keys(swing_model):
    _, soles, solved = solve_key_poses(conf().keypose, swing_model)
    return np.stack([s.q for s in solved]), soles


def problem(swing_model, keys, *overrides):
    key_q, soles = keys
    return build_problem(swing_model, key_q, soles, conf(*overrides).offline)


def linear_rows(prob):
    """(A, b) of the limit families: A x + b >= 0."""
    fams = [prob.family_of(JointPosition), prob.family_of(JointVelocity)]
    return np.vstack([f.a for f in fams]), np.concatenate([f.b for f in fams])


def test_bernstein_hull_keeps_every_admitted_swing_within_the_limits(swing_model, keys):
    """LP vertices of the Bernstein rows (random directions, t_h fixed) are curves within the limits at 1 kHz, and
    some of them break the plain control-point rows: the hull is looser than Eq. 12's, yet still for all t."""
    prob = problem(swing_model, keys, "offline.hull=bernstein", "offline.n_ctrl=11")
    plain = problem(swing_model, keys, "offline.n_ctrl=11")
    a, b = linear_rows(prob)
    a_p, b_p = linear_rows(plain)
    assert np.all(np.abs(a).max(1) > 0)  # points that Eq. 10 fixes are not rows
    lim = prob.km.limits
    rng = np.random.default_rng(3)
    broke_plain = 0
    for _ in range(4):
        c = rng.standard_normal(prob.n_x)
        c[-1] = 0.0
        res = linprog(c, A_ub=-a, b_ub=b, bounds=[(-50, 50)] * prob.nz + [(1.6, 1.6)], method="highs")
        assert res.status == 0, res.message
        swing = prob.dense_swing(res.x, 1000.0)
        qj, vj = swing.q[:, 6:].numpy(), swing.qd[:, 6:].numpy()
        assert qj.min(0).min() >= -10 and np.all(qj >= lim.lower - 1e-7) and np.all(qj <= lim.upper + 1e-7)
        assert np.all(np.abs(vj) <= lim.velocity + 1e-7)
        broke_plain += int((a_p @ res.x + b_p).min() < -1e-3)
    assert broke_plain > 0


def test_bernstein_hull_admits_every_plain_swing(swing_model, keys):
    """Every point the control-point rows admit also meets the Bernstein rows (they are convex combinations)."""
    prob = problem(swing_model, keys, "offline.hull=bernstein", "offline.n_ctrl=11")
    plain = problem(swing_model, keys, "offline.n_ctrl=11")
    a, b = linear_rows(prob)
    a_p, b_p = linear_rows(plain)
    rng = np.random.default_rng(4)
    for _ in range(4):
        c = rng.standard_normal(prob.n_x)
        res = linprog(c, A_ub=-a_p, b_ub=b_p, bounds=[(-50, 50)] * prob.nz + [(1.6, 1.6)], method="highs")
        assert res.status == 0
        assert (a @ res.x + b).min() >= -1e-9


def test_screened_rows_are_the_far_ones_at_the_start(swing_model, keys):
    """``offline.collision_screen_m``: a solve's NLP holds exactly the collision rows within the screen at its start
    (the family's own values), and a start where a screened row is near brings it back."""
    prob = problem(swing_model, keys, "offline.grid_rate_hz=5", "offline.zmp=false", "offline.collision_screen_m=0.1")
    x0 = prob.start(1.6, LOG)
    coll = prob.family_of(Collision)
    values = coll.values(x0)
    nlp = SparseNLP(prob, x0, 10**9)
    kept = [k for k in nlp.row_keys if k[0] == "collision"]
    assert len(kept) == int((values <= 0.1).sum()) > 0 and nlp.n_screened == int((values > 0.1).sum()) > 0
    coll.screen = None
    assert sum(k[0] == "collision" for k in SparseNLP(prob, x0, 10**9).row_keys) == len(values)
    coll.screen = float(np.sort(values)[-1]) - 1e-9  # every row but the farthest
    assert SparseNLP(prob, x0, 10**9).n_screened == 1


@pytest.mark.parametrize("screen_start", [False, True])
def test_a_solve_from_the_start_holds_every_collision_row_and_still_screens_the_zmp(swing_model, keys, screen_start):
    """:attr:`SwingProblem.from_start` (the band schedule, a restart) with ``offline.collision_screen_start: false``
    (paper_cwc): the collision rows are not screened there (the arms move by decimetres from the start swing), the
    ZMP edge rows still are; outside it both screens apply again. With ``true`` (paper) the screen applies there too."""
    from swingopt.stages.offline.exchange import from_start
    from swingopt.stages.offline.families.zmp import Zmp

    prob = problem(swing_model, keys, "offline.grid_rate_hz=5", "offline.collision_screen_m=0.1", "offline.zmp_screen_m=0.03",
                   f"offline.collision_screen_start={str(screen_start).lower()}")
    x0 = prob.start(1.6, LOG)
    coll, zmp = prob.family_of(Collision), prob.family_of(Zmp)
    assert coll is not None and zmp is not None
    n_coll, zmp_values = len(coll.values(x0)), zmp.values(x0)
    n_zmp_near = int((zmp_values <= 0.03).sum())
    assert 0 < n_zmp_near < len(zmp_values)

    def kept(nlp: SparseNLP, name: str) -> int:
        return sum(k[0] == name for k in nlp.row_keys)

    with from_start(prob):
        cold = SparseNLP(prob, x0, 10**9)
    warm = SparseNLP(prob, x0, 10**9)
    n_near = int((coll.values(x0) <= 0.1).sum())
    assert kept(cold, "collision") == (n_near if screen_start else n_coll) and kept(cold, "zmp") == n_zmp_near
    assert kept(warm, "collision") == n_near < n_coll and kept(warm, "zmp") == n_zmp_near
    assert not prob.from_start


def test_a_solved_swing_starts_where_it_ended(swing_model, keys):
    """x -> /offline/spline -> start is the identity when the key poses are the same."""
    prob = problem(swing_model, keys, *SMALL)
    x = prob.start(1.5, LOG) + 1e-3 * np.random.default_rng(0).standard_normal(prob.n_x)
    x = onto_hit_pose(prob, x)
    back = spline_start(prob, spline_message(prob, x))
    assert np.max(np.abs(back - x)) < 1e-10


def test_a_moved_hit_pose_is_met_by_the_start(swing_model, keys):
    """A neighbour's start meets this problem's hitting key pose and Eq. 10's ends exactly (least-jerk change)."""
    key_q, soles = keys
    prob = problem(swing_model, keys, *SMALL)
    x = prob.start(1.5, LOG)
    moved = key_q.copy()
    moved[1, 6 + prob.km.joint_names.index("RARM_JOINT1")] += 0.05
    other = build_problem(swing_model, moved, soles, conf(*SMALL).offline)
    start = spline_start(other, spline_message(prob, x))
    assert np.max(np.abs(other.equalities(start).values)) < 1e-10
    assert np.max(np.abs(prob.equalities(start).values)) == pytest.approx(0.05, rel=1e-9)
    p = other.control_points(start)
    ends = other.spline.evaluate(p, torch.tensor([0.0, other.spline.duration], dtype=torch.float64))
    assert np.allclose(ends.numpy(), moved[[0, 2]], atol=1e-12)


def test_perturbed_starts_are_seeded_and_spread(swing_model, keys):
    prob = problem(swing_model, keys, *SMALL, "offline.starts=5", "offline.start_hit_time_spread_s=0.1", "offline.start_seed=7")
    off = conf(*SMALL, "offline.starts=5", "offline.start_hit_time_spread_s=0.1", "offline.start_seed=7").offline
    a, b = perturbed_starts(prob, off, None), perturbed_starts(prob, off, None)
    assert len(a) == 5 and all(np.array_equal(u, v) for u, v in zip(a, b))
    assert np.array_equal(a[0], prob.warm_start(off.hit_time_init_s))
    t_h = np.array([x[-1] for x in a[1:]])
    assert np.all(np.abs(t_h - off.hit_time_init_s) <= 0.1) and np.ptp(t_h) > 0.01
    lim = prob.km.limits
    dz = (a[1] - prob.warm_start(t_h[0]))[: prob.nz].reshape(prob.elim.n_free, prob.K)
    assert np.all(dz[:, :6] == 0) and 0.01 < np.std(dz[:, 6:] / (lim.upper - lim.lower)) < 0.1


@pytest.mark.slow
def test_the_best_verified_start_is_kept(swing_model, keys):
    """Three starts: start 0 is the stage's single solve (same objective), the kept one has the lowest verified objective."""
    key_q, soles = keys
    off = conf(*SMALL, *LOOSE_CHECK, "offline.starts=3", "offline.start_seed=1").offline
    result = solve_offline(swing_model, key_q, soles, off, LOG)
    runs = result.starts.runs
    assert len(runs) == 3 and [r.index for r in runs] == [0, 1, 2]
    verified = [r for r in runs if r.verified]
    assert verified and result.starts.kept == min(verified, key=lambda r: r.objective).index
    assert result.problem.objective_value(result.solution.x) == pytest.approx(min(r.objective for r in verified), abs=1e-12)
    single = build_problem(swing_model, key_q, soles, conf(*SMALL, *LOOSE_CHECK).offline)
    x = solve(single, conf(*SMALL, *LOOSE_CHECK).offline, LOG).x
    assert runs[0].objective == pytest.approx(single.objective_value(x), rel=1e-9)


@pytest.mark.slow
def test_parallel_starts_give_the_sequential_spread_and_report_each_start(swing_model, keys, caplog):
    """offline.start_jobs = 2: the same starts (seeded) in two processes reach the sequential run's optima, listed by
    index, and each finished start is logged as it finishes (the progress of a multi-start)."""
    key_q, soles = keys
    settings = (*SMALL, *LOOSE_CHECK, "offline.starts=3", "offline.start_seed=1")
    with caplog.at_level(logging.INFO, logger=LOG.name):
        parallel = solve_offline(swing_model, key_q, soles, conf(*settings, "offline.start_jobs=2").offline, LOG)
    done = [r.getMessage() for r in caplog.records if " done, " in r.getMessage()]
    assert len(done) == 3 and {m.split(" done, ")[1].split(":")[0] for m in done} == {"1 of 3", "2 of 3", "3 of 3"}
    sequential = solve_offline(swing_model, key_q, soles, conf(*settings).offline, LOG)
    assert [r.index for r in parallel.starts.runs] == [0, 1, 2]
    for p, s in zip(parallel.starts.runs, sequential.starts.runs):
        assert p.objective == pytest.approx(s.objective, rel=1e-9) and p.verified == s.verified
    assert parallel.starts.kept == sequential.starts.kept


@pytest.mark.parametrize(("max_failed", "expected_rounds"), [("2", 2), ("null", 5)])
def test_the_exchange_ends_after_max_failed_rounds_re_solves_without_success(swing_model, keys, max_failed, expected_rounds):
    """Every solve stops at its one IPOPT iteration (the real backend: Maximum_Iterations_Exceeded, no success) and the
    dense check keeps finding violations: with offline.max_failed_rounds=2 the exchange ends after 2 such re-solves,
    with null it runs every one of offline.refinements (5)."""
    from swingopt.stages.offline.backends import get_backend
    from swingopt.stages.offline.exchange import solve_with_exchange

    overrides = (*SMALL, "offline.max_iterations=1", "offline.refinements=5", "offline.verify_rate_hz=50",
                 f"offline.max_failed_rounds={max_failed}", "offline.progress=false")
    prob, off = problem(swing_model, keys, *overrides), conf(*overrides).offline
    solution = solve_with_exchange(prob, off, LOG, get_backend(off.solver), get_backend(off.refine_solver))
    assert len(solution.results) == 1 + expected_rounds
    assert not any(r.success for r in solution.results) and all(r.iterations == 1 for r in solution.results)
    assert len(solution.warnings) == 1 + expected_rounds


def test_the_exchange_state_survives_its_message_onto_a_fresh_problem(swing_model, keys):
    """problem_state -> /offline/exchange's message -> JSON -> a fresh problem of the same swing: the same grid times per
    family, the same held rows, the same joined pairs (and so the same grids the families evaluate on)."""
    from swingopt.pipeline.messages import from_json, to_json
    from swingopt.stages.offline.families.contact import MarginFamily
    from swingopt.stages.offline.messages import ExchangeGrid
    from swingopt.stages.offline.starts import apply_state, exchange_message, exchange_state, problem_state

    key_q, soles = keys
    off = conf("offline=paper_cwc", "offline.grid_rate_hz=5.0", "offline.verify_rate_hz=100").offline
    prob = build_problem(swing_model, key_q, soles, off)
    prob.start(1.6, LOG)  # the pool pairs near the start swing join
    prob.refine_grid([0.333, 1.111], "zmp")
    prob.refine_grid([0.777], "collision")
    contact = next(f for f in prob.families if isinstance(f, MarginFamily))
    contact.active_rows = np.array([0, 3, 5])
    before = problem_state(prob)
    assert before["pairs"]["collision"], "no pool pair joined at the start: the pair part is not exercised"
    message = from_json(ExchangeGrid, to_json(exchange_message(before)), "test")
    fresh = build_problem(swing_model, key_q, soles, off)
    apply_state(fresh, exchange_state(message))
    after = problem_state(fresh)
    assert {k: v.tolist() for k, v in after["refined"].items()} == {k: v.tolist() for k, v in before["refined"].items()}
    assert after["rows"][contact.name].tolist() == [0, 3, 5]
    assert after["pairs"] == before["pairs"]
    for name in ("zmp", "collision"):
        assert fresh.family_grid(name)[0].tolist() == prob.family_grid(name)[0].tolist()


@pytest.mark.parametrize("warm_exchange", [True, False])
def test_a_warm_cell_starts_in_its_neighbours_exchange_state(swing_model, keys, warm_exchange):
    """solve_offline with a neighbour's exchange state: every start's problem holds its grid times (the real IPOPT at one
    iteration, no exchange round, so nothing else adds any); patterns.warm_exchange=false passes none."""
    from swingopt.stages.offline.messages import ExchangeFamily, ExchangeGrid
    from swingopt.stages.patterns.solve import Start, cell_exchange

    key_q, soles = keys
    grid = ExchangeGrid([ExchangeFamily("sole", [0.123, 0.456], None, [])])
    c = conf(*SMALL, "offline.max_iterations=1", "offline.refinements=0", "offline.progress=false",
             f"patterns.warm_exchange={str(warm_exchange).lower()}")
    start = Start(0, spline_message(problem(swing_model, keys, *SMALL), problem(swing_model, keys, *SMALL).warm_start(1.6)), grid)
    exchange = cell_exchange(start, c.patterns)
    assert (exchange is grid) is warm_exchange and cell_exchange(None, c.patterns) is None
    result = solve_offline(swing_model, key_q, soles, c.offline, LOG, None, exchange)
    refined = result.problem.refined.get("sole")
    assert (None if refined is None else sorted(refined.tolist())) == ([0.123, 0.456] if warm_exchange else None)
