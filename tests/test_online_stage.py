"""The online stage end to end on a real PyBullet run: zero drift is the validate run bit for bit, a drift is
followed to the moved target, an unreachable target fails with its IK status, bad input exits 2 naming the key with
no artefact, and online.mcap gives table rows and a report that renders in headless Chromium.

The plan is the gentle hand-made swing (online_fixtures.py: the keypose artefact's initial pose, the racket arm's
shoulder moving and back, t_h = 0.9 s), so no offline optimisation runs here; the references are the validate stage's
own run (:func:`simulate` without a hook) and its exact reference builder.
"""

from __future__ import annotations

import re
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from configs import conf
from online_fixtures import write_gentle_offline
from test_report_browser import _rendered_plots, _run_chromium

from swingopt.pipeline.artefacts import read_artefact
from swingopt.pipeline.errors import EXIT_CODE
from swingopt.reports import builder
from swingopt.stages.online import OnlineStage
from swingopt.stages.online.case import CaseSpec, load_world, run_case
from swingopt.stages.online.linear import ExactReference
from swingopt.stages.online.messages import CASES_TOPIC, SWEEP_TOPIC, UPDATES_TOPIC, OnlineCase, OnlineSweep, OnlineUpdate
from swingopt.stages.validate.reference import SAMPLED
from swingopt.stages.validate.run import simulate
from swingopt.stages.validate.settings import RunSpec

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def offline(pipeline_run, swing_model, tmp_path_factory) -> Path:
    return write_gentle_offline(tmp_path_factory.mktemp("online") / "offline.mcap", swing_model, pipeline_run / "keypose.mcap")


@pytest.fixture(scope="module")
def world(offline):
    return load_world(conf(), offline)


def test_zero_drift_leaves_the_run_bit_identical_to_the_validate_stages(world):
    out = run_case(world, CaseSpec("paper", (0.0, 0.0), "single", None), keep_run=True)
    assert out.run is not None and not out.run.splices
    assert all(r.result.status == "unchanged" and r.reference_samples == 0 for r in out.records)
    plain = simulate(world.sm, world.physics.reference, replace(RunSpec.of(conf().validate, "nominal"), progress_every_s=0.0))
    assert out.run.arrays.keys() == plain.arrays.keys()
    for key in plain.arrays:
        assert out.run.arrays[key].tobytes() == plain.arrays[key].tobytes(), key
    assert out.run.verdict == plain.verdict and out.run.summary == plain.summary
    m = out.message
    assert m.success and m.hit_error_m is not None and m.hit_error_m < 0.02 and m.updates_applied == 0


def test_a_drift_is_followed_to_the_moved_target(world):
    out = run_case(world, CaseSpec("paper", (0.02, -0.06), "single", None), keep_run=True)
    m, recs = out.message, out.records
    assert m.success, m.detail
    assert m.hit_error_m < 0.02 and m.normal_error_deg < 10.0
    applied = [r for r in recs if r.result.applied]
    assert len(applied) == len(recs) - 1 and recs[0].result.status == "unchanged"  # r(0) = r_0
    for r in applied:  # each update's plan meets its target at t_h
        assert np.linalg.norm(r.result.planned.position - r.target) < 1e-6
    goal = np.array(m.target_at_end_m)
    assert np.linalg.norm(goal - world.plan.hit_position - [0.02 * m.last_update_s, 0.0, -0.06 * m.last_update_s]) < 1e-12
    # from t_end on the robot tracks the exact rebuild of the final plan
    ctrl = np.array(world.plan.ctrl)
    ctrl[:, world.plan.arm_columns] = recs[-1].arm_ctrl
    k = recs[-1].sample
    exact = ExactReference(world.plan, world.physics.builder).window(ctrl, k, len(world.physics.reference.t))
    for name in SAMPLED:
        np.testing.assert_allclose(getattr(out.run.reference, name)[k:], getattr(exact, name), rtol=0, atol=1e-9, err_msg=name)
    assert np.abs(out.run.reference.q[k:] - world.physics.reference.q[k:]).max() > 0.01  # and it is not the offline plan


def test_a_target_out_of_reach_fails_with_its_ik_status(world):
    out = run_case(world, CaseSpec("paper", (0.0, 10.0), "single", None))
    m = out.message
    assert not m.success and m.updates_flagged >= 1
    flagged = [r.result for r in out.records if r.result.flagged]
    assert flagged[0].status == "ik_out_of_reach" and flagged[0].ik_status == "out_of_reach" and flagged[0].qp_status == "not_run"
    assert m.first_flag.startswith("ik_out_of_reach")
    if m.verdict.success:  # the plan it kept executes: the miss is the cause
        assert m.status == "hit_error" and m.cause == "ik_out_of_reach"


def _cli(tmp: Path, *overrides: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "swingopt.pipeline.cli", f"hydra.run.dir={tmp / 'run'}", "stages=[online]", *overrides],
                            cwd=tmp, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


