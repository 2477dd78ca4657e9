"""The offline stage end to end on a small problem: solve, verify at 1 kHz, typed artefact, report, failure paths.

The small problem (:data:`SMALL`) is also the regression problem of issue 11: its speed at t_h and t_h
are pinned to the values the code gave before the constraint families became objects.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest
import torch
from configs import conf
from conftest import swingopt_cmd

from swingopt.pipeline.artefacts import ArtefactWriter, read_artefact
from swingopt.pipeline.errors import EXIT_CODE, SolverError
from swingopt.pipeline.stage import StageContext
from swingopt.stages.keypose.messages import SupportPolygon
from swingopt.stages.offline.artefact import swing_figures, write_offline
from swingopt.stages.offline.backends import get_backend
from swingopt.stages.offline.backends.common import Backend, SolveResult
from swingopt.stages.offline.exchange import Solution, solve_with_exchange
from swingopt.stages.offline.messages import (
    COLLISION_PAIRS_TOPIC,
    MARGINS_TOPIC,
    SAMPLES_TOPIC,
    SOLVER_TOPIC,
    SPLINE_TOPIC,
    SUMMARY_TOPIC,
    SUPPORT_TOPIC,
    BSplineMessage,
    CollisionPairs,
    ConstraintMargins,
    OfflineSummary,
    SolverLog,
    SwingSample,
)
from swingopt.stages.offline.problem import build_problem
from swingopt.stages.offline.stage import accept, load_inputs, verify_swing

SMALL = (
    "stages=[offline]", "offline=paper",
        "offline.n_ctrl=11", "offline.grid_rate_hz=10", "offline.sole_band_m=1e-3", "offline.sole_band_rad=2e-3",
    "offline.band_schedule=[]", "offline.max_sole_drift_m=5e-3", "offline.max_sole_drift_rad=1e-2", "offline.refinements=5",
    "offline.sample_rate_hz=100", "offline.render=false", "keypose.render=false",
    "offline.collision_scope=listed",  # the golden figures below are the listed pairs' problem (tests/test_collision_pool.py: the pool)
)
SPEED_AT_HIT_M_S = 10.366866950951588
HIT_TIME_S = 1.239000123927408
"""The small problem's optimum (offline=paper: offline.collision_screen_start true) on the default solver path of
2026-12-21 (collision and ZMP rows screened, IPOPT
exchange re-solves, IPOPT's own OpenBLAS at one thread: pipeline/threads.py). History: the refactor into family
objects (c598b84 .. 66030a5) kept the optimum bit for bit (10.36385391559522 m/s at 1.2475508676425737 s; 1.4e-5 from
the install of 2026-12-15, moved by the install, not the code). IPOPT's BLAS pool at one thread instead of one per core
changed the rounding of its MUMPS solves, and the old path (SNOPT re-solves, every row) then ended its 3 exchange rounds
2.5 mm inside a collision margin here: the figures were the machine's as much as the code's. With one thread they are
the code's; 1e-4 stays for the install (numpy / scipy / torch are not pinned); the mutants of
benchmarks/mutation_offline.py are the check that this still catches wrong rows. 2026-12-24, another host, the same
code and install: 3 exchange rounds ended 1.4 mm inside the RACKET-LARM_LINK4 margin (the stage refused the swing),
5 rounds passed at 10.367289 m/s (4e-5 from the figure above) with t_h 1.2471 s (6.6e-3 from it: the optimum sits on a
ridge flat in t_h): SMALL has 5 rounds, and t_h is held to 1e-2."""
LOG = logging.getLogger("test")


@pytest.fixture(scope="module")
def small_run(tmp_path_factory) -> Path:
    base = tmp_path_factory.mktemp("offline")
    run = base / "run"
    proc = swingopt_cmd(f"hydra.run.dir={run}", *SMALL, cwd=base, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    (run / "stdout.txt").write_text(proc.stdout)
    (run / "stderr.txt").write_text(proc.stderr)
    return run


@pytest.mark.slow
def test_small_problem_gives_the_speed_of_before_the_refactor(small_run):
    """Issue 11 "same results": the NLP rows are bit-identical, so IPOPT and SNOPT take the same path."""
    summary = read_artefact(small_run / "offline.mcap").read_first(SUMMARY_TOPIC, OfflineSummary)
    assert summary.speed_at_hit_m_s == pytest.approx(SPEED_AT_HIT_M_S, rel=1e-4)
    assert summary.hit_time_s == pytest.approx(HIT_TIME_S, rel=1e-2)


@pytest.mark.slow
def test_offline_artefact_holds_spline_samples_margins_and_solver_log(small_run):
    art = read_artefact(small_run / "offline.mcap", expected_stage="offline")
    spline = art.read_first(SPLINE_TOPIC, BSplineMessage)
    assert spline.n_ctrl == 11 and spline.degree == 5 and len(spline.dof_names) == 39
    assert np.array(spline.control_points).shape == (11, 39)
    assert len(art.read(SAMPLES_TOPIC, SwingSample)) == 261  # 100 Hz over 2.6 s, both ends
    margins = art.read_first(MARGINS_TOPIC, ConstraintMargins)
    assert margins.grid_rate_hz == 1000.0
    names = [f.name for f in margins.families]
    assert names == ["joint_position", "joint_velocity", "hit_pose", "sole_position", "sole_rotation", "zmp", "collision"]
    assert all(f.ok for f in margins.families if f.hard)
    solver = art.read_first(SOLVER_TOPIC, SolverLog)
    assert solver.solver == "casadi_ipopt" and solver.refine_solver == "casadi_ipopt"
    assert 2 <= len(solver.runs) <= 6 and {r.solver for r in solver.runs} == {"casadi_ipopt"}  # the band, 1-5 exchange rounds
    assert solver.success and solver.warnings == [] and solver.status == solver.runs[-1].status
    assert solver.n_jac > 0 and solver.wall_time_s > 0 and solver.iterations > 0
    summary = art.read_first(SUMMARY_TOPIC, OfflineSummary)
    assert 0 < summary.speed_at_hit_m_s <= summary.speed_bound_m_s
    assert summary.peak_speed_m_s >= summary.speed_at_hit_m_s - 1e-9
    keypose = read_artefact(small_run / "keypose.mcap").read_first("/keypose/support", SupportPolygon)
    assert art.read_first(SUPPORT_TOPIC, SupportPolygon) == keypose
    pairs = art.read_first(COLLISION_PAIRS_TOPIC, CollisionPairs)
    assert pairs.scope == "listed" and pairs.pooled == 0 and len(pairs.pairs) == 18
    assert {p.source for p in pairs.pairs} == {"listed"} and {p.margin_m for p in pairs.pairs} == {0.03}


@pytest.mark.slow
def test_samples_are_consistent_with_the_spline(small_run):
    """The dense samples equal the stored spline evaluated independently with SciPy."""
    from scipy.interpolate import BSpline

    art = read_artefact(small_run / "offline.mcap")
    spline = art.read_first(SPLINE_TOPIC, BSplineMessage)
    curve = BSpline(np.array(spline.knots), np.array(spline.control_points), spline.degree)
    msgs = [m for _, m in art.read(SAMPLES_TOPIC, SwingSample)]
    for m in msgs[::37]:
        np.testing.assert_allclose(m.q, curve(m.t), atol=1e-9)
        np.testing.assert_allclose(m.qd, curve.derivative(1)(m.t), atol=1e-7)
    # velocity limits hold on the samples (Eq. 12 by the convex hull property)
    qd = np.array([m.qd for m in msgs])[:, 6:]
    assert np.all(np.abs(qd) <= np.array(spline.velocity_limits_rad_s) + 1e-9)


@pytest.mark.slow
def test_report_has_the_offline_section(small_run):
    html = (small_run / "report.html").read_text()
    assert "Offline swing optimisation (paper preset)" in html
    assert 'class="note malformed"' not in html
    speed = read_artefact(small_run / "offline.mcap").read_first(SUMMARY_TOPIC, OfflineSummary).speed_at_hit_m_s
    assert f"<td>{speed:.2f}</td>" in html or f">{speed:.2f}<" in html


@pytest.mark.slow
def test_progress_is_logged(small_run):
    log = (small_run / "cli.log").read_text()
    assert "offline: band 1/1" in log and "verification on a 1000 Hz grid" in log and "kinematic bound" in log
    assert "refinement 1: " in log and "(casadi_ipopt)" in log
    screened = [int(line.split("; ")[1].split(" screened")[0]) for line in log.splitlines() if "screened out)" in line]
    solves = len(read_artefact(small_run / "offline.mcap").read_first(SOLVER_TOPIC, SolverLog).runs)
    assert len(screened) == solves and min(screened) > 0, "the screens (offline.collision_screen_m, zmp_screen_m) left every row in the NLP"
    # offline.progress: a tqdm bar over each solve's evaluations on stderr, with the speed and the violation
    bars = (small_run / "stderr.txt").read_text()
    assert "offline band 1/1:" in bars and "offline refinement 1:" in bars and "eval [" in bars and "m/s, violation" in bars


def _solved(small_run: Path):
    """The small run's problem (rebuilt from its config) and its solution x, read back from the artefact."""
    off = conf(*SMALL[1:]).offline
    ctx = StageContext(conf(*SMALL[1:]), small_run, {"keypose": small_run / "keypose.mcap"}, LOG)
    inputs = load_inputs(ctx)
    prob = build_problem(inputs.model, inputs.key_poses, inputs.soles, off)
    spline = read_artefact(small_run / "offline.mcap").read_first(SPLINE_TOPIC, BSplineMessage)
    return prob, prob.pack(torch.tensor(spline.control_points, dtype=torch.float64), spline.hit_time_s), off, inputs


@pytest.mark.slow
def test_failed_solve_with_passing_margins_is_written_with_its_status(small_run, tmp_path, caplog):
    """Decision: a solve that reports no success but whose swing passes the 1 kHz check is written, with
    success = false, its solver's status and a warning (in the log and in /offline/solver)."""
    prob, x, off, inputs = _solved(small_run)
    margins = verify_swing(prob, x, off, LOG)
    assert all(m.ok for m in margins if m.hard)
    line = "refinement 3: snopt ended with status 'SNOPT info 32 (major iteration limit)' (no success); continuing from its point"
    solution = Solution(x, x, [SolveResult("casadi_ipopt", x, True, "IPOPT (casadi) Solve_Succeeded", 62, 1.0),
                            SolveResult("snopt", x, False, "SNOPT info 32 (major iteration limit)", 300, 1.0)], [line])
    with caplog.at_level(logging.WARNING, logger="test"):
        accept(solution, margins, off.verify_rate_hz, LOG)
    assert "1 of 2 solves reported no success" in caplog.text
    path = tmp_path / "offline.mcap"
    with ArtefactWriter(path, "offline") as out:
        write_offline(out, off, prob, solution, margins, swing_figures(prob, x, [s.frame for s in inputs.soles.values()], 50.0),
                      inputs.support, inputs.urdf)
        out.set_provenance(read_artefact(small_run / "offline.mcap").provenance)
    log = read_artefact(path).read_first(SOLVER_TOPIC, SolverLog)
    assert (log.success, log.status, log.warnings) == (False, "SNOPT info 32 (major iteration limit)", [line])
    assert [(r.solver, r.success) for r in log.runs] == [("casadi_ipopt", True), ("snopt", False)]


@pytest.mark.slow
def test_failed_margins_name_the_last_solver_and_its_own_status(small_run):
    """Main IPOPT and the SLSQP re-solves capped at 2 iterations: the error pairs slsqp with SLSQP's status (issue 12:
    the log paired the main solver's name with the refine solver's status), and lists every failed solve."""
    prob, _, _, _ = _solved(small_run)
    off = conf(*SMALL[1:], "offline.max_iterations=2", "offline.refinements=1").offline
    solution = solve_with_exchange(prob, off, LOG, get_backend("casadi_ipopt"), get_backend("slsqp"))
    assert [(r.solver, r.success) for r in solution.results] == [("casadi_ipopt", False), ("slsqp", False)]
    with pytest.raises(SolverError) as ei:
        accept(solution, verify_swing(prob, solution.x, off, LOG), off.verify_rate_hz, LOG)
    assert ei.value.solver == "slsqp" and ei.value.status == solution.results[-1].status == "Iteration limit reached"
    assert str(ei.value).startswith("solver slsqp ended with status 'Iteration limit reached': hard constraint")
    assert "casadi_ipopt ended with status 'IPOPT (casadi) Maximum_Iterations_Exceeded'" in str(ei.value)


class RaisingBackend(Backend):
    """A backend whose solver library fails with its own exception (as a crashed linear solver would)."""

    name = "raising"

    def solve(self, problem, x0, options, warm=None) -> SolveResult:
        raise RuntimeError("MUMPS returned INFO(1) = -9: out of memory")


def test_a_backend_that_raises_is_one_error_naming_it(swing_model):
    from swingopt.stages.keypose.stage import solve_key_poses

    _, soles, solved = solve_key_poses(conf().keypose, swing_model)
    off = conf(*SMALL[1:], "offline.collision=false").offline
    prob = build_problem(swing_model, np.stack([s.q for s in solved]), soles, off)
    with pytest.raises(SolverError) as ei:
        solve_with_exchange(prob, off, LOG, RaisingBackend(), RaisingBackend())
    assert (ei.value.solver, ei.value.status) == ("raising", "raised RuntimeError")
    assert str(ei.value) == "solver raising ended with status 'raised RuntimeError': band 1/1: MUMPS returned INFO(1) = -9: out of memory"


def test_infeasible_margin_exits_nonzero_naming_the_family(tmp_path):
    run = tmp_path / "run"
    proc = swingopt_cmd(f"hydra.run.dir={run}", *SMALL, "offline.zmp_margin_m=0.5", cwd=tmp_path)
    assert proc.returncode == EXIT_CODE
    assert "constraint family 'zmp' cannot be met" in proc.stderr and "offline.zmp_margin_m" in proc.stderr
    assert not (run / "offline.mcap").exists()


@pytest.mark.slow
def test_unmet_constraint_fails_with_the_margin_table(tmp_path):
    """Too few iterations: the 1 kHz verification finds violated hard constraints and the stage fails with its table,
    naming the solver that ran last (SLSQP) with its own status."""
    run = tmp_path / "run"
    proc = swingopt_cmd(f"hydra.run.dir={run}", *SMALL, "offline.max_iterations=2", "offline.refinements=0", "offline.solver=slsqp",
                        cwd=tmp_path)
    assert proc.returncode == EXIT_CODE, proc.stderr[-2000:]
    assert "solver slsqp ended with status 'Iteration limit reached': hard constraint" in proc.stderr
    assert "family" in proc.stderr and "worst margin" in proc.stderr and " NO " in proc.stderr
    assert not (run / "offline.mcap").exists()


def test_a_swing_failing_the_dense_check_names_its_family_apart_from_the_solver_status():
    """accept(): a violated hard margin raises SolverError with the family (what a pattern cell's cause names) beside
    the last solve's own status, even when that solve succeeded; soft families and passing hard ones do not raise."""
    from swingopt.stages.offline.messages import FamilyMargin
    from swingopt.stages.offline.stage import accept
    from swingopt.stages.patterns.cell import _solve_cause

    def margin(name, value, hard=True):
        return FamilyMargin(name=name, quantity="distance", worst_margin=value, unit="m", tolerance=1e-3, where="A-B", time_s=1.5,
                            ok=value >= -1e-3, hard=hard)

    class _Solution:
        warnings: list = []
        results: list = []
        last = type("Run", (), {"solver": "casadi_ipopt", "status": "IPOPT (casadi) Solve_Succeeded"})()

    log = logging.getLogger("test")
    accept(_Solution(), [margin("collision", 0.01), margin("zmp", -0.5, hard=False)], 1000.0, log)  # nothing violated: no raise
    with pytest.raises(SolverError) as info:
        accept(_Solution(), [margin("zmp", 0.02), margin("collision", -4.2e-3)], 1000.0, log)
    assert info.value.family == "collision" and info.value.status == "IPOPT (casadi) Solve_Succeeded"
    assert _solve_cause(info.value) == "dense check: collision after casadi_ipopt: IPOPT (casadi) Solve_Succeeded"
    assert _solve_cause(SolverError("snopt", "raised RuntimeError")) == "snopt: raised RuntimeError"
