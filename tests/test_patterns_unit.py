"""The pattern grid and the accuracy Monte Carlo without a solve or a PyBullet run: bad input (issue 13's list, each
naming the key and the allowed values), the grid's geometry and solve order, the paper's cell rule, the draws, the
Wilson intervals, the card's stage order."""

from __future__ import annotations

import numpy as np
import pytest
from accuracy_fixtures import make_pattern
from configs import conf

from swingopt.pipeline.errors import ConfigError
from swingopt.pipeline.registry import Registry, load_registry
from swingopt.pipeline.runner import plan
from swingopt.pipeline.stage import Stage
from swingopt.stages.accuracy.analysis import largest_box, wilson
from swingopt.stages.accuracy.sampling import draws
from swingopt.stages.accuracy.stage import check_times
from swingopt.stages.accuracy.target import ConvergingTarget
from swingopt.stages.patterns import checkpoint
from swingopt.stages.patterns.cell_size import AXES, PAPER_WORST_RATES_M_S
from swingopt.stages.patterns.grid import PatternGrid

T_H = 1.596


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("override", "key", "allowed"),
    [
        ("patterns.cell_m=[0,0.17]", "patterns.cell_m", "0 < x <= 1"),
        ("patterns.cell_m=[0.05,-0.17]", "patterns.cell_m", "0 < x <= 1"),
        ("patterns.shape=[4,5]", "patterns.shape", "odd integers"),
        ("patterns.shape=[5,2]", "patterns.shape", "odd integers"),
        ("patterns.shape=[0,3]", "patterns.shape", "1 <= x <= 15"),
        ("accuracy.runs=-1", "accuracy.runs", "0 <= x"),
        ("accuracy.lead_runs=-5", "accuracy.lead_runs", "0 <= x"),
        ("accuracy.lead_time_s=0", "accuracy.lead_time_s", "0 < x"),
        ("accuracy.lead_times_s=[0.1,-0.2]", "accuracy.lead_times_s", "0 < x"),
        ("accuracy.methods=[paper,qp]", "accuracy.methods", "'paper', 'balance'"),
    ],
)
def test_bad_config_names_key_and_allowed_values(override, key, allowed):
    with pytest.raises(ConfigError) as e:
        conf(override)
    assert f"'{key}'" in str(e.value) and allowed in str(e.value)


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("accuracy.lead_time_s=1.6", "accuracy.lead_time_s"),
        ("accuracy.lead_time_s=5.0", "accuracy.lead_time_s"),
        ("accuracy.lead_times_s=[0.1,1.596]", "accuracy.lead_times_s[1]"),
    ],
)
def test_lead_time_outside_zero_to_hit_time(override, key):
    """A lead time is in (0, t_h) of the library's swing: the upper end needs the artefact (checked before anything is written)."""
    with pytest.raises(ConfigError) as e:
        check_times(conf(override), T_H)
    assert f"'{key}'" in str(e.value) and "(0, 1.5960) s" in str(e.value)
    check_times(conf("accuracy.lead_time_s=1.5"), T_H)  # inside: no error


# --------------------------------------------------------------------------- the grid


def grid(shape=(5, 5), cell=(0.05, 0.17)) -> PatternGrid:
    return PatternGrid(np.array([0.7, 0.7, 0.6]), np.array([0.0, 1.0, 0.0]), cell, shape)


def test_cells_tile_the_plane_around_the_base_hitting_point():
    g = grid()
    assert g.centre_index == 12 and np.allclose(g.target(12), [0.7, 0.7, 0.6])
    assert np.allclose(g.target(g.index(4, 0)), [0.7 + 2 * 0.05, 0.7, 0.6 - 2 * 0.17])
    for i in range(g.size):
        cx, cz = g.bounds(i)
        assert cx[1] - cx[0] == pytest.approx(0.05) and cz[1] - cz[0] == pytest.approx(0.17)
        assert g.cell_of(g.offset(i)) == (i, True)
    # a border point belongs to the cell on its positive side; beyond the grid: clamped, flagged outside
    assert g.cell_of(np.array([0.025, 0.0])) == (13, True)
    assert g.cell_of(np.array([0.0249, 0.0])) == (12, True)
    assert g.cell_of(np.array([0.2, -1.0])) == (g.index(4, 0), False)
    assert np.allclose(g.in_cell(np.array([0.0125, -0.085]), 12), [0.25, -0.5])


