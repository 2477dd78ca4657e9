"""Eq. 13 beyond the listed pairs (``offline.collision_scope=all``): the capsule bound, the pool and the discovery.

The independent reference is PyBullet's own box distance (:class:`BoxPairDistances` queried for every pair and time).
"""

from __future__ import annotations

import logging

import numpy as np
import pytest
import torch
from configs import conf

from swingopt.pipeline.config import compose
from swingopt.pipeline.errors import ConfigError
from swingopt.robots.box_bound import BoxDistanceBound
from swingopt.robots.box_distance import BoxPairDistances
from swingopt.robots.link_pairs import candidate_pairs
from swingopt.stages.keypose.stage import solve_key_poses
from swingopt.stages.offline.artefact import collision_pairs_message
from swingopt.stages.offline.families.base import DenseSwing
from swingopt.stages.offline.families.collision import COLLISION_TOL_M, Collision
from swingopt.stages.offline.problem import build_problem
from swingopt.stages.offline.starts import apply_state, problem_state

LOG = logging.getLogger("test")
POOLED = "CHEST_LINK2-LARM_LINK7"
"""A pair robot.yaml does not list: the left wrist folded into the chest (LARM_JOINT4 at 2.5 rad in the hitting pose)."""


@pytest.fixture(scope="module")
def keys(swing_model):
    _, soles, solved = solve_key_poses(conf().keypose, swing_model)
    return np.stack([s.q for s in solved]), soles


def _configurations(swing_model, keys: np.ndarray, n: int = 40, seed: int = 3) -> np.ndarray:
    """The key poses and ``n`` random blends of them with joint noise (0.3 rad): close and far pairs alike."""
    rng = np.random.default_rng(seed)
    w = rng.dirichlet(np.ones(3), n)
    q = w @ keys
    q[:, 6:] += 0.3 * rng.standard_normal((n, q.shape[1] - 6))
    return np.concatenate([keys, q])


@pytest.mark.parametrize("softness_m", [0.0, 0.005])
def test_the_capsule_bound_never_exceeds_the_pybullet_box_distance(swing_model, keys, softness_m):
    """For every candidate pair and configuration: bound <= PyBullet's (soft) box distance, and the bound rules the far
    pairs out (> 95 % of the entries over 20 cm apart bound above 5 cm: a bound of -inf everywhere passes the first
    check, not this one)."""
    pairs = candidate_pairs(swing_model)
    q = torch.as_tensor(_configurations(swing_model, keys[0]))
    bound = BoxDistanceBound(swing_model.kinematics, swing_model.urdf, pairs, softness_m=softness_m)(q).numpy()
    exact = BoxPairDistances(swing_model.kinematics, swing_model.urdf, pairs, query_distance_m=10.0, softness_m=softness_m)(q).numpy()
    assert bound.shape == exact.shape == (len(q), len(pairs))
    assert np.all(bound <= exact + 1e-9), float((bound - exact).max())
    far = exact > 0.2
    assert far.sum() > 1000 and (bound[far] > 0.05).mean() > 0.95 and np.isfinite(bound).all()


def test_the_pool_holds_the_other_candidate_pairs_with_their_key_pose_margins(swing_model, keys):
    """The pool is every candidate pair not listed and not touching in a key pose; a pooled pair's margin is epsilon_c
    or its key-pose distance where that is less; the key-pose-touching pairs are the ones validation leaves out."""
    key_q, soles = keys
    off = conf("offline=paper", "offline.grid_rate_hz=5.0").offline
    fam = next(f for f in build_problem(swing_model, key_q, soles, off).families if isinstance(f, Collision))
    pool = fam.pool
    listed = {frozenset(p) for p in swing_model.desc.collision_pairs}
    cand = {frozenset(p) for p in candidate_pairs(swing_model)}
    assert {frozenset(p) for p in pool.pairs} | {frozenset(p) for p in pool.touching} == cand - listed
    assert {"-".join(p) for p in pool.touching} == {"CHEST_LINK2-RARM_LINK3", "RARM_LINK2-RARM_LINK5"}
    d = BoxPairDistances(swing_model.kinematics, swing_model.urdf, pool.pairs, softness_m=off.collision_softness_m)
    key_d = d(torch.as_tensor(key_q)).numpy().min(0)
    assert np.allclose(pool.margins_m, np.minimum(off.collision_margin_m, key_d))
    assert (pool.margins_m < off.collision_margin_m).any() and (pool.margins_m > 0).all()
    scope_off = conf("offline=paper", "offline.grid_rate_hz=5.0", "offline.collision_scope=listed").offline
    listed_fam = next(f for f in build_problem(swing_model, key_q, soles, scope_off).families if isinstance(f, Collision))
    assert listed_fam.pool is None


