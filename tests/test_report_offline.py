"""Tests of the ``offline`` report section, its figure helpers, and a headless-Chromium render.

The browser test needs ``/usr/bin/chromium`` (see ``test_report_browser``); it fails, never skips, without it.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from offline_fixtures import (
    ARM_JOINTS,
    ARM_LIMITS_RAD_S,
    MARGIN_FAMILIES,
    PRESETS,
    expected_summary,
    write_offline_artefact,
)
from report_fixtures import write_plain_artefact
from test_report_browser import _rendered_plots, _run_chromium

from swingopt.pipeline.artefacts import ArtefactWriter, read_artefact
from swingopt.reports import builder, figures
from swingopt.stages.offline.messages import SAMPLES_TOPIC, SOLVER_TOPIC, SPLINE_TOPIC, BSplineMessage
from swingopt.stages.offline.report import STAGE, render_offline

FIGURE_MARK = 'class="plotly-graph-div"'
PLOT_TITLES = ("cf. Fig. 5", "cf. Fig. 6", "ZMP path and COM projection", "Solver convergence")


def _section(html: str, anchor: str) -> str:
    m = re.search(rf'<section class="stage" id="{anchor}".*?</section>', html, re.S)
    assert m, f"no section {anchor}"
    return m.group(0)


def _rows(sec: str, table_cls: str) -> list[str]:
    m = re.search(rf'<table class="data {table_cls}">.*?<tbody>(.*?)</tbody>', sec, re.S)
    assert m, f"no table {table_cls}"
    return re.findall(r"<tr[^>]*>.*?</tr>", m.group(1), re.S)


def _cells(row: str) -> list[str]:
    return [re.sub(r"<[^>]+>", "", c) for c in re.findall(r"<td[^>]*>(.*?)</td>", row, re.S)]


@pytest.fixture(scope="module")
def offline_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """An offline-only run: the paper preset (friction margin violated) and the extended preset."""
    run = tmp_path_factory.mktemp("offline_run")
    write_offline_artefact(run / "offline.mcap", "paper", violated=("friction",))
    write_offline_artefact(run / "offline_extended.mcap", "extended")
    return run, builder.build_report(run).read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def paper_sec(offline_run: tuple[Path, str]) -> str:
    return _section(offline_run[1], "stage-offline")


# --------------------------------------------------------------------------- registry and titles


def test_offline_renderer_registered_and_titles_name_the_preset(offline_run: tuple[Path, str]) -> None:
    assert builder.renderer_for(STAGE) is render_offline
    _, html = offline_run
    # two offline artefacts with summaries: the presets comparison follows them
    assert re.findall(r'<section class="stage" id="([^"]+)"', html) == [
        "stage-offline", "stage-offline-2", "stage-offline-presets"]
    assert "Offline swing optimisation (paper preset)" in _section(html, "stage-offline")
    assert "Offline swing optimisation (extended preset)" in _section(html, "stage-offline-2")
    assert '<a href="#stage-offline-2">Offline swing optimisation (extended preset)</a>' in html


# --------------------------------------------------------------------------- summary tables


def test_comparison_table_against_the_paper(paper_sec: str) -> None:
    s = expected_summary("paper")
    rows = {c[0]: c for c in map(_cells, _rows(paper_sec, "comparison"))}
    assert rows["hitting time t_h [s]"] == ["hitting time t_h [s]", "1.584", "1.596", "-0.012 (-0.8 %)"]
    peak = rows["peak normal speed [m/s]"]
    assert peak[1:3] == [f"{s['peak_speed_m_s']:.2f}", "14.60"]
    assert peak[3].startswith(f"{s['peak_speed_m_s'] - 14.6:+.2f}")
    assert rows["normal speed at t_h [m/s]"][1] == f"{s['speed_at_hit_m_s']:.2f}"
    assert rows["normal speed at t_h [m/s]"][2] == "–"  # the paper's summary gives no separate speed at t_h
    assert rows["time of the peak [s]"][1] == f"{s['peak_time_s']:.3f}"


def test_solve_table_bound_binding_and_timing(paper_sec: str) -> None:
    s, p = expected_summary("paper"), PRESETS["paper"]
    rows = {c[0]: c[1] for c in map(_cells, _rows(paper_sec, "solve"))}
    assert rows["preset"] == "paper"
    assert rows["kinematic speed bound at t_h"] == "17.45 m/s"
    assert rows["achieved / bound"] == f"{100 * s['speed_at_hit_m_s'] / 17.45:.1f} %"
    assert rows["binding constraints at t_h"] == "joint_velocity:RARM_JOINT4, joint_position:RARM_JOINT3"
    assert rows["solver"] == "SLSQP (scipy)" and "success" in rows["status"]
    assert rows["iterations"] == str(int(p["iterations"]))
    assert rows["solve wall time"] == "41.70 s"
    assert rows["evaluations"] == "47 function, 39 Jacobian"
    assert rows["time split"].startswith("objective + constraints 12.93 s (31 %), Jacobians 24.19 s (58 %), other")
    assert "<summary>settings (7)</summary>" in paper_sec


# --------------------------------------------------------------------------- margins


def test_margin_table_rows_and_failing_row_is_red(paper_sec: str) -> None:
    rows = _rows(paper_sec, "margins")
    assert [_cells(r)[0] for r in rows] == [f[0] for f in MARGIN_FAMILIES]
    by_name = dict(zip((f[0] for f in MARGIN_FAMILIES), rows))
    friction = by_name["friction"]
    assert friction.startswith('<tr class="violated">')
    cells = _cells(friction)
    assert cells[2] == "-0.0127" and cells[7] == "soft" and cells[8] == "VIOLATED"
    assert '<td class="dev">-0.0127</td>' in friction
    for name, row in by_name.items():
        if name != "friction":
            assert "violated" not in row and _cells(row)[8] == "ok", name
    assert _cells(by_name["joint_velocity"])[2:4] == ["0.0637", "rad/s"]
    assert _cells(by_name["torque"])[7] == "hard"
    assert _cells(by_name["sole_position"])[6] == "–"  # time_s null
    assert "table.margins tr.violated td { background: var(--bad)" in paper_sec  # the red rule
    assert "1 of 9 families violated" in paper_sec


def test_extended_preset_all_margins_ok(offline_run: tuple[Path, str]) -> None:
    sec = _section(offline_run[1], "stage-offline-2")
    assert "violated" not in "".join(_rows(sec, "margins"))
    assert "All 9 constraint families within tolerance" in sec
    assert ">1.552<" in sec and "16.87" in sec


# --------------------------------------------------------------------------- plots and strip


def test_all_plots_and_the_strip_are_present(offline_run: tuple[Path, str]) -> None:
    _, html = offline_run
    for anchor in ("stage-offline", "stage-offline-2"):
        sec = _section(html, anchor)
        assert sec.count(FIGURE_MARK) == 4, anchor
        for title in PLOT_TITLES:
            assert title in sec, (anchor, title)
        assert re.search(r'<img src="data:image/png;base64,[A-Za-z0-9+/=]{100,}" alt="swing snapshots">', sec)
    assert html.count(FIGURE_MARK) == 8


def test_arm_velocity_figure_has_limits_per_joint() -> None:
    t = np.linspace(0.0, 2.6, 50)
    vel = {j: np.sin(t + i) for i, j in enumerate(ARM_JOINTS)}
    fig = figures.joint_velocity_figure(t, vel, dict(zip(ARM_JOINTS, ARM_LIMITS_RAD_S)), hit_time_s=1.6)
    curves = [tr for tr in fig.data if tr.name in ARM_JOINTS]
    limits = [tr for tr in fig.data if tr.name == "± velocity limit"]
    assert [c.name for c in curves] == ARM_JOINTS
    assert len(limits) == 16 and all(tr.line.dash == "dash" for tr in limits)
    assert sorted({abs(float(tr.y[0])) for tr in limits}) == sorted(set(ARM_LIMITS_RAD_S))
    assert sum(bool(tr.showlegend) for tr in limits) == 1
    assert sum(1 for sh in fig.layout.shapes if sh.x0 == 1.6) == 8  # t_h in every panel


def test_speed_figure_marks_hit_time_peak_and_paper() -> None:
    t = np.linspace(0, 2.6, 100)
    fig = figures.normal_speed_figure(t, 14 * np.exp(-((t - 1.6) / 0.2) ** 2), hit_time_s=1.584,
                                      peak=(1.59, 14.3), bound_m_s=17.0, reference=(1.596, 14.6, "paper"))
    names = [tr.name for tr in fig.data]
    assert names == ["normal speed", "peak", "paper"]
    assert [float(v) for v in fig.data[1].x] == [1.59] and [float(v) for v in fig.data[1].y] == [14.3]
    xs = [sh.x0 for sh in fig.layout.shapes]
    assert 1.584 in xs  # vertical t_h line
    assert any(sh.y0 == 17.0 for sh in fig.layout.shapes)  # bound


def test_zmp_and_convergence_figures() -> None:
    sq = [[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]]
    path = [[0.0, 0.0], [0.01, 0.02], [0.03, -0.01]]
    fig = figures.zmp_path_figure(sq, sq, sq, path, com_xy=[[0.0, 0.0], [0.01, 0.0]])
    names = [tr.name for tr in fig.data]
    assert names == ["left sole", "right sole", "support polygon", "ZMP", "COM (ground projection)",
                     "ZMP start", "ZMP end"]
    assert [float(fig.data[5].x[0]), float(fig.data[6].x[0])] == [0.0, pytest.approx(0.03)]
    conv = figures.convergence_figure([0, 1, 2], [3.0, 8.0, 9.0], [0.1, 0.0, 1e-9])
    assert conv.layout.yaxis2.type == "log"
    assert np.isnan(conv.data[1].y[1]) and float(conv.data[1].y[2]) == pytest.approx(1e-9)


# --------------------------------------------------------------------------- robustness


def test_plain_offline_artefact_falls_back_to_generic(tmp_path: Path) -> None:
    art = read_artefact(write_plain_artefact(tmp_path / "offline.mcap", "offline"))
    sec = render_offline(art)
    assert sec.title == "Offline swing optimisation"
    assert "none of the offline channels" in sec.html and "No dedicated renderer" in sec.html
    assert FIGURE_MARK not in sec.html


def test_missing_strip_and_malformed_channel_leave_the_rest(tmp_path: Path) -> None:
    path = write_offline_artefact(tmp_path / "offline.mcap", "paper", with_strip=False)
    art = read_artefact(path)
    sec = render_offline(art)
    assert "no <code>swing_strip.png</code> attachment" in sec.html and "<img" not in sec.html
    assert sec.html.count(FIGURE_MARK) == 4
    # channels of the offline schema names whose messages do not decode as the typed messages: notes naming the
    # missing fields, the rest of the section stays (the spline is there)
    bad = tmp_path / "bad.mcap"
    with ArtefactWriter(bad, "offline") as w:
        w.add_channel(SOLVER_TOPIC, "swingopt.SolverLog", {"type": "object"})
        w.write(SOLVER_TOPIC, {"solver": "X", "status": "?", "success": False, "wall_time_s": 1.0}, 0)
        w.add_channel(SAMPLES_TOPIC, "swingopt.SwingSample", {"type": "object"})
        w.write(SAMPLES_TOPIC, {"t": 0.0, "normal_speed": 1.0}, 0)
        w.add_channel(SPLINE_TOPIC, BSplineMessage)
        w.write(SPLINE_TOPIC, art.read_first(SPLINE_TOPIC, BSplineMessage), 0)
        w.set_provenance(art.provenance)
    sec = render_offline(read_artefact(bad))
    notes = re.findall(r'<p class="note malformed">(.*?)</p>', sec.html, re.S)
    assert any("/offline/solver" in n and "fields missing" in n and "iterations" in n for n in notes), notes
    assert any("/offline/samples" in n and "the sample plots are left out" in n for n in notes), notes
    assert "B-spline: degree 5, 14 control points" in sec.html
    assert sec.html.count(FIGURE_MARK) == 0


# --------------------------------------------------------------------------- browser


def test_offline_only_report_renders_in_chromium(offline_run: tuple[Path, str], tmp_path: Path) -> None:
    run, html = offline_run
    n_figures = html.count(FIGURE_MARK)
    assert n_figures == 8
    dom = _run_chromium(tmp_path, "--dump-dom", (run / "report.html").resolve().as_uri()).stdout
    body = re.search(r"<body[^>]*>", dom)
    assert body, dom[:500]
    errors = re.search(r'<pre id="js-errors">(.*?)</pre>', dom, re.S)
    assert errors is not None and errors.group(1).strip() == "", f"JavaScript errors: {errors.group(1)}"
    assert 'data-status="ok"' in body.group(0), body.group(0)
    assert f'data-plots="{n_figures}"' in body.group(0), body.group(0)
    assert _rendered_plots(dom) == n_figures