def test_waves_start_every_cell_from_a_solved_neighbour():
    g = grid()
    waves = g.waves()
    assert [len(w) for w in waves] == [1, 4, 8, 8, 4] and sorted(sum(waves, [])) == list(range(25))
    solved = set(waves[0])
    for w in waves[1:]:
        for i in w:
            nearest = g.nearest(i, solved)
            assert nearest in g.neighbours(i), (i, nearest)  # a 4-neighbour, one cell away
            assert g.distance(i, nearest) == pytest.approx(min(g.cell_m) if g.cell(i)[0] != g.cell(nearest)[0] else g.cell_m[1])
        solved |= set(w)
    assert [len(w) for w in grid((3, 1)).waves()] == [1, 2] and grid((1, 1)).waves() == [[0]]


def test_the_paper_cell_rule():
    """2 x the worst-case rate x t_end per axis: the paper's rates (x 0.02, z 0.06 m/s) and t_end 1.43 s give 0.0572 x 0.1716 m."""
    rates = {"+x": 0.05, "-x": 0.02, "+z": 0.06, "-z": 0.20}
    cell = [2.0 * min(rates[a], rates[b]) * 1.43 for a, b in AXES]
    assert cell == pytest.approx([0.0572, 0.1716]) and list(PAPER_WORST_RATES_M_S) == [0.02, 0.06]


# --------------------------------------------------------------------------- the Monte Carlo


def test_draws_are_nested_and_method_independent():
    """A set's first N draws do not depend on N or on the other sets; errors lie in their set's box."""
    cell = (0.05, 0.17)
    small = draws(conf("accuracy.runs=5", "accuracy.sets=[x]", "accuracy.lead_runs=0").accuracy, cell)
    big = draws(conf("accuracy.runs=50").accuracy, cell)
    big_x = [d for d in big if d.set == "x"]
    assert len(small) == 5 and len(big) == 4 * 50 + 4 * 25
    for a, b in zip(small, big_x[:5]):
        assert np.array_equal(a.truth, b.truth) and np.array_equal(a.error, b.error)
    e = np.array([d.error for d in big_x])
    assert np.all(e[:, 1] == 0) and np.all(np.abs(e[:, 0]) <= 2 * 0.05) and np.abs(e[:, 0]).max() > 0.09
    t = np.array([d.truth for d in big])
    assert np.all(np.abs(t) <= [0.025, 0.085]) and np.all(np.abs(t).max(0) > [0.02, 0.08])
    lead = [d for d in big if d.set == "lead"]
    assert sorted({d.lead_time_s for d in lead}) == [0.1, 0.166, 0.4, 0.8]
    assert np.all(np.abs([d.error for d in lead]) <= [0.025, 0.085])


def test_prediction_converges_linearly_to_the_truth():
    p = ConvergingTarget(np.array([0.7, 0.7, 0.6]), np.array([0.04, 0.0, -0.1]), 1.2)
    assert np.allclose(p.at(0.0), [0.74, 0.7, 0.5]) and np.allclose(p.at(0.6), [0.72, 0.7, 0.55])
    assert np.allclose(p.at(1.2), p.truth) and np.allclose(p.at(1.5), p.truth)
    assert p.rate == pytest.approx((-0.04 / 1.2, 0.1 / 1.2))


def test_wilson_interval_against_published_values():
    """Wilson 95 % score interval of 8 / 10: [0.4902, 0.9433] (Newcombe 1998, Table I method 3 gives 0.4902-0.9433)."""
    r = wilson(8, 10, 0.95)
    assert r.rate == 0.8 and r.low == pytest.approx(0.4902, abs=1e-4) and r.high == pytest.approx(0.9433, abs=1e-4)
    r = wilson(0, 10, 0.95)
    assert r.low == 0.0 and r.high == pytest.approx(0.2775, abs=1e-4)
    assert wilson(0, 0, 0.95).rate is None


def test_largest_box_of_nested_runs():
    """Sizes 1..200, every run a success below 120 and every second one from there: the point estimate stops where the
    rate falls under 95 %; the interval's lower end needs >= 73 straight successes (n / (n + z^2) >= 0.95)."""
    sizes = np.arange(1, 201, dtype=float)
    ok = (sizes < 120) | (sizes % 2 == 1)
    point, low, high = largest_box(sizes, ok, 0.95, 0.95, 20)
    rates = np.cumsum(ok) / np.arange(1, 201)
    assert point == max(k for k in range(20, 201) if rates[k - 1] >= 0.95)
    assert low is not None and 119 <= low < point < high
    assert largest_box(sizes[:70], ok[:70], 0.95, 0.95, 20)[1] is None  # 70 straight successes: not surely 95 %


# --------------------------------------------------------------------------- the order of the card


def test_card_order_keypose_offline_patterns_validate_online():
    order = load_registry().order()
    card = ["keypose", "offline", "patterns", "validate", "online", "accuracy"]
    assert [s for s in order if s in card] == card


