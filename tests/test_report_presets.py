"""The "Offline presets side by side" section, ``build_report(include=...)``, ``swingopt-report --include``
and ``report.include``.

Two synthetic offline artefacts (``offline_fixtures``) in two run folders: the paper
preset without the families beyond the paper (torque, friction, yaw moment: "off"),
the extended preset with a violated ZMP margin and no sole-rotation record ("–").
"""

from __future__ import annotations

import html as htmllib
import re
import subprocess
import sys
from pathlib import Path

import pytest
from configs import conf
from conftest import QUICK, swingopt_cmd
from offline_fixtures import MARGIN_FAMILIES, PRESETS, VIOLATED_MARGIN, write_offline_artefact
from report_fixtures import write_keypose_artefact

from swingopt.pipeline.artefacts import read_artefact
from swingopt.pipeline.errors import EXIT_CODE, ArtefactError, ConfigError
from swingopt.reports import builder, cli
from swingopt.reports.hook import ReportHook
from swingopt.reports.sections.presets import TITLE
from swingopt.stages.offline.messages import (
    MARGINS_TOPIC,
    SOLVER_TOPIC,
    SUMMARY_TOPIC,
    ConstraintMargins,
    FamilyMargin,
    OfflineSummary,
    SolverLog,
)

ALL_FAMILIES = [f[0] for f in MARGIN_FAMILIES]
PAPER_FAMILIES = [f for f in ALL_FAMILIES if f not in ("torque", "friction", "yaw_moment")]
EXTENDED_FAMILIES = [f for f in ALL_FAMILIES if f != "sole_rotation"]
DASH = "–"


def _section(page: str, anchor: str) -> str:
    m = re.search(rf'<section class="stage" id="{anchor}".*?</section>', page, re.S)
    assert m, f"no section {anchor}"
    return m.group(0)


def _text(cell: str) -> str:
    return htmllib.unescape(re.sub(r"<[^>]+>", "", cell)).strip()


def _table(sec: str) -> tuple[list[str], dict[str, list[str]]]:
    """Headings and ``{row label: cells after the label}`` of the presets table."""
    m = re.search(r'<table class="data presets"><thead>(.*?)</thead><tbody>(.*?)</tbody>', sec, re.S)
    assert m, "no presets table"
    heads = [_text(h) for h in re.findall(r"<th[^>]*>(.*?)</th>", m.group(1), re.S)]
    rows = {}
    for r in re.findall(r"<tr[^>]*>(.*?)</tr>", m.group(2), re.S):
        cells = [_text(c) for c in re.findall(r"<td[^>]*>(.*?)</td>", r, re.S)]
        rows[cells[0]] = cells[1:]
    return heads, rows


def _close(text: str, value: float, decimals: int) -> None:
    assert text != DASH, f"expected {value}, got a dash"
    assert abs(float(text) - value) <= 0.5 * 10.0**-decimals + 1e-12, (text, value)


def _data(path: Path) -> tuple[OfflineSummary, SolverLog, dict[str, FamilyMargin]]:
    art = read_artefact(path)
    margins = {f.name: f for f in art.read_first(MARGINS_TOPIC, ConstraintMargins).families}
    return art.read_first(SUMMARY_TOPIC, OfflineSummary), art.read_first(SOLVER_TOPIC, SolverLog), margins


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("presets")
    paper, ext = base / "paper", base / "ext"
    paper.mkdir()
    ext.mkdir()
    write_keypose_artefact(paper / "keypose.mcap", with_images=False)
    write_offline_artefact(paper / "offline.mcap", "paper", families=PAPER_FAMILIES)
    write_offline_artefact(ext / "offline.mcap", "extended", violated=("zmp",), families=EXTENDED_FAMILIES)
    return {"base": base, "paper": paper, "ext": ext, "ext_file": ext / "offline.mcap"}


@pytest.fixture(scope="module")
def page(runs: dict[str, Path]) -> str:
    out = builder.build_report(runs["paper"], include=[runs["ext_file"]])
    assert out == runs["paper"] / "report.html"
    return out.read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def presets_sec(page: str) -> str:
    return _section(page, "stage-offline-presets")


# --------------------------------------------------------------------------- sections and anchors


def test_both_offline_sections_then_the_comparison(page: str, runs: dict[str, Path]) -> None:
    anchors = re.findall(r'<section class="stage" id="([^"]+)"', page)
    assert anchors == ["stage-keypose", "stage-offline", "stage-offline-2", "stage-offline-presets"]
    assert len(set(anchors)) == len(anchors)
    assert "Offline swing optimisation (paper preset)" in _section(page, "stage-offline")
    ext_sec = _section(page, "stage-offline-2")
    assert "Offline swing optimisation (extended preset)" in ext_sec
    assert f'<span class="file">{runs["ext_file"]}</span>' in ext_sec  # an included artefact shows its path
    assert f'<a href="#stage-offline-presets">{TITLE}</a>' in page
    assert f"included <code>{runs['ext_file']}</code>" in page and "· 3 artefacts" in page


