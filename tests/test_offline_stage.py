"""The offline stage end to end on a small problem: solve, verify at 1 kHz, artefact, report, failure paths."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import swingopt_cmd

from swingopt.pipeline.artefacts import read_artefact
from swingopt.pipeline.errors import EXIT_CODE

SMALL = (
    "stages=[offline]", "offline.n_ctrl=11", "offline.grid_rate_hz=10", "offline.sole_band_m=1e-3", "offline.sole_band_rad=2e-3",
    "offline.band_schedule=[]", "offline.max_sole_drift_m=5e-3", "offline.max_sole_drift_rad=1e-2", "offline.refinements=3",
    "offline.sample_rate_hz=100", "offline.render=false", "keypose.render=false",
)


@pytest.fixture(scope="module")
def small_run(tmp_path_factory) -> Path:
    base = tmp_path_factory.mktemp("offline")
    run = base / "run"
    proc = swingopt_cmd(f"hydra.run.dir={run}", *SMALL, cwd=base, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    (run / "stdout.txt").write_text(proc.stdout)
    return run


def test_offline_artefact_holds_spline_samples_margins_and_solver_log(small_run):
    art = read_artefact(small_run / "offline.mcap", expected_stage="offline")
    spline = art.first("/offline/spline")
    assert spline["n_ctrl"] == 11 and spline["degree"] == 5 and len(spline["dof_names"]) == 39
    assert np.array(spline["control_points"]).shape == (11, 39)
    assert art.channels["/offline/samples"].message_count == 261  # 100 Hz over 2.6 s, both ends
    margins = art.first("/offline/margins")
    assert margins["grid_rate_hz"] == 1000.0
    names = {f["name"] for f in margins["families"]}
    assert {"joint_position", "joint_velocity", "hit_pose", "sole_position", "sole_rotation", "zmp", "collision"} <= names
    assert all(f["ok"] for f in margins["families"] if f["hard"])
    solver = art.first("/offline/solver")
    assert solver["solver"] == "casadi_ipopt" and solver["refine_solver"] == "snopt"
    assert solver["n_jac"] > 0 and solver["wall_time_s"] > 0 and solver["iterations"] > 0
    summary = art.first("/offline/summary")
    assert 0.6 <= summary["hit_time_s"] <= 2.0
    assert 0 < summary["speed_at_hit_m_s"] <= summary["speed_bound_m_s"]
    assert summary["peak_speed_m_s"] >= summary["speed_at_hit_m_s"] - 1e-9


def test_samples_are_consistent_with_the_spline(small_run):
    """The dense samples equal the stored spline evaluated independently with SciPy."""
    from scipy.interpolate import BSpline

    art = read_artefact(small_run / "offline.mcap")
    spline = art.first("/offline/spline")
    curve = BSpline(np.array(spline["knots"]), np.array(spline["control_points"]), spline["degree"])
    msgs = [m for _, m in art.messages("/offline/samples")]
    for m in msgs[::37]:
        np.testing.assert_allclose(m["q"], curve(m["t"]), atol=1e-9)
        np.testing.assert_allclose(m["qd"], curve.derivative(1)(m["t"]), atol=1e-7)
    # velocity limits hold on the samples (Eq. 12 by the convex hull property)
    qd = np.array([m["qd"] for m in msgs])[:, 6:]
    assert np.all(np.abs(qd) <= np.array(spline["velocity_limits_rad_s"]) + 1e-9)


def test_report_has_the_offline_section(small_run):
    html = (small_run / "report.html").read_text()
    assert "Offline swing optimisation (paper preset)" in html
    assert "1.596" in html and "14.6" in html


def test_progress_is_logged(small_run):
    log = (small_run / "cli.log").read_text()
    assert "offline: band 1/1" in log and "verification on a 1000 Hz grid" in log and "kinematic bound" in log


def test_infeasible_margin_exits_nonzero_naming_the_family(tmp_path):
    run = tmp_path / "run"
    proc = swingopt_cmd(f"hydra.run.dir={run}", *SMALL, "offline.zmp_margin_m=0.5", cwd=tmp_path)
    assert proc.returncode == EXIT_CODE
    assert "constraint family 'zmp' cannot be met" in proc.stderr and "offline.zmp_margin_m" in proc.stderr
    assert not (run / "offline.mcap").exists()


def test_unmet_constraint_fails_with_the_margin_table(tmp_path):
    """Too few iterations: the 1 kHz verification finds violated hard constraints and the stage fails with its table."""
    run = tmp_path / "run"
    proc = swingopt_cmd(f"hydra.run.dir={run}", *SMALL, "offline.max_iterations=2", "offline.refinements=0", "offline.solver=slsqp", cwd=tmp_path)
    assert proc.returncode == EXIT_CODE, proc.stderr[-2000:]
    assert "hard constraint" in proc.stderr and "family" in proc.stderr and "worst margin" in proc.stderr
    assert not (run / "offline.mcap").exists()
