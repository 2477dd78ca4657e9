"""Issue 12's failure cases: each exits with its documented status and ONE line naming the key or file, writing no artefact.

Exit status (README "Exit status"): 2 bad input / unmet constraint, 3 internal error, 130 interrupted.
"""

from __future__ import annotations

import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import QUICK, swingopt_cmd

from swingopt.pipeline.artefacts import ArtefactWriter, Provenance, read_artefact
from swingopt.pipeline.errors import EXIT_CODE
from swingopt.robots.description import PACKAGE_DIR

FAST = (QUICK, "keypose.render=false")


def _one_error_line(stderr: str) -> str:
    lines = [ln for ln in stderr.splitlines() if ln.startswith("swingopt:")]
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr, stderr
    return lines[0]


def _robot_with(tmp_path: Path, old: str, new: str) -> Path:
    import shutil

    folder = tmp_path / "myrobot"
    shutil.copytree(PACKAGE_DIR / "jaxon", folder, ignore=shutil.ignore_patterns("__init__.py", "__pycache__"))
    text = (folder / "jaxon.urdf").read_text()
    assert old in text
    (folder / "jaxon.urdf").write_text(text.replace(old, new, 1))
    return folder


def _fails(tmp_path: Path, *args: str, code: int = EXIT_CODE) -> str:
    run = tmp_path / "run"
    t0 = time.perf_counter()
    proc = swingopt_cmd(f"hydra.run.dir={run}", *FAST, *args, cwd=tmp_path, env_extra={"HYDRA_FULL_ERROR": "0"})
    assert proc.returncode == code, proc.stdout + proc.stderr
    assert time.perf_counter() - t0 < 30
    assert not list(run.rglob("*.mcap")), "an artefact was written for a failed run"
    return _one_error_line(proc.stderr)


def test_urdf_missing_a_required_attribute(tmp_path: Path) -> None:
    folder = _robot_with(tmp_path, '<child link="', '<child lnk="')
    line = _fails(tmp_path, f"robot.dir={folder}")
    assert str(folder / "jaxon.urdf") in line and "<child> has no 'link' attribute" in line


def test_urdf_joint_with_a_zero_velocity_limit(tmp_path: Path) -> None:
    text = (PACKAGE_DIR / "jaxon" / "jaxon.urdf").read_text()
    start = text.index('velocity="')
    old = text[start: text.index('"', start + 10) + 1]
    folder = _robot_with(tmp_path, old, 'velocity="0"')
    line = _fails(tmp_path, f"robot.dir={folder}")
    assert "limit velocity = '0'" in line and "a finite number > 0" in line


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_nan_or_inf_in_keypose_feet(tmp_path: Path, value: str) -> None:
    line = _fails(tmp_path, f"keypose.feet.left.xyz=[{value},0,0]")
    assert "config key 'keypose.feet.left.xyz'" in line and "a finite number" in line


def test_artefact_with_valid_crcs_but_no_robot_urdf(tmp_path: Path, pipeline_run: Path) -> None:
    src = read_artefact(pipeline_run / "model.mcap")
    bad = tmp_path / "in" / "model.mcap"
    with ArtefactWriter(bad, "model") as w:
        for topic in src.channels:
            if topic == "/model/summary":
                w.add_channel(topic, "swingopt.ModelSummary", {"type": "object"})
                w.write(topic, src.first(topic), 0)
        w.set_provenance(Provenance(**{**src.provenance.__dict__, "content_sha256": ""}))
    read_artefact(bad)  # valid CRCs and structure
    line = _fails(tmp_path, f"inputs.model={bad}", "stages=[keypose]")
    assert str(bad) in line and "no attachment 'robot.urdf'" in line


@pytest.fixture
def read_only_dir(tmp_path: Path):
    """A folder nobody can write: mode 0o500 for a normal user; for root (who ignores modes) a read-only tmpfs mount."""
    ro = tmp_path / "ro"
    ro.mkdir()
    if os.geteuid() != 0:
        ro.chmod(stat.S_IRUSR | stat.S_IXUSR)
        yield ro
        ro.chmod(stat.S_IRWXU)
        return
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=1m", "tmpfs", str(ro)], capture_output=True, text=True)
    if mounted.returncode != 0:
        pytest.skip(f"running as root and this machine refuses a read-only tmpfs mount ({mounted.stderr.strip()})")
    try:
        yield ro
    finally:
        subprocess.run(["umount", str(ro)], check=False)


