"""``swingopt-aggregate``: a multirun's jobs in one table (Parquet + artefact), failed jobs kept with their error."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pandas as pd
from conftest import swingopt_cmd

from swingopt.pipeline.aggregate import TABLE_TOPIC, AggregateTable
from swingopt.pipeline.artefacts import read_artefact
from swingopt.reports import builder


def test_a_joblib_multirun_with_one_bad_job_aggregates_into_one_table(tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    proc = swingopt_cmd("-m", f"hydra.sweep.dir={sweep}", "stages=[model]", "robot.racket.mass=0.28,0.32,-1", "hydra/launcher=joblib",
                        "hydra.launcher.n_jobs=2", cwd=tmp_path, env_extra={"HYDRA_FULL_ERROR": "0"})
    assert proc.returncode == 2, proc.stderr  # one job failed: the sweep says so, the others went on
    out = subprocess.run([sys.executable, "-m", "swingopt.pipeline.aggregate", str(sweep)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "3 rows from 3 jobs (1 not ok)" in out.stdout
    table = pd.read_parquet(sweep / "aggregate.parquet")
    assert list(table["job"]) == ["0", "1", "2"] and list(table["status"]) == ["ok", "ok", "failed"]
    assert "robot.racket.mass=-1" in table.loc[2, "overrides"] and "robot.racket.mass" in table.loc[2, "error"]
    art = read_artefact(sweep / "aggregate.mcap", expected_stage="aggregate")
    t = art.read_first(TABLE_TOPIC, AggregateTable)
    assert (t.jobs, t.failed_jobs, len(t.rows)) == (3, 1, 3)
    html = builder.build_report(sweep).read_text()
    assert "Sweep: 3 jobs" in html and "Jobs that did not succeed" in html and "robot.racket.mass=-1" in html


def test_aggregate_of_a_folder_without_jobs_is_one_line_exit_2(tmp_path: Path) -> None:
    out = subprocess.run([sys.executable, "-m", "swingopt.pipeline.aggregate", str(tmp_path)], capture_output=True, text=True, timeout=60)
    lines = [ln for ln in out.stderr.splitlines() if ln.startswith("swingopt-aggregate:")]
    assert out.returncode == 2 and len(lines) == 1 and "no multirun job here" in lines[0] and "Traceback" not in out.stderr
