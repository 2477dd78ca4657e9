"""Tests of the HTML report builder, its sections, figure helpers and CLI (no browser)."""

from __future__ import annotations

import base64
import math
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import plotly.offline
import pytest
from report_fixtures import (
    DEVIATING,
    JOINT_NAMES,
    LINKS,
    POSE_NAMES,
    png_bytes,
    write_keypose_artefact,
    write_plain_artefact,
)

from swingopt.pipeline.atomic import atomic_open
from swingopt.pipeline.errors import EXIT_CODE, ArtefactError
from swingopt.pipeline.foxglove import box_scene_message, frame_transforms_message
from swingopt.reports import builder, cli, figures
from swingopt.reports.sections import Section
from swingopt.reports.sections.generic import render_generic

PLOTLY_JS = plotly.offline.get_plotlyjs()


class _Attrs(HTMLParser):
    """Collect every (tag, attribute, value) of a document (script bodies are not parsed)."""

    def __init__(self) -> None:
        super().__init__()
        self.attrs: list[tuple[str, str, str]] = []
        self.tags: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.append(tag)
        self.attrs += [(tag, k, v or "") for k, v in attrs]


def _parse(html: str) -> _Attrs:
    p = _Attrs()
    p.feed(html)
    return p


@pytest.fixture(scope="module")
def keypose_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    run = tmp_path_factory.mktemp("run")
    write_keypose_artefact(run / "keypose.mcap")
    path = builder.build_report(run)
    return run, path.read_text(encoding="utf-8")


def _section(html: str, anchor: str) -> str:
    m = re.search(rf'<section class="stage" id="{anchor}".*?</section>', html, re.S)
    assert m, f"no section {anchor}"
    return m.group(0)


# --------------------------------------------------------------------------- content


def test_report_has_keypose_section_and_toc(keypose_run: tuple[Path, str]) -> None:
    run, html = keypose_run
    assert (run / "report.html").is_file()
    assert html.count('<section class="stage"') == 1
    assert 'id="stage-keypose"' in html
    assert 'href="#stage-keypose"' in html
    assert str(run.resolve()) in html  # header shows the run folder
    assert 'data-status="loading"' in html and 'id="js-errors"' in html


def test_joint_table_lists_all_33_joints_in_order(keypose_run: tuple[Path, str]) -> None:
    _, html = keypose_run
    sec = _section(html, "stage-keypose")
    names = re.findall(r'<td class="name">([A-Z]+_JOINT\d)', sec)
    assert len(JOINT_NAMES) == 33
    assert names == JOINT_NAMES


def test_joint_table_marks_fixed_and_highlights_deviations(keypose_run: tuple[Path, str]) -> None:
    _, html = keypose_run
    sec = _section(html, "stage-keypose")
    fixed_rows = re.findall(r'<tr class="fixed"><td class="name">([A-Z]+_JOINT\d)', sec)
    assert fixed_rows == [j for j in JOINT_NAMES if j.startswith(("HEAD", "LARM"))]
    highlighted = re.findall(r'<td class="dev">([^<]*)</td>', sec)
    assert len(highlighted) == sum(len(v) for v in DEVIATING.values())
    assert all(abs(float(v)) > 1.0 for v in highlighted)
    # the joint of pose 0 that deviates is highlighted in its row
    row = re.search(r'<td class="name">RLEG_JOINT2</td>.*?</tr>', sec).group(0)
    assert '<td class="dev">+2.50</td>' in row


def test_residuals_in_scientific_notation(keypose_run: tuple[Path, str]) -> None:
    _, html = keypose_run
    sec = _section(html, "stage-keypose")
    m = re.search(r'<table class="data residuals">.*?</table>', sec, re.S)
    assert m
    table = m.group(0)
    assert table.count("1.23e-07") == 4 * 3  # solved: 4 sole residuals x 3 poses
    assert table.count("4.56e-02") == 4 * 3  # literal Table I pose
    for it in (11, 12, 13):
        assert f"<td>{it}</td>" in table