def _swing(key_q: np.ndarray, fold: int, joint: int) -> DenseSwing:
    """A dense 'swing' through the key poses whose rows ``fold`` have ``joint`` at 2.5 rad (the left wrist in the chest)."""
    q = np.repeat(key_q[1:2], 30, 0)
    q[fold, joint] = 2.5
    t = torch.linspace(0.0, 1.0, len(q), dtype=torch.float64)
    qt = torch.as_tensor(q)
    return DenseSwing(t, qt, torch.zeros_like(qt), torch.zeros_like(qt), 0.5, qt[0])


def test_a_pooled_pair_within_its_margin_fails_the_dense_check_and_joins_the_nlp(swing_model, keys):
    """The dense margin covers the pool (worst: the folded wrist against the chest, at the folded time); the exchange's
    trigger fires there; discover() moves the pair into the NLP with its margin, so its rows and the margin table follow,
    and the pool clearance equals PyBullet's box clearance wherever that is within the tolerance."""
    key_q, soles = keys
    off = conf("offline=paper", "offline.grid_rate_hz=5.0").offline
    prob = build_problem(swing_model, key_q, soles, off)
    fam = next(f for f in prob.families if isinstance(f, Collision))
    swing = _swing(key_q, 17, swing_model.kinematics.index("LARM_JOINT4"))
    x = prob.start(1.6, LOG)
    n_listed, n_rows = len(fam.pairs.names), len(fam.rows(x).values)
    (margin,) = fam.margins(swing)
    assert not margin.ok and margin.where == POOLED and margin.time_s == pytest.approx(float(swing.t[17]))
    trigger = fam.exchange_margin(swing, off.refine_trigger)
    assert trigger[17] < 0 and (np.delete(trigger, 17) > 0).all()
    full = BoxPairDistances(swing_model.kinematics, swing_model.urdf, fam.pool.pairs, query_distance_m=10.0,
                            softness_m=off.collision_softness_m)
    exact = full(swing.q).numpy() - fam.pool.margins_m
    pooled = fam.pool.clearance(swing)
    near = exact < COLLISION_TOL_M
    assert near.any() and np.allclose(pooled[near], exact[near]) and np.all(pooled[~near] >= COLLISION_TOL_M - 1e-12)
    assert np.all(pooled <= exact + 1e-9)
    expected = [n for n, c in zip(fam.pool.names, exact.min(0)) if c < -off.refine_trigger * COLLISION_TOL_M]
    expected_margins = fam.pool.margins_m[[fam.pool.names.index(n) for n in expected]]
    assert POOLED in expected and len(expected) < 10
    depth = {n: c + m for n, c, m in zip(fam.pool.names, exact.min(0), fam.pool.margins_m)}  # PyBullet's distance [m]
    joined = fam.discover(swing, off.refine_trigger)
    assert [j.split(" ")[0] for j in joined] == expected
    assert depth[POOLED] < 0.0 and fam.crossed  # the folded wrist is inside the chest: the exchange re-solves from the start
    assert fam.pairs.names[n_listed:] == expected and not set(expected) & set(fam.pool.names)
    assert np.array_equal(fam.margins_m[n_listed:], expected_margins) and len(fam.margins_m) == len(fam.pairs.names)
    assert len(fam.rows(x).values) == n_rows // n_listed * (n_listed + len(expected))
    (after,) = fam.margins(swing)
    assert after.where == POOLED and after.worst_margin == pytest.approx(margin.worst_margin)
    assert fam.discover(swing, off.refine_trigger) == [] and not fam.crossed
    # a fresh problem of the same swing (the main process after a start solved in a worker) takes the joined pairs
    fresh = build_problem(swing_model, key_q, soles, off)
    apply_state(fresh, problem_state(prob))
    again = next(f for f in fresh.families if isinstance(f, Collision))
    assert again.pairs.names == fam.pairs.names and again.sources == fam.sources and "exchange" in again.sources
    assert np.array_equal(again.margins_m, fam.margins_m) and again.pool.names == fam.pool.names
    record = collision_pairs_message(fresh, off)
    assert [p.name for p in record.pairs] == fam.pairs.names and record.pooled == len(fam.pool.names) and record.scope == "all"


