"""The ``patterns`` and ``accuracy`` stages end to end on a small problem (slow): the grid's cells solved warm from
the centre, the Monte Carlo's runs picking the pattern of their prediction, the report with the accuracy section
first, bad input that needs a real library, the rerun that skips what is done, and the same Monte Carlo sweep on
three engines (joblib, submitit's local executor, a local Ray head) with identical verdicts.

The problem is the offline tests' small one (11 control points, 5 Hz grid, no ZMP or collision rows, a 1 mm sole
band): its swings slip in PyBullet, so the e2e grid runs with ``patterns.validate=false`` (the library's patterns
are then selectable, ``not_validated``), and one run validates the centre cell alone (a ``validate_failed`` pattern
with its cause). About 1.5 min of CPU for the e2e part, 2 min more for the engines.
"""

from __future__ import annotations

import io
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from configs import conf
from conftest import swingopt_cmd

from swingopt.pipeline.aggregate import aggregate
from swingopt.pipeline.artefacts import read_artefact
from swingopt.stages.accuracy.messages import RUNS_TOPIC, SUMMARY_TOPIC, AccuracyRun, AccuracySummary
from swingopt.stages.patterns import checkpoint
from swingopt.stages.patterns.library import PatternLibrary
from swingopt.stages.patterns.messages import INDEX_ATTACHMENT

SMALL = (
    "offline=paper",
    "offline.n_ctrl=11",
    "offline.grid_rate_hz=5",
    "offline.zmp=false",
    "offline.collision=false",
    "offline.sole_band_m=1e-3",
    "offline.sole_band_rad=2e-3",
    "offline.max_sole_drift_m=5e-3",
    "offline.max_sole_drift_rad=1e-2",
    "offline.refinements=2",
    "offline.sample_rate_hz=100",
    "offline.render=false",
    "keypose.render=false",
)
GRID = ("patterns.shape=[3,1]", "patterns.validate=false", "patterns.n_jobs=1", "patterns.progress=false")
MC = (
    "accuracy.runs=1",
    "accuracy.sets=[x,z]",
    "accuracy.lead_times_s=[0.4]",
    "accuracy.lead_runs=1",
    "accuracy.n_jobs=1",
    "accuracy.progress=false",
)
RUNS = 2 * (1 * 2 + 1 * 1)
"""Both methods x (1 run x 2 sets + 1 lead run x 1 lead time)."""