def test_pose_images_embedded_as_data_uris(keypose_run: tuple[Path, str]) -> None:
    _, html = keypose_run
    imgs = [v for tag, k, v in _parse(html).attrs if tag == "img" and k == "src"]
    expected = [
        "data:image/png;base64," + base64.b64encode(png_bytes(120, 160, rgb)).decode()
        for rgb in ((200, 60, 50), (50, 140, 60), (40, 80, 190))
    ]
    assert imgs == expected
    for name in POSE_NAMES:
        assert f"<figcaption>{name}</figcaption>" in html


def test_figures_present(keypose_run: tuple[Path, str]) -> None:
    _, html = keypose_run
    assert html.count('class="plotly-graph-div"') == 3  # deviations, link boxes, support polygon
    assert 'data-figures="3"' in html
    assert '"type":"mesh3d"' in html and '"aspectmode":"data"' in html
    assert '"scaleanchor":"x"' in html


def test_plotly_js_inlined_exactly_once(keypose_run: tuple[Path, str]) -> None:
    _, html = keypose_run
    assert html.count(PLOTLY_JS) == 1
    head = PLOTLY_JS[:2000]
    assert html.count(head) == 1
    assert not any(tag == "script" and k == "src" for tag, k, _ in _parse(html).attrs)


def test_no_external_urls(keypose_run: tuple[Path, str]) -> None:
    _, html = keypose_run
    parsed = _parse(html)
    assert "link" not in parsed.tags  # no external stylesheets
    bad = [(t, k, v) for t, k, v in parsed.attrs if k in ("src", "href") and not (v.startswith(("#", "data:")))]
    assert bad == []
    # outside the plotly.js bundle there is no URL of any kind
    rest = html.replace(PLOTLY_JS, "")
    assert re.findall(r"https?://|//cdn|\burl\(", rest) == []


def test_provenance_shown_and_escaped(keypose_run: tuple[Path, str]) -> None:
    _, html = keypose_run
    sec = _section(html, "stage-keypose")
    for text in ("0.1.0-test", "1.250 s", "2025-01-31T12:00:00Z", "ffffffffffffffffkeypose", "no inputs"):
        assert text in sec
    m = re.search(r"<details><summary>config \(YAML\)</summary><pre[^>]*>(.*?)</pre></details>", sec, re.S)
    assert m and "tol: 1.0e-08" in m.group(1)
    assert "&lt;b&gt;not bold&lt;/b&gt;" in m.group(1) and "<b>not bold" not in html


# --------------------------------------------------------------------------- files and errors


def test_written_atomically_and_out_honoured(tmp_path: Path) -> None:
    run = tmp_path / "run"
    write_keypose_artefact(run / "keypose.mcap")
    out = tmp_path / "elsewhere" / "custom.html"
    got = builder.build_report(run, out)
    assert got == out and out.is_file() and out.stat().st_size > len(PLOTLY_JS)
    assert not (run / "report.html").exists()
    assert sorted(p.name for p in run.iterdir()) == ["keypose.mcap"]
    assert sorted(p.name for p in out.parent.iterdir()) == ["custom.html"]


def test_failed_write_leaves_old_report_and_no_temp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    run = tmp_path / "run"
    write_keypose_artefact(run / "keypose.mcap")
    (run / "report.html").write_text("old report")
    calls: list[Path] = []

    def crash_midway(path: Path, text: str) -> None:
        calls.append(Path(path))
        assert text.startswith("<!DOCTYPE html>")
        with atomic_open(path, "w") as f:  # the same temp-file + rename path atomic_write_text takes
            f.write(text[:1000])
            assert any(p.name.startswith(".report.html.tmp-") for p in run.iterdir())
            raise OSError("disk full (simulated)")

    monkeypatch.setattr(builder, "atomic_write_text", crash_midway)
    with pytest.raises(OSError, match="disk full"):
        builder.build_report(run)
    assert calls == [run / "report.html"]
    assert (run / "report.html").read_text() == "old report"
    assert sorted(p.name for p in run.iterdir()) == ["keypose.mcap", "report.html"]


def test_empty_dir_raises(tmp_path: Path) -> None:
    with pytest.raises(ArtefactError, match=r"no \*\.mcap artefacts found") as ei:
        builder.build_report(tmp_path)
    assert ei.value.path == tmp_path
    assert not (tmp_path / "report.html").exists()