def test_the_pairs_the_start_swing_brings_near_join_before_the_first_solve(swing_model, keys):
    """start(): exactly the pool pairs within offline.collision_screen_m of their margin on the start swing's dense grid
    join (PyBullet's distances on every pair and time decide independently); the others stay pooled."""
    key_q, soles = keys
    off = conf("offline=paper", "offline.grid_rate_hz=5.0", "offline.verify_rate_hz=100").offline
    prob = build_problem(swing_model, key_q, soles, off)
    fam = next(f for f in prob.families if isinstance(f, Collision))
    x0 = prob.warm_start(1.6)
    pool, margins = list(fam.pool.pairs), fam.pool.margins_m.copy()
    swing = prob.dense_swing(x0, off.verify_rate_hz)
    d = BoxPairDistances(swing_model.kinematics, swing_model.urdf, pool, query_distance_m=10.0, softness_m=off.collision_softness_m)
    near = {f"{a}-{b}" for (a, b), c in zip(pool, (d(swing.q).numpy() - margins).min(0)) if c < off.collision_screen_m}
    n_listed = len(fam.pairs.names)
    prob.start(1.6, LOG)
    assert near and set(fam.pairs.names[n_listed:]) == near and not near & set(fam.pool.names)
    assert len(fam.pool.names) == len(pool) - len(near)


def test_collision_scope_all_needs_the_box_geometry():
    with pytest.raises(ConfigError, match=r"offline\.collision_scope.*'listed' with offline\.collision_geometry=capsules"):
        compose(["offline.collision_geometry=capsules"])
    assert conf("offline.collision_geometry=capsules", "offline.collision_scope=listed").offline.collision_scope == "listed"


def test_an_exchange_round_through_a_joining_pair_re_solves_from_the_start_swing(swing_model, keys, monkeypatch):
    """A converged point whose dense swing has the left wrist inside the chest (a pooled pair, PyBullet distance < 0):
    the pair joins and the re-solve starts from the start swing, not from that point (the real IPOPT backend, one
    iteration; the solve's starting point recorded on its way in)."""
    from swingopt.stages.offline.backends import get_backend
    from swingopt.stages.offline.backends.common import SolveResult
    from swingopt.stages.offline.exchange import Solution, exchange_round

    key_q, soles = keys
    off = conf("offline=paper", "offline.grid_rate_hz=5.0", "offline.max_iterations=1", "offline.progress=false").offline
    prob = build_problem(swing_model, key_q, soles, off)
    start = prob.start(1.6, LOG)
    point = start + 1e-3  # "the converged point" (its dense swing is the crafted one below)
    folded = _swing(key_q, 17, swing_model.kinematics.index("LARM_JOINT4"))
    monkeypatch.setattr(prob, "dense_swing", lambda x, rate_hz: folded)
    backend, seen = get_backend("casadi_ipopt"), []
    real = backend.solve
    monkeypatch.setattr(backend, "solve", lambda problem, x0, *a, **k: seen.append((np.array(x0), problem.from_start)) or
                        real(problem, x0, *a, **k))
    solution = Solution(point.copy(), start.copy(), [SolveResult("casadi_ipopt", point, True, "converged", 10, 1.0)])
    assert exchange_round(prob, off, LOG, backend, solution, 1)
    fam = next(f for f in prob.families if isinstance(f, Collision))
    assert POOLED in fam.pairs.names and fam.crossed
    assert len(seen) == 1 and np.array_equal(seen[0][0], start)
    assert seen[0][1] and not prob.from_start  # the restart ran as a solve from the start (offline.collision_screen_start)