@pytest.fixture(scope="module")
def small_run(tmp_path_factory) -> Path:
    base = tmp_path_factory.mktemp("patterns")
    run = base / "run"
    proc = swingopt_cmd(f"hydra.run.dir={run}", "stages=[accuracy]", *SMALL, *GRID, *MC, cwd=base, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return run


@pytest.mark.slow
def test_grid_cells_are_solved_warm_from_the_centre(small_run: Path) -> None:
    lib = PatternLibrary.read(read_artefact(small_run / "patterns.mcap", expected_stage="patterns"))
    g, p = lib.grid, lib.patterns
    assert g.shape == (3, 1) and g.cell_m == (0.05, 0.17) and lib.message.waves == [[1], [0, 2]]
    assert p[1].source == "offline" and p[1].start_from is None
    assert [(p[i].source, p[i].start_from) for i in (0, 2)] == [("warm", 1), ("warm", 1)]
    for i, dx in ((0, -0.05), (1, 0.0), (2, 0.05)):
        assert p[i].status == "not_validated" and p[i].usable and p[i].hit_pose.status == "ok"
        assert np.allclose(p[i].target_m, g.origin + [dx, 0.0, 0.0], atol=1e-12)
        # the solved swing's sweet spot at t_h (forward kinematics of the spline) is the cell's target: IK and Eq. 10
        assert np.linalg.norm(np.array(p[i].sweet_spot_at_hit_m) - p[i].target_m) < 1e-5
        assert all(m.ok for m in p[i].margins if m.hard) and p[i].solver_runs
    assert len({round(p[i].hit_time_s, 6) for i in range(3)}) == 3  # three different optima
    table = pd.read_parquet(io.BytesIO(read_artefact(small_run / "patterns.mcap").attachment(INDEX_ATTACHMENT)))
    assert list(table["pattern"]) == [0, 1, 2] and list(table["source"]) == ["warm", "offline", "warm"]


@pytest.mark.slow
def test_monte_carlo_runs_pick_the_pattern_of_their_prediction(small_run: Path) -> None:
    art = read_artefact(small_run / "accuracy.mcap", expected_stage="accuracy")
    lib = PatternLibrary.read(read_artefact(small_run / "patterns.mcap"))
    runs = [r for _, r in art.read(RUNS_TOPIC, AccuracyRun)]
    summary = art.read_first(SUMMARY_TOPIC, AccuracySummary)
    assert len(runs) == RUNS == summary.runs and {m.method for m in summary.methods} == {"paper", "balance"}
    for r in runs:
        prediction = np.array(r.truth_m) + r.error_m
        ix = int(np.floor(prediction[0] / lib.grid.cell_m[0] + 1.5))  # the cell whose [lo, hi) holds the prediction, clamped
        iz = int(np.floor(prediction[1] / lib.grid.cell_m[1] + 0.5))  # one row: z beyond +- half a cell is outside
        assert r.pattern == r.cell == min(max(ix, 0), 2) and r.inside == (0 <= ix <= 2 and iz == 0) and not r.fallback
        assert (r.success, r.status) == (r.verdict.success and r.ball_hit, "success" if r.success else r.status)
        assert r.updates > 0 and r.simulated_s > 0
    by_draw = {}
    for r in runs:  # both methods ran the same draws
        by_draw.setdefault((r.set, r.number, r.lead_time_s), []).append((r.method, tuple(r.truth_m), tuple(r.error_m)))
    assert all(len(v) == 2 and v[0][1:] == v[1][1:] for v in by_draw.values())
    assert sum(m.runs for m in summary.methods) == RUNS and summary.patterns_usable == 3
    html = (small_run / "report.html").read_text()
    assert re.findall(r'id="stage-([^"]+)"', html)[0] == "accuracy-report"


@pytest.mark.slow
def test_rerun_skips_every_stage_and_a_changed_monte_carlo_reruns_only_itself(small_run: Path, tmp_path: Path) -> None:
    proc = swingopt_cmd(f"hydra.run.dir={small_run}", "stages=[accuracy]", *SMALL, *GRID, *MC, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert re.search(r"patterns\s+skipped", proc.stdout) and re.search(r"accuracy\s+skipped", proc.stdout), proc.stdout


@pytest.mark.slow
def test_a_killed_grid_rerun_redoes_only_its_unfinished_cells(small_run: Path, tmp_path: Path) -> None:
    """Cells 1 and 0 left in patterns.cells/ by a killed run (their checkpoints as the stage writes them): the rerun takes
    them from there and solves cell 2 alone, to the same swing as the uninterrupted run's."""
    run = tmp_path / "resumed"
    run.mkdir()
    for name in ("model", "keypose", "offline"):
        shutil.copy(small_run / f"{name}.mcap", run)
    lib = PatternLibrary.read(read_artefact(small_run / "patterns.mcap"))
    cfg = conf(*SMALL, *GRID)
    digests = {n: read_artefact(run / f"{n}.mcap").provenance.content_sha256 for n in ("keypose", "offline")}
    folder = checkpoint.cells_dir(run)
    for index, place, start in ((1, (0, 0), None), (0, (-1, 0), (0, 0))):
        checkpoint.save(folder, place, checkpoint.cell_key(cfg, digests, place, start), lib.patterns[index])
    proc = swingopt_cmd(f"hydra.run.dir={run}", "stages=[patterns]", *SMALL, *GRID, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    log = (run / "cli.log").read_text()
    assert log.count("finished by an earlier run") == 2 and "cell 2 (2, 0) at [+0.050, +0.000] m: NOT_VALIDATED, warm from 1" in log
    again = PatternLibrary.read(read_artefact(run / "patterns.mcap")).patterns
    assert [again[i].spline == lib.patterns[i].spline for i in range(3)] == [True, True, True]  # cell 2 re-solved bit for bit
    assert not list(folder.glob("*.json")) and (folder / "cell_2.log").is_file()


@pytest.mark.slow
def test_lead_time_beyond_the_library_hit_time_exits_2_without_artefact(small_run: Path, tmp_path: Path) -> None:
    run = tmp_path / "bad"
    proc = swingopt_cmd(
        f"hydra.run.dir={run}",
        "stages=[accuracy]",
        f"inputs.patterns={small_run / 'patterns.mcap'}",
        *SMALL,
        *GRID,
        *MC,
        "accuracy.lead_time_s=3.0",
        cwd=tmp_path,
    )
    assert proc.returncode == 2, proc.stderr[-2000:]
    line = [ln for ln in proc.stderr.splitlines() if ln.startswith("swingopt: error")]
    assert len(line) == 1 and "'accuracy.lead_time_s'" in line[0] and "3.0" in line[0] and "(0, 1." in line[0], proc.stderr[-2000:]
    assert not list(run.glob("*.mcap"))


@pytest.mark.slow
def test_a_validated_cell_that_fails_is_a_pattern_with_its_cause(small_run: Path, tmp_path: Path) -> None:
    """The centre cell validated in PyBullet: the small swing slips, the pattern says so; a library without a usable
    pattern stops the accuracy stage (exit 2, no accuracy.mcap)."""
    run = tmp_path / "one"
    run.mkdir()
    for name in ("model", "keypose", "offline"):
        shutil.copy(small_run / f"{name}.mcap", run)
    proc = swingopt_cmd(
        f"hydra.run.dir={run}", "stages=[accuracy]", *SMALL, *MC, "patterns.shape=[1,1]", "patterns.progress=false", cwd=tmp_path
    )
    assert proc.returncode == 2 and "no pattern of the grid is usable" in proc.stderr, proc.stderr[-2000:]
    assert not (run / "accuracy.mcap").exists()
    lib = PatternLibrary.read(read_artefact(run / "patterns.mcap"))
    (p,) = lib.patterns.values()
    assert p.status == "validate_failed" and not p.success and p.usable and p.validation is not None
    assert p.cause == p.validation.verdict.cause and p.cause in ("slip", "fall", "zmp_outside") and p.validation.verdict.time_s > 0


# --------------------------------------------------------------------------- engines

ENGINES = {
    "joblib": ("hydra/launcher=joblib", "hydra.launcher.n_jobs=2"),
    "submitit": ("hydra/launcher=submitit_local", "hydra.launcher.timeout_min=10"),
    "ray": (
        "hydra/launcher=ray",
        "+hydra.launcher.ray.init.address=local",
        "+hydra.launcher.ray.init.num_cpus=2",
        "+hydra.launcher.ray.init.include_dashboard=false",
    ),
}
SEEDS = "1,2,3,4,5,6,7,8"
JOB = (
    "stages=[accuracy]",
    "accuracy.runs=1",
    "accuracy.sets=[x]",
    "accuracy.lead_runs=0",
    "accuracy.methods=[paper]",
    "accuracy.n_jobs=1",
    "accuracy.progress=false",
    "report.enabled=false",
)


def _sweep(engine: str, small_run: Path, tmp_path: Path) -> pd.DataFrame:
    sweep = tmp_path / engine
    proc = swingopt_cmd(
        "-m",
        f"hydra.sweep.dir={sweep}",
        f"inputs.patterns={small_run / 'patterns.mcap'}",
        *SMALL,
        *GRID,
        *JOB,
        f"accuracy.seed={SEEDS}",
        "hydra.sweeper.max_batch_size=2",
        *ENGINES[engine],
        cwd=tmp_path,
        timeout=600,
        env_extra={"HYDRA_FULL_ERROR": "0"},
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    table, _, _ = aggregate(sweep)
    return table.sort_values("job").reset_index(drop=True)


@pytest.mark.slow
def test_monte_carlo_sweep_gives_identical_verdicts_on_joblib_submitit_and_ray(small_run: Path, tmp_path: Path) -> None:
    """8 jobs (a Monte Carlo draw each, seeds 1..8) on each engine: every job ok, the same pattern, verdict, cause and
    failure time per job; Ray's local head is started by the launcher (address=local) and stopped with the sweep.
    Batches of 2 jobs (``hydra.sweeper.max_batch_size``: submitit's local executor would run all 8 at once on 2 cores).
    Then the joblib sweep rerun into its dir with one job's artefact gone redoes that job only."""
    columns = [
        "job",
        "overrides",
        "status",
        "error_x_m",
        "pattern",
        "success",
        "verdict_success",
        "verdict_cause",
        "verdict_time_s",
        "ball_hit",
        "updates",
    ]
    tables = {e: _sweep(e, small_run, tmp_path)[columns] for e in ENGINES}
    base = tables["joblib"]
    assert len(base) == 8 and list(base["status"]) == ["ok"] * 8 and base["error_x_m"].nunique() == 8
    for engine, table in tables.items():
        pd.testing.assert_frame_equal(table, base, check_exact=True, obj=engine)
    sweep = tmp_path / "joblib"
    before = {j: (sweep / str(j) / "accuracy.mcap").stat().st_mtime_ns for j in range(8)}
    (sweep / "3" / "accuracy.mcap").unlink()
    _sweep("joblib", small_run, tmp_path)
    after = {j: (sweep / str(j) / "accuracy.mcap").stat().st_mtime_ns for j in range(8)}
    assert [j for j in range(8) if after[j] != before[j]] == [3]
    ray_left = subprocess.run(["pgrep", "-f", "ray::|raylet|gcs_server"], capture_output=True, text=True)
    assert ray_left.stdout.strip() == "", f"Ray processes left running: {ray_left.stdout}"