def test_truncated_mcap_raises_and_writes_nothing(tmp_path: Path) -> None:
    write_keypose_artefact(tmp_path / "keypose.mcap")
    write_plain_artefact(tmp_path / "offline.mcap", "offline")
    data = (tmp_path / "offline.mcap").read_bytes()
    (tmp_path / "offline.mcap").write_bytes(data[: len(data) // 2])
    with pytest.raises(ArtefactError, match="truncated") as ei:
        builder.build_report(tmp_path)
    assert ei.value.path.name == "offline.mcap"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keypose.mcap", "offline.mcap"]


# --------------------------------------------------------------------------- registry and generic sections


def test_stage_order_and_generic_sections(tmp_path: Path) -> None:
    write_plain_artefact(tmp_path / "zz.mcap", "zeta_custom")
    write_plain_artefact(tmp_path / "b.mcap", "alpha_custom")
    write_plain_artefact(tmp_path / "offline.mcap", "offline")
    write_keypose_artefact(tmp_path / "keypose.mcap", with_images=False)
    html = builder.build_report(tmp_path).read_text(encoding="utf-8")
    stages = re.findall(r'<section class="stage" id="stage-([^"]+)"', html)
    assert stages == ["keypose", "offline", "alpha_custom", "zeta_custom"]  # data-flow order, then unknown by name
    sec = _section(html, "stage-zeta_custom")
    assert "No dedicated renderer" in sec
    assert "<td>/zeta_custom/summary</td><td>swingopt.Zeta_CustomSummary</td><td>3</td>" in sec
    assert "<td>notes.txt</td>" in sec and "CLARABEL" in sec
    assert "ab" * 32 in sec  # input digest in the provenance block
    assert "swingopt.provenance" not in sec  # raw provenance record not repeated as metadata
    assert "<img" not in html  # no pose images without attachments


def test_registry_and_fallback() -> None:
    """Each installed stage's declared renderer is used; a stage without one (or not installed) gets the generic one."""
    from swingopt.stages.keypose.report import render_keypose

    assert builder.renderer_for("keypose") is render_keypose
    assert builder.renderer_for("no-such-stage") is render_generic


def test_duplicate_stage_gets_unique_anchor(tmp_path: Path) -> None:
    write_plain_artefact(tmp_path / "offline.mcap", "offline")
    write_plain_artefact(tmp_path / "offline_again.mcap", "offline")
    html = builder.build_report(tmp_path).read_text(encoding="utf-8")
    assert re.findall(r'<section class="stage" id="([^"]+)"', html) == ["stage-offline", "stage-offline-2"]


def custom_drills_section(art) -> Section:
    """The renderer a fake ``drills`` stage (a name no installed stage has) declares."""
    return Section(art.stage, "Custom drills", "<p>CUSTOM-BODY</p>")


def test_registered_renderer_is_used(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A stage of the registry that declares ``report = "module:function"`` gets that section."""
    from swingopt.pipeline.registry import Registry, load_registry
    from swingopt.pipeline.stage import Stage

    class DrillsStage(Stage):
        name = "drills"
        report = f"{__name__}:custom_drills_section"

        def run(self, ctx, out) -> None:  # pragma: no cover - never run
            raise NotImplementedError

    fake = Registry.of([*load_registry().stages.values(), DrillsStage])
    monkeypatch.setattr(builder, "load_registry", lambda: fake)
    write_plain_artefact(tmp_path / "drills.mcap", "drills")
    html = builder.build_report(tmp_path).read_text(encoding="utf-8")
    sec = _section(html, "stage-drills")
    assert "CUSTOM-BODY" in sec and "Custom drills" in sec and "No dedicated renderer" not in sec
    assert "Provenance" in sec  # the builder adds provenance to every section


# --------------------------------------------------------------------------- CLI


def test_cli_success_prints_path(keypose_run: tuple[Path, str], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run, _ = keypose_run
    out = tmp_path / "cli.html"
    assert cli.main([str(run), "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert captured.out.strip() == str(out) and captured.err == ""
    assert out.read_text(encoding="utf-8").startswith("<!DOCTYPE html>")


def test_cli_empty_dir_returns_exit_code(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert EXIT_CODE == 2
    assert cli.main([str(tmp_path)]) == EXIT_CODE
    captured = capsys.readouterr()
    assert "no *.mcap artefacts found" in captured.err and str(tmp_path) in captured.err
    assert captured.out == ""


# --------------------------------------------------------------------------- figure helpers


def test_robot_boxes_figure_meshes_and_offsets() -> None:
    scene = box_scene_message(0, [(l, l, off, (0, 0, 0, 1), size, rgba) for l, off, size, rgba in LINKS])
    tf = frame_transforms_message(0, [("world", l, (0.0, 0.0, 1.0), (0, 0, 0, 1)) for l, *_ in LINKS])
    fig = figures.robot_boxes_figure(scene, [tf, tf, tf], ["a", "b", "c"])
    meshes = [t for t in fig.data if t.type == "mesh3d"]
    assert [m.name for m in meshes] == ["a", "b", "c"]
    n = len(LINKS)
    for m in meshes:
        assert len(m.x) == 8 * n and len(m.i) == 12 * n and max(m.k) == 8 * n - 1
    ys = [float(np.mean(m.y)) for m in meshes]
    assert ys[1] - ys[0] == pytest.approx(figures.POSE_SPACING_M) and ys[2] - ys[1] == pytest.approx(1.2)
    assert fig.layout.scene.aspectmode == "data"


def test_robot_boxes_figure_composes_frame_and_cube_pose() -> None:
    s = math.sqrt(0.5)
    scene = box_scene_message(0, [("L", "L", (1.0, 0.0, 0.0), (0, 0, 0, 1), (0.2, 0.4, 0.6), (1, 0, 0, 1))])
    tf = frame_transforms_message(0, [("world", "L", (0.0, 0.0, 2.0), (0.0, 0.0, s, s))])  # 90 deg about z
    mesh = figures.robot_boxes_figure(scene, [tf], ["p"]).data[0]
    v = np.column_stack([mesh.x, mesh.y, mesh.z])
    assert v.mean(axis=0) == pytest.approx([0.0, 1.0, 2.0])
    assert (v.max(axis=0) - v.min(axis=0)) == pytest.approx([0.4, 0.2, 0.6])  # x/y edges swapped
    tris = np.column_stack([mesh.i, mesh.j, mesh.k])
    assert tris.shape == (12, 3) and len({tuple(sorted(t)) for t in tris}) == 12


def test_robot_boxes_figure_rejects_bad_input() -> None:
    scene = box_scene_message(0, [("L", "L", (0, 0, 0), (0, 0, 0, 1), (1, 1, 1), (1, 0, 0, 1))])
    nested = frame_transforms_message(0, [("WAIST", "L", (0, 0, 0), (0, 0, 0, 1))])
    with pytest.raises(ValueError, match="parent 'WAIST'"):
        figures.robot_boxes_figure(scene, [nested], ["p"])
    other = frame_transforms_message(0, [("world", "M", (0, 0, 0), (0, 0, 0, 1))])
    with pytest.raises(ValueError, match="frame 'L' which has no transform"):
        figures.robot_boxes_figure(scene, [other], ["p"])
    with pytest.raises(ValueError, match="labels"):
        figures.robot_boxes_figure(scene, [other], ["p", "q"])


def test_support_polygon_figure() -> None:
    left = [[0, 0.05], [0.2, 0.05], [0.2, 0.15], [0, 0.15]]
    right = [[0, -0.15], [0.2, -0.15], [0.2, -0.05], [0, -0.05]]
    hull = [right[0], right[1], left[2], left[3]]
    fig = figures.support_polygon_figure(left, right, hull, zmp_xy=[0.1, 0.0])
    assert [t.name for t in fig.data] == ["left sole", "right sole", "support polygon", "ZMP"]
    assert len(fig.data[0].x) == 5 and fig.data[0].x[0] == fig.data[0].x[-1]  # closed outline
    assert fig.layout.yaxis.scaleanchor == "x" and fig.layout.yaxis.scaleratio == 1
    assert len(figures.support_polygon_figure(left, right, hull).data) == 3