@pytest.mark.parametrize(("scope", "screen"), [("all", "0.05"), ("listed", "null")])
def test_the_held_pairs_dense_check_queries_pybullet_only_where_it_decides(swing_model, keys, scope, screen):
    """The NLP's pairs on the dense grid: PyBullet only where the capsule bound's clearance is within
    offline.collision_screen_m + the tolerance or below the worst exact clearance. The margin table's worst entry, its
    pair and time, and the exchange trigger wherever it is within that reach are PyBullet's own (every pair and time
    queried independently); every other entry is a lower bound at least the reach; far fewer queries than entries.
    With no screen (the reach is the tolerance, and no listed pair comes that near) the worst is still exact."""
    key_q, soles = keys
    off = conf("offline=paper", "offline.grid_rate_hz=5.0", f"offline.collision_scope={scope}",
               f"offline.collision_screen_m={screen}").offline
    prob = build_problem(swing_model, key_q, soles, off)
    fam = next(f for f in prob.families if isinstance(f, Collision))
    swing = prob.dense_swing(prob.warm_start(1.6), 200.0)
    names, n_held = list(fam.pairs.names), len(fam.pairs.names)
    ref = BoxPairDistances(swing_model.kinematics, swing_model.urdf, list(fam.pairs.pairs), query_distance_m=10.0,
                           softness_m=off.collision_softness_m)
    exact = ref(swing.q).numpy() - fam.margins_m
    queried = []
    real = fam.pairs._closest

    def counted(q, needed=None):
        queried.append(q.shape[0] * n_held if needed is None else int(needed.sum()))
        return real(q, needed)

    fam.pairs._closest = counted
    held = fam._dense(swing)[0][:, :n_held]
    reach = (off.collision_screen_m or 0.0) + COLLISION_TOL_M
    worst = np.unravel_index(int(np.argmin(exact)), exact.shape)
    assert held[worst] == pytest.approx(exact[worst], abs=1e-12) and held.min() == pytest.approx(exact.min(), abs=1e-12)
    near = exact < reach
    assert np.allclose(held[near], exact[near], atol=1e-12) and np.all(held <= exact + 1e-9)
    assert np.all((held >= reach - 1e-12) | np.isclose(held, exact, atol=1e-12))
    assert 0 < sum(queried) < 0.5 * exact.size, (sum(queried), exact.size)
    if fam.pool is None:  # the margin table and the trigger on the held pairs alone
        (margin,) = fam.margins(swing)
        assert (margin.where, margin.time_s) == (names[worst[1]], pytest.approx(float(swing.t[worst[0]])))
        trigger = fam.exchange_margin(swing, off.refine_trigger)
        low = exact.min(1) < reach
        assert np.allclose(trigger[low], exact.min(1)[low] + off.refine_trigger * COLLISION_TOL_M, atol=1e-12)
    else:
        assert not near.all() and near.any()
    n_before = len(queried)
    fam.margins(prob.dense_swing(prob.warm_start(1.6), 200.0))  # the same x and rate: the same swing, no new query
    assert len(queried) == n_before


def test_the_worst_held_clearance_is_exact_even_where_no_bound_comes_within_the_reach(swing_model, keys):
    """A tight bound (PyBullet's distance less 1 mm, a valid lower bound) on a swing held in the hitting key pose, where
    every listed pair is centimetres clear: no entry is within the reach (the tolerance, no screen), so the bound alone
    would report every entry 1 mm low; the second pass queries the entries below the worst exact one (here: all), and
    the worst margin is PyBullet's."""
    key_q, soles = keys
    off = conf("offline=paper", "offline.grid_rate_hz=5.0", "offline.collision_scope=listed", "offline.collision_screen_m=null").offline
    prob = build_problem(swing_model, key_q, soles, off)
    fam = next(f for f in prob.families if isinstance(f, Collision))
    q = torch.as_tensor(np.repeat(key_q[1:2], 5, 0))
    swing = DenseSwing(torch.linspace(0.0, 1.0, 5, dtype=torch.float64), q, torch.zeros_like(q), torch.zeros_like(q), 0.5, q[0])
    ref = BoxPairDistances(swing_model.kinematics, swing_model.urdf, list(fam.pairs.pairs), query_distance_m=10.0,
                           softness_m=off.collision_softness_m)
    exact = ref(swing.q).numpy() - fam.margins_m
    assert exact.min() > 10 * COLLISION_TOL_M

    class Tight:
        pairs = list(fam.pairs.pairs)

        def __call__(self, q):
            return torch.as_tensor(ref(q).numpy() - 1e-3)

    fam._held_bound = Tight()
    (margin,) = fam.margins(swing)
    assert margin.worst_margin == pytest.approx(exact.min(), abs=1e-12) and margin.ok
