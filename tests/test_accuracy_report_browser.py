"""The accuracy report (the report's first section, issue 13 item 4) in headless Chromium: every plot drawn, no script
error, the paper's figures beside the project's.

The artefacts are synthetic (tests/accuracy_fixtures.py: the stage's own draws and analysis, runs judged by a known
rule), so the measured box can be checked against the rule, independently of PyBullet.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from accuracy_fixtures import RUNS, TRUE_HALF_M, write_accuracy_artefact, write_online_sweep_artefact, write_patterns_artefact
from offline_fixtures import write_offline_artefact
from test_report_browser import _rendered_plots, _run_chromium

from swingopt.reports import builder
from swingopt.reports.sections.accuracy import SECTION_STAGE


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory):
    d = tmp_path_factory.mktemp("accuracy_report")
    grid = write_patterns_artefact(d / "patterns.mcap")
    summary = write_accuracy_artefact(d / "accuracy.mcap", grid)
    write_online_sweep_artefact(d / "online.mcap")
    write_offline_artefact(d / "offline.mcap", "paper")
    return d, builder.build_report(d), summary


def test_measured_box_follows_the_rule(run) -> None:
    """A method whose runs succeed for |e| <= h per axis: the largest box with >= 95 % success is h .. h / 0.95 wide
    (uniform draws: a box of half-width a > h succeeds in h / a of its runs), up to the sampling noise."""
    _, _, summary = run
    for m in summary.methods:
        assert m.runs == RUNS * 4 + 25 * 4  # 4 sets and the lead sweep (4 lead times x 25)
        boxes = {b.axis: b for b in m.boxes}
        for axis, k in (("x", 0), ("z", 1)):
            half = boxes[axis].half_width_m[k]
            h = TRUE_HALF_M[m.method][k]
            assert h * 0.97 <= half <= h / 0.95 * 1.05, (m.method, axis, half, h)
            assert boxes[axis].rate.rate >= 0.95
        assert m.required_accuracy_m == pytest.approx([2 * boxes["x"].half_width_m[0], 2 * boxes["z"].half_width_m[1]])


def test_accuracy_report_renders_every_plot_first_on_the_page(run, tmp_path: Path) -> None:
    _, report, _ = run
    html = report.read_text(encoding="utf-8")
    sections = re.findall(r'id="stage-([^"]+)"', html)
    assert sections[0] == SECTION_STAGE, sections  # above the per-stage sections
    head = html[html.index(f'id="stage-{SECTION_STAGE}"') : html.index(f'id="stage-{sections[1]}"')]
    for paper in ("14.6 m/s", "1.596 s", "0.05 x 0.17 m", "15.6 m/s", "-0.286 m", "+x 0.05", "-z 0.20"):
        assert paper in head, paper
    assert "required accuracy (paper)" in head and "required accuracy (balance)" in head
    # pattern map, feasible rates, success surface, success against |e|, against the lead time
    assert head.count('class="plotly-graph-div"') == 5
    n_figures = html.count('class="plotly-graph-div"')
    dom = _run_chromium(tmp_path, "--dump-dom", report.resolve().as_uri()).stdout
    body = re.search(r"<body[^>]*>", dom)
    errors = re.search(r'<pre id="js-errors">(.*?)</pre>', dom, re.S)
    assert errors is not None and errors.group(1).strip() == "", errors.group(1) if errors else dom[:500]
    assert body and 'data-status="ok"' in body.group(0), body.group(0) if body else dom[:500]
    assert f'data-plots="{n_figures}"' in body.group(0)
    assert _rendered_plots(dom) == n_figures


def test_every_figure_of_the_accuracy_grid_fits_its_column(run, tmp_path: Path) -> None:
    """The figures are drawn as the page parses: each must take one column of the grid (the same width for all), not
    the whole width it had while it stood alone in the grid (auto-fit: the first figure 1126 px wide, its second panel
    under the next figure, measured on the 5 x 5 library's report)."""
    _, report, _ = run
    dom = _run_chromium(tmp_path, "--window-size=1400,1800", "--dump-dom", report.resolve().as_uri()).stdout
    grid = dom[dom.index('class="accuracy-grid"') :]
    widths = [int(w) for w in re.findall(r'<div class="plot-container plotly".*?<svg class="main-svg"[^>]*?width="(\d+)"', grid, re.S)]
    widths = widths[:5]  # the grid's five figures (the per-stage sections follow)
    assert len(widths) == 5 and len(set(widths)) == 1 and widths[0] < 800, widths