def test_table_figures_equal_the_summaries(presets_sec: str, runs: dict[str, Path]) -> None:
    heads, rows = _table(presets_sec)
    assert heads == ["quantity", "paper", "extended", "paper (reported)"]
    assert rows["section"][:2] == ["paper", "extended"]
    assert '<a href="#stage-offline">paper</a>' in presets_sec
    assert '<a href="#stage-offline-2">extended</a>' in presets_sec
    for col, path in enumerate((runs["paper"] / "offline.mcap", runs["ext_file"])):
        summary, solver, _ = _data(path)
        _close(rows["hit time t_h [s]"][col], summary.hit_time_s, 3)
        _close(rows["normal speed at t_h [m/s]"][col], summary.speed_at_hit_m_s, 2)
        _close(rows["peak normal speed [m/s]"][col], summary.peak_speed_m_s, 2)
        _close(rows["kinematic speed bound at t_h [m/s]"][col], summary.speed_bound_m_s, 2)
        _close(rows["achieved / bound [%]"][col], 100.0 * summary.speed_ratio_to_bound, 1)
        _close(rows["solve wall time [s]"][col], solver.wall_time_s, 1)
        assert rows["iterations"][col] == str(solver.iterations)
    preset = PRESETS["extended"]
    assert rows["solve wall time [s]"][1] == f"{preset['wall_time_s']:.1f}"
    assert rows["iterations"] == [str(int(PRESETS["paper"]["iterations"])), str(int(preset["iterations"])), DASH]
    # the paper's reported figures as the reference column
    assert rows["hit time t_h [s]"][2] == "1.596" and rows["peak normal speed [m/s]"][2] == "14.60"
    assert rows["kinematic speed bound at t_h [m/s]"][2] == DASH


def test_margin_rows_every_family_with_off_and_dash(presets_sec: str, runs: dict[str, Path]) -> None:
    _, rows = _table(presets_sec)
    labels = [k for k in rows if k.startswith("worst margin: ")]
    units = {f[0]: f[2] for f in MARGIN_FAMILIES}
    assert labels == [f"worst margin: {f} [{units[f]}]" for f in ALL_FAMILIES]
    _, _, paper_m = _data(runs["paper"] / "offline.mcap")
    _, _, ext_m = _data(runs["ext_file"])
    for fam in ALL_FAMILIES:
        cells = rows[f"worst margin: {fam} [{units[fam]}]"]
        for col, margins in ((0, paper_m), (1, ext_m)):
            if fam in margins:
                assert float(cells[col]) == pytest.approx(margins[fam].worst_margin, rel=5e-4)
        assert cells[2] == DASH
    for fam in ("torque", "friction", "yaw_moment"):
        assert rows[f"worst margin: {fam} [{units[fam]}]"][0] == "off"  # switched off in the paper preset
    assert rows["worst margin: sole_rotation [rad]"][1] == DASH  # not reported by the extended artefact
    assert float(rows["worst margin: zmp [m]"][1]) == pytest.approx(VIOLATED_MARGIN)
    assert re.search(r'<td class="dev">-0\.0127</td>', presets_sec)  # the violated margin is flagged
    assert float(rows["worst margin: zmp [m]"][0]) > 0


def test_speed_difference_sentence(presets_sec: str, runs: dict[str, Path]) -> None:
    paper, _, _ = _data(runs["paper"] / "offline.mcap")
    ext, _, _ = _data(runs["ext_file"])
    v, b = ext.speed_at_hit_m_s, paper.speed_at_hit_m_s
    d = v - b
    sentences = [_text(s) for s in re.findall(r'<p class="speed-diff">(.*?)</p>', presets_sec, re.S)]
    assert sentences == [f"Speed at t_h: extended {v:.2f} m/s against paper {b:.2f} m/s, a difference "
                         f"(extended − paper) of {d:+.2f} m/s ({100.0 * d / b:+.1f} %)."]
    assert d > 2.0  # the fixture's extended preset is faster