BAD = {
    "nan_rate": (("online.delta_r_m_s=[nan,0.0]",), ("online.delta_r_m_s", "finite")),
    "inf_rate": (("online.delta_r_m_s=[0.0,inf]",), ("online.delta_r_m_s", "finite")),
    "zero_period": (("online.update_period_s=0",), ("online.update_period_s", "0 < x")),
    "negative_period": (("online.update_period_s=-0.065",), ("online.update_period_s", "0 < x")),
    "t_end_before_0": (("online.stop_before_hit_s=0.95",), ("online.stop_before_hit_s", "t_h = 0.9000 s")),
    "t_end_at_t_h": (("online.stop_before_hit_s=0",), ("online.stop_before_hit_s", "0 < x")),
    "unknown_method": (("online.methods=[foo]",), ("online.methods", "'paper'")),
}


def test_bad_input_exits_2_naming_the_key_and_writes_no_artefact(offline, pipeline_run, swing_model, tmp_path):
    armless = write_gentle_offline(tmp_path / "armless" / "offline.mcap", swing_model, pipeline_run / "keypose.mcap", drop_arm=True)
    cases = dict(BAD)
    cases["no_racket_arm"] = ((), (str(armless), "has no racket arm"))
    procs = {}
    for name, (overrides, _) in cases.items():
        (tmp_path / name).mkdir()
        given = armless if name == "no_racket_arm" else offline
        procs[name] = _cli(tmp_path / name, f"inputs.offline={given}", *overrides)
    for name, proc in procs.items():
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == EXIT_CODE, (name, err[-2000:])
        for text in cases[name][1]:
            assert text in err, (name, text, err[-2000:])
        assert len(err.strip().splitlines()) <= 3, (name, err)  # one clear line, no traceback
        assert not list((tmp_path / name).rglob("online.mcap")), name


@pytest.fixture(scope="module")
def swept(offline, tmp_path_factory) -> Path:
    """online.mcap of a CLI run with a tiny sweep: +z bisection to 0.01 m/s (one probe) and a 2 x 2 map."""
    tmp = tmp_path_factory.mktemp("online_cli")
    proc = _cli(tmp, f"inputs.offline={offline}", "online.delta_r_m_s=[0.0,-0.04]", "online.sweep.enabled=true",
                "online.sweep.directions=[+z]", "online.sweep.max_rate_m_s=0.015", "online.sweep.map_points=[2,2]",
                "online.sweep.map_x_m_s=[-0.02,0.02]", "online.sweep.map_z_m_s=[-0.04,0.04]", "online.sweep.n_jobs=1",
                "online.sweep.progress=false")
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err[-3000:]
    return tmp / "run"


def test_the_artefact_holds_every_update_case_and_sweep_cell(swept):
    art = read_artefact(swept / "online.mcap", expected_stage="online")
    updates = [u for _, u in art.read(UPDATES_TOPIC, OnlineUpdate)]
    cases = [c for _, c in art.read(CASES_TOPIC, OnlineCase)]
    (sweep,) = [s for _, s in art.read(SWEEP_TOPIC, OnlineSweep)]
    assert len(cases) == 1 and cases[0].updates == len(updates) == 13  # 0, 65 ms, ... 0.715 s and t_end = 0.734 s
    assert [b.direction for b in sweep.bisections] == ["+z"] and len(sweep.map_cases) == 4
    assert [len(u.planned_normal_speed_m_s) for u in updates] == [len(updates[0].planned_sweet_spot_z_m)] * len(updates)
    rows = OnlineStage.table_rows(art)
    assert len(rows) == 1 + len(sweep.bisections[0].probes) + 4
    assert {r["kind"] for r in rows} == {"single", "bisection", "map"}
    assert all(isinstance(r["success"], bool) and r["case_status"] in ("success", "validator", "hit_error", "normal_error") for r in rows)
    assert not {"job", "overrides", "status", "error"} & set(rows[0])  # swingopt-aggregate's job columns stay its own


def test_the_online_report_renders_in_headless_chromium(swept, tmp_path):
    report = builder.build_report(swept)
    html = report.read_text(encoding="utf-8")
    assert 'id="stage-online"' in html and "Fig. 13" in html and "Success map" in html
    online = html[html.index('id="stage-online"'):]
    online = online[:online.find("<section", 1)] if "<section" in online[1:] else online
    assert online.count('class="plotly-graph-div"') == 4  # Figs. 13 and 14, the map, the latency histogram
    n = html.count('class="plotly-graph-div"')  # and those of the sections drawn from several artefacts (accuracy)
    dom = _run_chromium(tmp_path, "--dump-dom", report.resolve().as_uri()).stdout
    body = re.search(r"<body[^>]*>", dom)
    errors = re.search(r'<pre id="js-errors">(.*?)</pre>', dom, re.S)
    assert errors is not None and errors.group(1).strip() == "", errors.group(1) if errors else dom[:500]
    assert body and 'data-status="ok"' in body.group(0)
    assert _rendered_plots(dom) == n


def test_the_ball_comes_to_the_moved_target(offline):
    world = load_world(conf("online.ball=true"), offline)
    m = run_case(world, CaseSpec("paper", (0.02, -0.06), "single", None)).message
    assert m.ball and m.ball_record is not None and m.ball_record.hit
    assert m.ball_aim_error_m is not None and m.ball_aim_error_m < 0.005  # aimed at r(t_end) (t_h's sample: < 1 ms off)
    assert m.ball_record.exit_speed_m_s is not None and m.ball_record.exit_speed_m_s > 1.0
    assert m.summary.after_hit is not None  # the run went on to t_h + 0.3 s: the balance after the hit
