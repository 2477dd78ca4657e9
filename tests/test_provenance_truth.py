"""Provenance that is true (issue 12): a given input made under another config is refused naming the keys; a report
marks every artefact made under another config than the run's."""

from __future__ import annotations

import re
from pathlib import Path

from conftest import QUICK, swingopt_cmd

FAST = (QUICK, "keypose.render=false")


def test_given_input_made_under_another_config_exits_2_naming_the_key(tmp_path: Path, pipeline_run: Path) -> None:
    run = tmp_path / "run"
    proc = swingopt_cmd(f"hydra.run.dir={run}", *FAST, "stages=[keypose]", f"inputs.model={pipeline_run / 'model.mcap'}",
                        "robot.racket.length=0.70", cwd=tmp_path, env_extra={"HYDRA_FULL_ERROR": "0"})
    assert proc.returncode == 2, proc.stderr
    line = [ln for ln in proc.stderr.splitlines() if ln.startswith("swingopt:")][0]
    assert "robot.racket.length (file 0.685, run 0.7)" in line and "model.mcap" in line
    assert not list(run.glob("*.mcap"))


def test_report_marks_an_artefact_left_by_a_run_under_another_config(tmp_path: Path) -> None:
    run = tmp_path / "run"
    first = swingopt_cmd(f"hydra.run.dir={run}", *FAST, "stages=[keypose]", "robot.racket.mass=0.28", cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    second = swingopt_cmd(f"hydra.run.dir={run}", *FAST, "stages=[model]", "robot.racket.mass=0.32", cwd=tmp_path)
    assert second.returncode == 0, second.stderr
    html = (run / "report.html").read_text()
    sections = dict(re.findall(r'<section class="stage" id="stage-([a-z]+)".*?>(.*?)</section>', html, re.S))
    assert "Stale:" in sections["keypose"] and "robot.racket.mass" in sections["keypose"]
    assert "Stale:" not in sections["model"]  # recomputed under this run's config
