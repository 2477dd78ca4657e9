"""Tests of the ``swingopt-inspect`` CLI."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from swingopt.pipeline.artefacts import PROVENANCE_METADATA, ArtefactWriter, Provenance, read_provenance
from swingopt.pipeline.errors import EXIT_CODE
from swingopt.pipeline.foxglove import add_foxglove_channels, box_scene_message, frame_transforms_message
from swingopt.pipeline.inspect_cli import main

PROV = Provenance(
    stage="keypose",
    fingerprint="0123abcd" * 8,
    config_yaml="keypose:\n  tol: 1.0e-06\n",
    inputs={"robot.mcap": "c" * 64},
    package_version="0.1.0",
    wall_time_s=2.5,
    created_utc="2025-02-01T08:30:00Z",
)


@pytest.fixture
def artefact(tmp_path: Path) -> Path:
    path = tmp_path / "keypose.mcap"
    with ArtefactWriter(path, "keypose") as w:
        add_foxglove_channels(w)
        for i in range(3):
            w.write("/tf", frame_transforms_message(i, [("world", "base", (0, 0, i), (0, 0, 0, 1))]), i)
        box = ("b", "base", (0, 0, 0), (0, 0, 0, 1), (1, 1, 1), (1, 1, 1, 1))
        w.write("/robot/scene", box_scene_message(0, [box]), 0)
        w.attach("angles.npz", b"x" * 123, "application/octet-stream")
        w.add_metadata("solver", {"status": "optimal"})
        w.set_provenance(PROV)
    return path


def check_summary(doc: dict, path: Path) -> None:
    assert doc["file"] == str(path)
    assert doc["stage"] == "keypose"
    assert doc["provenance"] == {
        "stage": "keypose",
        "fingerprint": PROV.fingerprint,
        "config_yaml": "keypose:\n  tol: 1.0e-06\n",
        "inputs": {"robot.mcap": "c" * 64},
        "package_version": "0.1.0",
        "wall_time_s": 2.5,
        "created_utc": "2025-02-01T08:30:00Z",
        "content_sha256": read_provenance(path).content_sha256,
    }
    assert len(doc["provenance"]["content_sha256"]) == 64
    assert doc["channels"] == [
        {"topic": "/robot/scene", "schema": "foxglove.SceneUpdate", "messages": 1},
        {"topic": "/tf", "schema": "foxglove.FrameTransforms", "messages": 3},
    ]
    assert doc["attachments"] == [{"name": "angles.npz", "bytes": 123}]
    assert doc["metadata"] == ["solver", PROVENANCE_METADATA]


def test_main_prints_json_summary(artefact: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(artefact)]) == 0
    out, err = capsys.readouterr()
    check_summary(json.loads(out), artefact)
    assert err == ""


def test_several_files_give_a_json_array(artefact: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(artefact), str(artefact), "--indent", "0"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1  # one line
    docs = json.loads(out)
    assert len(docs) == 2
    for d in docs:
        check_summary(d, artefact)


def test_module_entry_point_via_subprocess(artefact: Path) -> None:
    r = subprocess.run(
        [sys.executable, "-m", "swingopt.pipeline.inspect_cli", str(artefact)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr
    check_summary(json.loads(r.stdout), artefact)


def test_truncated_file_exits_2_naming_file(artefact: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = artefact.read_bytes()
    artefact.write_bytes(data[: len(data) - 3])
    assert main([str(artefact)]) == EXIT_CODE == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert str(artefact) in err and "truncated" in err


def test_one_bad_file_still_summarises_the_good_one(
    artefact: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_text("not mcap\n")
    assert main([str(artefact), str(bad)]) == 2
    out, err = capsys.readouterr()
    docs = json.loads(out)
    assert [d["file"] for d in docs] == [str(artefact)]
    assert str(bad) in err and "not an MCAP file" in err


def test_stage_option(artefact: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--stage", "trajectory", str(artefact)]) == 2
    assert "expected 'trajectory'" in capsys.readouterr().err
    assert main(["--stage", "keypose", str(artefact)]) == 0


def test_help(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as ei:
        main(["--help"])
    assert ei.value.code == 0
    out = capsys.readouterr().out
    assert "swingopt-inspect" in out and "FILE.mcap" in out and "CRC" in out