def test_two_runs_of_one_preset_are_told_apart(runs: dict[str, Path], tmp_path: Path) -> None:
    other = tmp_path / "paper2"
    other.mkdir()
    write_offline_artefact(other / "offline.mcap", "paper")
    page = builder.build_report(runs["paper"], tmp_path / "r.html", include=[other / "offline.mcap"]).read_text()
    heads, rows = _table(_section(page, "stage-offline-presets"))
    assert heads[1:3] == ["paper (paper/offline.mcap)", "paper (paper2/offline.mcap)"]
    assert rows["worst margin: torque [N m]"][:2] == ["off", "12.6"]
    assert "(paper (paper2/offline.mcap) − paper (paper/offline.mcap)) of +0.00 m/s (+0.0 %)." in _text(
        _section(page, "stage-offline-presets"))


def test_single_offline_artefact_has_no_comparison(runs: dict[str, Path]) -> None:
    page = builder.build_report(runs["ext"]).read_text(encoding="utf-8")
    assert "stage-offline-presets" not in page and TITLE not in page


def test_included_duplicate_is_read_once(runs: dict[str, Path], tmp_path: Path) -> None:
    include = [runs["paper"] / "offline.mcap", runs["ext_file"], runs["ext_file"]]
    page = builder.build_report(runs["paper"], tmp_path / "r.html", include=include).read_text()
    assert re.findall(r'<section class="stage" id="([^"]+)"', page) == [
        "stage-keypose", "stage-offline", "stage-offline-2", "stage-offline-presets"]


def test_include_invalid_file_raises_naming_it(runs: dict[str, Path], tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap")
    with pytest.raises(ArtefactError, match="bad start magic") as ei:
        builder.build_report(runs["paper"], tmp_path / "r.html", include=[bad])
    assert ei.value.path == bad and str(bad) in str(ei.value)
    assert not (tmp_path / "r.html").exists()


# --------------------------------------------------------------------------- CLIs


def test_report_cli_include(runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cli.html"
    assert cli.main([str(runs["paper"]), "--out", str(out), "--include", str(runs["ext_file"])]) == 0
    assert capsys.readouterr().out.strip() == str(out)
    assert TITLE in out.read_text(encoding="utf-8")


def test_report_cli_include_missing_exits_2(runs: dict[str, Path], tmp_path: Path) -> None:
    missing = tmp_path / "nope" / "offline.mcap"
    out = tmp_path / "cli.html"
    proc = subprocess.run([sys.executable, "-m", "swingopt.reports.cli", str(runs["paper"]), "--out", str(out),
                           "--include", str(runs["ext_file"]), str(missing)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == EXIT_CODE == 2, proc.stderr
    assert f"artefact '{missing}': file not found" in proc.stderr and proc.stdout == ""
    assert not out.exists()


def test_report_include_config_validation(runs: dict[str, Path], tmp_path: Path) -> None:
    """report.include: an existing artefact passes the report hook's preflight; a missing file or a non-.mcap name does not."""
    ReportHook().preflight(conf(f"report.include=[{runs['ext_file']}]"), tmp_path)  # an existing .mcap passes
    missing = str(tmp_path / "missing.mcap")
    with pytest.raises(ConfigError) as ei:
        ReportHook().preflight(conf(f"report.include=[{runs['ext_file']},{missing}]"), tmp_path)
    assert (ei.value.key, ei.value.value) == ("report.include", missing) and "file not found" in str(ei.value)
    txt = tmp_path / "notes.txt"
    txt.write_text("x")
    with pytest.raises(ConfigError, match=r"report\.include.*notes\.txt.*\.mcap") as ei:
        conf(f"report.include=[{txt}]")
    assert ei.value.value == str(txt)


def test_pipeline_report_include_bad_path_exits_2(tmp_path: Path) -> None:
    run = tmp_path / "run"
    proc = swingopt_cmd(f"hydra.run.dir={run}", QUICK, "report.include=[missing/offline.mcap]", cwd=tmp_path, timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "config key 'report.include' has invalid value 'missing/offline.mcap'" in proc.stderr
    assert not list(run.glob("*.mcap"))  # validated before any stage ran


def test_pipeline_report_include_builds_the_comparison(runs: dict[str, Path], tmp_path: Path) -> None:
    run = tmp_path / "run"
    paper = runs["paper"] / "offline.mcap"
    proc = swingopt_cmd("stages=[model]", f"hydra.run.dir={run}", f"report.include=[{paper},{runs['ext_file']}]",
                        cwd=tmp_path, timeout=240)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    page = (run / "report.html").read_text(encoding="utf-8")
    assert re.findall(r'<section class="stage" id="([^"]+)"', page) == [
        "stage-model", "stage-offline", "stage-offline-2", "stage-offline-presets"]
    _, rows = _table(_section(page, "stage-offline-presets"))
    _close(rows["hit time t_h [s]"][1], PRESETS["extended"]["hit_time_s"], 3)