def test_after_orders_without_pulling_in():
    """``after`` orders a stage after another in one run, but a run of it alone does not run the other."""

    def stage(n: str, req: tuple[str, ...] = (), aft: tuple[str, ...] = ()) -> type[Stage]:
        return type(n, (Stage,), {"name": n, "requires": req, "after": aft, "run": lambda self, ctx, out: None})

    reg = Registry.of([stage("a"), stage("b", ("a",), ("z", "missing")), stage("z", ("a",))])
    assert reg.order() == ("a", "z", "b")
    assert plan(["b"], reg, ()) == ["a", "b"]
    assert plan(["b", "z"], reg, ()) == ["a", "z", "b"]


def test_checkpoint_round_trip_and_what_its_key_depends_on(tmp_path):
    g = grid((3, 3))
    p = make_pattern(g, 4, "success")
    base, digests = conf(), {"keypose": "k" * 64, "offline": "o" * 64}
    key = checkpoint.cell_key(base, digests, (0, 0), None)
    folder = checkpoint.cells_dir(tmp_path)
    checkpoint.save(folder, (0, 0), key, p)
    assert checkpoint.load(folder, (0, 0), key) == p
    # another config value, input, place or start: another key (redone); the grid's shape, jobs and bar: the same key
    assert checkpoint.cell_key(conf("offline.zmp_margin_m=0.03"), digests, (0, 0), None) != key
    assert checkpoint.cell_key(base, {**digests, "offline": "x" * 64}, (0, 0), None) != key
    assert len({checkpoint.cell_key(base, digests, c, s) for c, s in [((0, 0), None), ((1, 0), None), ((0, 0), (1, 0))]}) == 3
    assert checkpoint.cell_key(conf("patterns.shape=[5,5]", "patterns.n_jobs=1", "patterns.progress=false"), digests, (0, 0), None) == key
    assert checkpoint.load(folder, (0, 0), "another") is None and checkpoint.load(folder, (1, 1), key) is None
    (folder / "cell_0_0.json").write_text("{trunc")
    assert checkpoint.load(folder, (0, 0), key) is None
    checkpoint.remove(folder)
    assert not list(folder.glob("*.json"))


# --------------------------------------------------------------------------- a cell's solve settings


@pytest.mark.parametrize("own_screen", [False, True])
def test_a_warm_cell_screens_its_collision_rows_at_its_start_and_a_cold_one_keeps_the_preset(own_screen):
    """paper_cwc holds every collision row in its solves from the minimum-jerk start (offline.collision_screen_start
    false); a cell started from its solved neighbour screens them there (patterns.warm_collision_screen), with
    patterns.warm_solver for its main solve; a cold cell, and a warm one with the option off, keep the preset's
    setting. No cell's solve shows a progress bar (they run in joblib workers)."""
    from swingopt.stages.patterns.solve import cell_settings

    c = conf("offline=paper_cwc", f"offline.collision_screen_start={str(own_screen).lower()}", "patterns.warm_solver=slsqp")
    warm, cold = cell_settings(c.offline, c.patterns, warm=True), cell_settings(c.offline, c.patterns, warm=False)
    assert warm.collision_screen_start and warm.solver == "slsqp" and not warm.progress
    assert cold.collision_screen_start is own_screen and cold.solver == c.offline.solver == "casadi_ipopt" and not cold.progress
    c.patterns.warm_collision_screen = False
    off_option = cell_settings(c.offline, c.patterns, warm=True)
    assert off_option.collision_screen_start is own_screen and off_option.solver == "slsqp"
    # a cell's exchange ends after patterns.max_failed_rounds failed re-solves (the offline stage's own: every round)
    assert c.offline.max_failed_rounds is None and warm.max_failed_rounds == cold.max_failed_rounds == c.patterns.max_failed_rounds == 3
    c.patterns.max_failed_rounds = None
    c.offline.max_failed_rounds = 5
    assert [cell_settings(c.offline, c.patterns, warm=w).max_failed_rounds for w in (True, False)] == [5, 5]
    # a cell's solves stop at a stall after patterns.stall_iterations (the offline stage's own: never)
    assert c.offline.stall_iterations is None and warm.stall_iterations == cold.stall_iterations == c.patterns.stall_iterations == 30
    c.patterns.stall_iterations = None
    c.offline.stall_iterations = 12
    assert [cell_settings(c.offline, c.patterns, warm=w).stall_iterations for w in (True, False)] == [12, 12]
    # every other offline key is the preset's
    changed = ("collision_screen_start", "solver", "progress", "max_failed_rounds", "stall_iterations")
    assert {k: v for k, v in vars(warm).items() if k not in changed} == {k: v for k, v in vars(c.offline).items() if k not in changed}