def test_read_only_run_dir(tmp_path: Path, read_only_dir: Path) -> None:
    assert not os.access(read_only_dir, os.W_OK)
    proc = swingopt_cmd(f"hydra.run.dir={read_only_dir}", *FAST, cwd=tmp_path, env_extra={"HYDRA_FULL_ERROR": "0"})
    assert proc.returncode == EXIT_CODE, proc.stderr
    line = _one_error_line(proc.stderr)
    assert "config key 'hydra.run.dir'" in line and str(read_only_dir) in line


def test_run_dir_whose_parent_is_a_file(tmp_path: Path) -> None:
    (tmp_path / "afile").write_text("x")
    proc = swingopt_cmd(f"hydra.run.dir={tmp_path / 'afile' / 'run'}", *FAST, cwd=tmp_path, env_extra={"HYDRA_FULL_ERROR": "0"})
    assert proc.returncode == EXIT_CODE, proc.stderr
    line = _one_error_line(proc.stderr)
    assert "afile" in line and ("a folder path" in line or "Not a directory" in line), line


def test_report_html_existing_as_a_directory(tmp_path: Path) -> None:
    run = tmp_path / "run"
    (run / "report.html").mkdir(parents=True)
    proc = swingopt_cmd(f"hydra.run.dir={run}", *FAST, cwd=tmp_path)
    assert proc.returncode == EXIT_CODE, proc.stderr
    line = _one_error_line(proc.stderr)
    assert "config key 'report.filename'" in line and "is a folder" in line
    assert not list(run.glob("*.mcap"))  # refused before any stage ran


def test_swingopt_report_out_is_a_directory(tmp_path: Path, pipeline_run: Path) -> None:
    out = tmp_path / "adir"
    out.mkdir()
    proc = subprocess.run([sys.executable, "-m", "swingopt.reports.cli", str(pipeline_run), "--out", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == EXIT_CODE, proc.stderr
    line = [ln for ln in proc.stderr.splitlines() if ln.startswith("swingopt-report:")]
    assert len(line) == 1 and str(out) in line[0] and "is a folder" in line[0] and "Traceback" not in proc.stderr


def test_bad_value_in_one_job_of_a_multirun(tmp_path: Path) -> None:
    proc = swingopt_cmd("-m", f"hydra.sweep.dir={tmp_path / 'sweep'}", "stages=[model]", "robot.racket.mass=0.3,nan", cwd=tmp_path,
                        env_extra={"HYDRA_FULL_ERROR": "0"})
    assert proc.returncode == EXIT_CODE, proc.stdout + proc.stderr
    assert (tmp_path / "sweep" / "0" / "model.mcap").is_file()  # the good job went on
    assert not list((tmp_path / "sweep" / "1").glob("*.mcap"))
    err = (tmp_path / "sweep" / "1" / "error.txt").read_text()
    assert "config key 'robot.racket.mass' has invalid value nan" in err
    assert "job 1 failed: " in proc.stderr and "robot.racket.mass" in proc.stderr and "1 multirun job(s) failed" in proc.stderr


@pytest.mark.slow
def test_ctrl_c_and_a_concurrent_run_into_the_same_dir(tmp_path: Path) -> None:
    """A second run into a busy run dir refuses at once; Ctrl-C ends the first with 'interrupted' and status 130,
    the finished artefacts valid and no half-written one; the dir is free again afterwards."""
    run = tmp_path / "run"
    env = {**os.environ, "HYDRA_FULL_ERROR": "0"}
    first = subprocess.Popen([sys.executable, "-m", "swingopt.pipeline.cli", f"hydra.run.dir={run}", *FAST, "stages=[offline]",
                              "offline.grid_rate_hz=5", "offline.render=false"], cwd=tmp_path, env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 120
        while not (run / "keypose.mcap").exists():
            assert first.poll() is None and time.time() < deadline, first.communicate()
            time.sleep(0.2)
        second = swingopt_cmd(f"hydra.run.dir={run}", *FAST, "stages=[keypose]", cwd=tmp_path, env_extra={"HYDRA_FULL_ERROR": "0"})
        assert second.returncode == EXIT_CODE
        assert f"in use by the run of pid {first.pid}" in _one_error_line(second.stderr)
        time.sleep(1.0)
        first.send_signal(signal.SIGINT)
        _, err = first.communicate(timeout=60)
    finally:
        if first.poll() is None:
            first.kill()
    assert first.returncode == 130 and "swingopt: interrupted" in err
    assert not (run / "offline.mcap").exists() and not list(run.glob(".*.tmp-*"))
    for name in ("model", "keypose"):
        read_artefact(run / f"{name}.mcap", expected_stage=name)
    again = swingopt_cmd(f"hydra.run.dir={run}", *FAST, "stages=[keypose]", cwd=tmp_path)
    assert again.returncode == 0, again.stderr
