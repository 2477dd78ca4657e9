"""The swingopt command: default run, overrides, chosen stages, --cfg job, multirun, resume after a kill."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import QUICK, swingopt_cmd

from swingopt.pipeline.artefacts import read_artefact


def test_default_run_writes_one_mcap_per_stage_and_a_report(pipeline_run: Path):
    assert sorted(p.name for p in pipeline_run.glob("*.mcap")) == ["keypose.mcap", "model.mcap"]
    assert (pipeline_run / "report.html").stat().st_size > 100_000
    kp = read_artefact(pipeline_run / "keypose.mcap", expected_stage="keypose")
    assert kp.channels["/keypose/poses"].message_count == 3
    assert kp.channels["/tf"].schema_name == "foxglove.FrameTransforms"
    assert {"pose_initial.png", "pose_hitting.png", "pose_final.png", "robot.urdf"} <= set(kp.attachments)
    prov = kp.provenance
    assert prov.stage == "keypose" and "model" in prov.inputs and prov.wall_time_s > 0
    assert "angles_deg" in prov.config_yaml and "racket" in prov.config_yaml
    # the input digest is the model artefact's actual digest
    from swingopt.pipeline.artefacts import read_provenance

    assert prov.inputs["model"] == read_provenance(pipeline_run / "model.mcap").content_sha256
    for msg in (m for _, m in kp.messages("/keypose/poses")):
        assert max(msg["residuals"][k] for k in ("left_sole_position_m", "right_sole_position_m")) <= 1e-6
        assert max(msg["residuals"][k] for k in ("left_sole_rotation_rad", "right_sole_rotation_rad")) <= 1e-6


@pytest.mark.slow
def test_prints_where_the_outputs_are(tmp_path):
    proc = swingopt_cmd(f"hydra.run.dir={tmp_path / 'r'}", QUICK, "keypose.render=false", "report.enabled=false", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert f"run dir {tmp_path / 'r'}" in proc.stdout
    assert str(tmp_path / "r" / "keypose.mcap") in proc.stdout


def test_override_reaches_the_model(tmp_path):
    proc = swingopt_cmd(f"hydra.run.dir={tmp_path / 'r'}", "robot.racket.length=0.70", "stages=[model]", "report.enabled=false",
                        cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    summary = read_artefact(tmp_path / "r" / "model.mcap").first("/model/summary")
    assert summary["racket"]["spec"]["length"] == 0.70
    assert not (tmp_path / "r" / "keypose.mcap").exists()


def test_choosing_stages_adds_what_they_need(tmp_path):
    proc = swingopt_cmd(f"hydra.run.dir={tmp_path / 'r'}", "stages=[keypose]", "keypose.render=false", "report.enabled=false", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "r" / "model.mcap").exists() and (tmp_path / "r" / "keypose.mcap").exists()


def test_cfg_job_prints_the_composed_config(tmp_path):
    proc = swingopt_cmd("--cfg", "job", "robot.racket.mass=0.31", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "mass: 0.31" in proc.stdout and "RARM_JOINT0:" in proc.stdout and "stages:" in proc.stdout
    assert not list(tmp_path.rglob("*.mcap"))


def _multirun(tmp_path: Path, *extra: str) -> list[Path]:
    sweep = tmp_path / "sweep"
    proc = swingopt_cmd("-m", f"hydra.sweep.dir={sweep}", QUICK, "robot.racket.mass=0.28,0.32", "keypose.render=false", *extra,
                        cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    jobs = sorted(p for p in sweep.iterdir() if p.is_dir() and p.name.isdigit())
    assert len(jobs) == 2
    masses = []
    for job in jobs:
        assert (job / "keypose.mcap").exists() and (job / "report.html").exists()
        masses.append(read_artefact(job / "model.mcap").first("/model/summary")["racket"]["mass_kg"])
    assert sorted(masses) == pytest.approx([0.28, 0.32], abs=1e-12)
    return jobs


@pytest.mark.slow
def test_multirun_basic_launcher(tmp_path):
    _multirun(tmp_path)


@pytest.mark.slow
def test_multirun_joblib_launcher(tmp_path):
    jobs = _multirun(tmp_path, "hydra/launcher=joblib", "hydra.launcher.n_jobs=2")
    # each job has its own log, and the two models differ only in the racket
    assert all((j / "cli.log").exists() for j in jobs)


@pytest.mark.slow
def test_rerun_skips_finished_stages_and_override_recomputes_downstream(tmp_path):
    run = tmp_path / "r"
    args = (f"hydra.run.dir={run}", QUICK, "keypose.render=false", "report.enabled=false")
    assert swingopt_cmd(*args, cwd=tmp_path).returncode == 0
    mtimes = {p.name: p.stat().st_mtime_ns for p in run.glob("*.mcap")}
    again = swingopt_cmd(*args, cwd=tmp_path)
    assert again.returncode == 0
    assert "model      skipped" in again.stdout and "keypose    skipped" in again.stdout
    assert {p.name: p.stat().st_mtime_ns for p in run.glob("*.mcap")} == mtimes
    changed = swingopt_cmd(*args, "+keypose.weights.RLEG_JOINT4=3.0", cwd=tmp_path)
    assert changed.returncode == 0
    assert "model      skipped" in changed.stdout and "keypose    ran" in changed.stdout
    upstream = swingopt_cmd(*args, "robot.racket.mass=0.31", cwd=tmp_path)
    assert "model      ran" in upstream.stdout and "keypose    ran" in upstream.stdout


@pytest.mark.slow
def test_kill_during_a_stage_leaves_no_half_written_artefact_and_resumes(tmp_path):
    run = tmp_path / "r"
    args = [sys.executable, "-m", "swingopt.pipeline.cli", f"hydra.run.dir={run}", QUICK, "report.enabled=false"]
    proc = subprocess.Popen(args, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    tmp_seen = None
    while time.monotonic() < deadline and proc.poll() is None:
        found = list(run.glob(".keypose.mcap.tmp-*")) if run.exists() else []
        if found:
            tmp_seen = found[0]
            proc.send_signal(signal.SIGKILL)
            break
        time.sleep(0.002)
    proc.wait(timeout=30)
    assert tmp_seen is not None, "the run ended before the keypose stage could be killed"
    assert not (run / "keypose.mcap").exists()
    read_artefact(run / "model.mcap", expected_stage="model")  # the finished stage is complete and valid
    resumed = swingopt_cmd(f"hydra.run.dir={run}", QUICK, "report.enabled=false", cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr
    assert "model      skipped" in resumed.stdout and "keypose    ran" in resumed.stdout
    assert not list(run.glob(".*.tmp-*")), "stale temporary files were not removed"
    read_artefact(run / "keypose.mcap", expected_stage="keypose")


def test_inspect_summarises_a_pipeline_artefact(pipeline_run: Path):
    proc = subprocess.run([sys.executable, "-m", "swingopt.pipeline.inspect_cli", str(pipeline_run / "keypose.mcap")],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    assert info["stage"] == "keypose"
    counts = {c["topic"]: c["messages"] for c in info["channels"]}
    assert counts["/keypose/poses"] == 3 and counts["/tf"] == 3 and counts["/keypose/support"] == 1


def test_report_can_be_rebuilt_from_the_mcap_files_alone(pipeline_run: Path, tmp_path):
    import shutil

    for f in pipeline_run.glob("*.mcap"):
        shutil.copy(f, tmp_path / f.name)
    proc = subprocess.run([sys.executable, "-m", "swingopt.reports.cli", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    html = (tmp_path / "report.html").read_text()
    assert "stage-keypose" in html and "RLEG_JOINT4" in html and os.path.getsize(tmp_path / "report.html") > 100_000


def test_experiment_file_changes_only_its_keys(tmp_path):
    proc = swingopt_cmd("experiment=long_racket", "--cfg", "job", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "length: 0.72" in proc.stdout and "mass: 0.33" in proc.stdout
    assert "head_length: 0.32" in proc.stdout  # untouched keys keep their defaults


@pytest.mark.slow
def test_no_arguments_run_the_whole_card(tmp_path):
    """``swingopt`` alone: model -> keypose -> offline (paper_cwc) -> validate -> online -> report, the log saying what
    runs and how long it typically takes; PyBullet's verdict on the planned swing is a success."""
    from swingopt.stages.offline.messages import COLLISION_PAIRS_TOPIC, CollisionPairs, OfflineSummary
    from swingopt.stages.offline.messages import SUMMARY_TOPIC as OFFLINE_SUMMARY
    from swingopt.stages.validate.messages import SUMMARY_TOPIC as VALIDATE_SUMMARY
    from swingopt.stages.validate.messages import ValidateSummary

    proc = swingopt_cmd(cwd=tmp_path, timeout=1200)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    (run,) = [p.parent for p in tmp_path.glob("outputs/*/*/cli.log")]
    log = (run / "cli.log").read_text()
    assert "stages: model -> keypose -> offline -> validate -> online" in log and "typically" in log
    assert "[3/5] offline: running (typically" in log
    offline_art = read_artefact(run / "offline.mcap", expected_stage="offline")
    offline = offline_art.read_first(OFFLINE_SUMMARY, OfflineSummary)
    # paper_cwc: 14.40-14.43 m/s measured (14.46-14.69 before the unscreened start solve; the paper preset's 15.6 does not execute)
    assert offline.speed_at_hit_m_s > 14.3
    pairs = offline_art.read_first(COLLISION_PAIRS_TOPIC, CollisionPairs)  # Eq. 13 over every pair PyBullet collides
    sources = [p.source for p in pairs.pairs]
    assert pairs.scope == "all" and pairs.pooled > 200 and sources[:18] == ["listed"] * 18 and len(sources) > 18
    assert set(sources[18:]) <= {"start", "exchange"} and all(0 < p.margin_m <= 0.03 for p in pairs.pairs)
    verdict = read_artefact(run / "validate.mcap", expected_stage="validate").read_first(VALIDATE_SUMMARY, ValidateSummary).verdict
    assert verdict.success, verdict.detail
    read_artefact(run / "online.mcap", expected_stage="online")
    assert (run / "report.html").stat().st_size > 10_000
