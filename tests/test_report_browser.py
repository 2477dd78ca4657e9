"""Open the report in headless Chromium: scripts run without errors and every plot renders.

Needs ``/usr/bin/chromium`` (Debian: ``apt-get install chromium``); the tests fail,
never skip, without it.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import zlib
from pathlib import Path

import pytest
from offline_fixtures import write_offline_artefact
from report_fixtures import write_keypose_artefact, write_plain_artefact

from swingopt.reports import builder

CHROMIUM = Path("/usr/bin/chromium")
TIMEOUT_S = 90
SHOT_COPY = Path("/tmp/report_shot.png")
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--virtual-time-budget=15000",
]


def _chromium() -> str:
    if not CHROMIUM.is_file():
        pytest.fail(f"{CHROMIUM} not found: the browser tests need Chromium; run `apt-get install chromium`")
    return str(CHROMIUM)


def _run_chromium(tmp: Path, *args: str) -> subprocess.CompletedProcess[str]:
    cmd = [_chromium(), *FLAGS, f"--user-data-dir={tmp / 'profile'}", *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT_S, check=False)
    assert proc.returncode == 0, f"chromium exited {proc.returncode}: {proc.stderr[-2000:]}"
    return proc


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run = tmp_path_factory.mktemp("browser_run")
    write_keypose_artefact(run / "keypose.mcap")
    write_plain_artefact(run / "offline.mcap", "offline")
    return builder.build_report(run)


def _rendered_plots(dom: str) -> int:
    """Count plotly graph divs whose subtree holds a rendered ``main-svg``."""
    starts = [m.start() for m in re.finditer(r'<div[^>]*class="plotly-graph-div[^"]*"', dom)]
    bounds = starts[1:] + [len(dom)]
    return sum("main-svg" in dom[a:b] for a, b in zip(starts, bounds))


def test_report_renders_without_errors(report: Path, tmp_path: Path) -> None:
    n_figures = report.read_text(encoding="utf-8").count('class="plotly-graph-div"')
    assert n_figures == 3
    dom = _run_chromium(tmp_path, "--dump-dom", report.resolve().as_uri()).stdout
    body = re.search(r"<body[^>]*>", dom)
    assert body, f"no <body> in the dumped DOM: {dom[:500]!r}"
    errors = re.search(r'<pre id="js-errors">(.*?)</pre>', dom, re.S)
    assert errors is not None
    assert errors.group(1).strip() == "", f"JavaScript errors: {errors.group(1)}"
    assert 'data-status="ok"' in body.group(0), body.group(0)
    assert f'data-plots="{n_figures}"' in body.group(0), body.group(0)
    assert _rendered_plots(dom) == n_figures
    assert dom.count('class="main-svg"') >= n_figures


def _png_pixel_bytes(png: bytes) -> tuple[int, int, bytes]:
    """Width, height and the (still filtered) decompressed image data of a PNG."""
    assert png[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    pos, idat, width, height = 8, b"", 0, 0
    while pos < len(png):
        n = int.from_bytes(png[pos : pos + 4], "big")
        kind = png[pos + 4 : pos + 8]
        data = png[pos + 8 : pos + 8 + n]
        if kind == b"IHDR":
            width, height = int.from_bytes(data[:4], "big"), int.from_bytes(data[4:8], "big")
        elif kind == b"IDAT":
            idat += data
        pos += 12 + n
    return width, height, zlib.decompress(idat)


def test_screenshot_is_not_blank(report: Path, tmp_path: Path) -> None:
    shot = tmp_path / "shot.png"
    _run_chromium(tmp_path, f"--screenshot={shot}", "--window-size=1280,2400", report.resolve().as_uri())
    assert shot.is_file() and shot.stat().st_size > 10_000
    width, height, pixels = _png_pixel_bytes(shot.read_bytes())
    assert (width, height) == (1280, 2400)
    # A uniform page has a handful of distinct (filtered) byte values; a rendered one has nearly all 256.
    assert len(set(pixels)) > 128
    shutil.copyfile(shot, SHOT_COPY)


def test_real_pipeline_report_renders_without_errors(pipeline_run: Path, tmp_path: Path) -> None:
    """The report of an actual ``swingopt`` run (model + keypose) renders every plot with no script error."""
    report = pipeline_run / "report.html"
    html = report.read_text(encoding="utf-8")
    n_figures = html.count('class="plotly-graph-div"')
    assert n_figures >= 3
    assert 'id="stage-model"' in html or "stage-model" in html
    dom = _run_chromium(tmp_path, "--dump-dom", report.resolve().as_uri()).stdout
    body = re.search(r"<body[^>]*>", dom)
    errors = re.search(r'<pre id="js-errors">(.*?)</pre>', dom, re.S)
    assert errors is not None and errors.group(1).strip() == "", errors.group(1) if errors else dom[:500]
    assert 'data-status="ok"' in body.group(0), body.group(0)
    assert _rendered_plots(dom) == n_figures
    assert dom.count("<img") >= 3  # the three TinyRenderer pose pictures


def test_presets_comparison_report_renders_without_errors(tmp_path: Path) -> None:
    """A paper run with the extended preset's artefact included: every plot renders, no script error."""
    (tmp_path / "paper").mkdir()
    (tmp_path / "ext").mkdir()
    write_offline_artefact(tmp_path / "paper" / "offline.mcap", "paper")
    write_offline_artefact(tmp_path / "ext" / "offline.mcap", "extended")
    report = builder.build_report(tmp_path / "paper", include=[tmp_path / "ext" / "offline.mcap"])
    n_figures = report.read_text(encoding="utf-8").count('class="plotly-graph-div"')
    assert n_figures == 8
    dom = _run_chromium(tmp_path, "--dump-dom", report.resolve().as_uri()).stdout
    body = re.search(r"<body[^>]*>", dom)
    errors = re.search(r'<pre id="js-errors">(.*?)</pre>', dom, re.S)
    assert errors is not None and errors.group(1).strip() == "", errors.group(1) if errors else dom[:500]
    assert body and 'data-status="ok"' in body.group(0), body.group(0) if body else dom[:500]
    assert _rendered_plots(dom) == n_figures
    assert 'id="stage-offline-presets"' in dom and '<table class="data presets">' in dom
