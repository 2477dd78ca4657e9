"""Bad input gets a clear error naming the key or file, the value and what is allowed; exit non-zero; no artefact."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from conftest import QUICK, swingopt_cmd

from swingopt.pipeline.errors import EXIT_CODE
from swingopt.robots.description import PACKAGE_DIR

FAST = (QUICK, "keypose.render=false")


def _fails(tmp_path: Path, *overrides: str, code: int = EXIT_CODE) -> str:
    run = tmp_path / "run"
    proc = swingopt_cmd(f"hydra.run.dir={run}", *FAST, *overrides, cwd=tmp_path)
    assert proc.returncode == code, proc.stdout + proc.stderr
    assert not list(tmp_path.rglob("*.mcap")), "an artefact was written for a failed run"
    assert not list(tmp_path.rglob("report.html"))
    return proc.stderr


def test_unknown_joint_in_key_poses(tmp_path):
    err = _fails(tmp_path, "+keypose.angles_deg.RARM_JOINT9=[0,0,0]")
    assert "keypose.angles_deg.RARM_JOINT9" in err and "'RARM_JOINT9'" in err
    assert "allowed:" in err and "RARM_JOINT7" in err


def test_angle_outside_its_limit(tmp_path):
    err = _fails(tmp_path, "keypose.angles_deg.RLEG_JOINT3=[-10.0,79.15,68.15]")
    assert "keypose.angles_deg.RLEG_JOINT3[0]" in err and "-10.0" in err
    assert "[0.00, 158.95] deg" in err and "initial pose" in err


def test_unknown_robot_name(tmp_path):
    err = _fails(tmp_path, "robot.name=atlas")
    assert "unknown robot 'atlas'" in err and "allowed: jaxon" in err


def test_unknown_robot_group_option(tmp_path):
    run = tmp_path / "run"
    proc = swingopt_cmd(f"hydra.run.dir={run}", QUICK, "robot=atlas", cwd=tmp_path)
    assert proc.returncode != 0
    assert "atlas" in proc.stderr and "jaxon" in proc.stderr  # Hydra lists the available options
    assert not list(tmp_path.rglob("*.mcap"))


def _robot_copy(tmp_path: Path) -> Path:
    folder = tmp_path / "myrobot"
    shutil.copytree(PACKAGE_DIR / "jaxon", folder, ignore=shutil.ignore_patterns("__init__.py", "__pycache__"))
    return folder


def test_missing_urdf(tmp_path):
    folder = _robot_copy(tmp_path)
    (folder / "jaxon.urdf").unlink()
    err = _fails(tmp_path, f"robot.dir={folder}")
    assert str(folder / "jaxon.urdf") in err and "does not exist" in err


def test_malformed_urdf(tmp_path):
    folder = _robot_copy(tmp_path)
    (folder / "jaxon.urdf").write_text("<robot name='x'><link name='BODY'></robot>")
    err = _fails(tmp_path, f"robot.dir={folder}")
    assert str(folder / "jaxon.urdf") in err and "malformed URDF XML" in err


def test_urdf_without_the_frames_robot_yaml_names(tmp_path):
    folder = _robot_copy(tmp_path)
    text = (folder / "jaxon.urdf").read_text().replace("RARM_END_COORDS", "RHAND")
    (folder / "jaxon.urdf").write_text(text)
    err = _fails(tmp_path, f"robot.dir={folder}")
    assert "'RARM_END_COORDS'" in err and "not in the URDF" in err


def test_missing_robot_yaml(tmp_path):
    folder = _robot_copy(tmp_path)
    (folder / "robot.yaml").unlink()
    err = _fails(tmp_path, f"robot.dir={folder}")
    assert str(folder) in err and "robot.yaml" in err


@pytest.mark.parametrize("override,key,value", [
    ("robot.racket.length=-0.1", "robot.racket.length", "-0.1"),
    ("robot.racket.mass=0", "robot.racket.mass", "0.0"),
    ("robot.racket.head_length=0", "robot.racket.head_length", "0.0"),
])
def test_non_positive_length_or_mass(tmp_path, override, key, value):
    err = _fails(tmp_path, override)
    assert f"config key '{key}' has invalid value {value}" in err and "0 < x" in err


@pytest.mark.parametrize("override,key,value,allowed", [
    ("offline.contact_wrench_mu=0", "offline.contact_wrench_mu", "0.0", "null or a finite number with 0 < x <= 2"),
    ("offline.collision_softness_m=0.05", "offline.collision_softness_m", "0.05", "0 <= s < offline.collision_margin_m (0.03)"),
    ("offline.optimality_tolerance=2", "offline.optimality_tolerance", "2.0", "null or a finite number with 0 < x < 1"),
])
def test_offline_values_beyond_the_paper(tmp_path, override, key, value, allowed):
    err = _fails(tmp_path, "stages=[offline]", override)
    assert f"config key '{key}' has invalid value {value}" in err and allowed in err


def test_extra_collision_pair_with_an_unknown_link(tmp_path):
    err = _fails(tmp_path, "stages=[offline]", "offline.extra_collision_pairs=[[RACKET,LARM_LINK9]]")
    assert "config key 'offline.extra_collision_pairs'" in err and "unknown link 'LARM_LINK9'" in err and "LARM_LINK7" in err


@pytest.mark.parametrize("stage, overrides", [
    ("offline", ("offline.floor_clearance_m=0.02",)),
    ("online", ("online.methods=[balance]",)),  # the balance method's floor rows always use offline.floor_links
])
def test_a_floor_link_without_collision_boxes(tmp_path, stage, overrides):
    err = _fails(tmp_path, f"stages=[{stage}]", *overrides, "offline.floor_links=[RACKET,RACKET_SWEET_SPOT]")
    assert "config key 'offline.floor_links'" in err and "'RACKET_SWEET_SPOT' has no collision box" in err and "RARM_LINK7" in err


def test_wrong_type_is_rejected_by_the_schema(tmp_path):
    run = tmp_path / "run"
    proc = swingopt_cmd(f"hydra.run.dir={run}", QUICK, "robot.racket.length=long", cwd=tmp_path)
    assert proc.returncode != 0 and "robot.racket.length" in proc.stderr and "long" in proc.stderr


def test_unknown_key_is_rejected_by_the_schema(tmp_path):
    proc = swingopt_cmd(f"hydra.run.dir={tmp_path / 'run'}", QUICK, "robot.racket.lenght=0.7", cwd=tmp_path)
    assert proc.returncode != 0 and "lenght" in proc.stderr


def test_unknown_stage(tmp_path):
    err = _fails(tmp_path, "stages=[keypose,swing]")
    assert "config key 'stages' has invalid value ['keypose', 'swing']" in err and "element 'swing'" in err and "'validate'" in err


def test_truncated_mcap_as_input(tmp_path, pipeline_run):
    data = (pipeline_run / "model.mcap").read_bytes()
    bad = tmp_path / "in" / "model.mcap"
    bad.parent.mkdir()
    bad.write_bytes(data[: len(data) // 2])
    run = tmp_path / "run"
    proc = swingopt_cmd(f"hydra.run.dir={run}", QUICK, f"inputs.model={bad}", cwd=tmp_path)
    assert proc.returncode == EXIT_CODE
    assert str(bad) in proc.stderr and "truncated" in proc.stderr
    assert not list(run.glob("*.mcap"))


def test_foreign_mcap_as_input(tmp_path):
    from mcap.writer import Writer

    foreign = tmp_path / "foreign.mcap"
    with open(foreign, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("x", "jsonschema", b"{}")
        cid = w.register_channel("/x", "json", sid)
        w.add_message(cid, 0, b"{}", 0)
        w.finish()
    run = tmp_path / "run"
    proc = swingopt_cmd(f"hydra.run.dir={run}", QUICK, f"inputs.model={foreign}", cwd=tmp_path)
    assert proc.returncode == EXIT_CODE and str(foreign) in proc.stderr and "foreign" in proc.stderr
    assert not list(run.glob("*.mcap"))


def test_wrong_stage_mcap_as_input(tmp_path, pipeline_run):
    run = tmp_path / "run"
    proc = swingopt_cmd(f"hydra.run.dir={run}", QUICK, f"inputs.model={pipeline_run / 'keypose.mcap'}", cwd=tmp_path)
    assert proc.returncode == EXIT_CODE and "written by stage 'keypose', expected 'model'" in proc.stderr


def test_second_robot_is_a_folder_plus_a_config_file(tmp_path):
    """docs/robots.md: a robot folder and conf/robot/<name>.yaml, found through hydra.searchpath, no code change."""
    folder = _robot_copy(tmp_path)
    (folder / "robot.yaml").write_text((folder / "robot.yaml").read_text().replace("name: jaxon", "name: jaxon_copy"))
    conf = tmp_path / "myconf" / "robot"
    conf.mkdir(parents=True)
    (conf / "jaxon_copy.yaml").write_text(f"defaults:\n  - jaxon\n  - _self_\nname: jaxon_copy\ndir: {folder}\nracket:\n  length: 0.66\n")
    run = tmp_path / "run"
    proc = swingopt_cmd(f"hydra.run.dir={run}", f"hydra.searchpath=[file://{tmp_path / 'myconf'}]", "robot=jaxon_copy", *FAST, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    from swingopt.pipeline.artefacts import read_artefact

    summary = read_artefact(run / "model.mcap").first("/model/summary")
    assert summary["robot"] == "jaxon_copy" and summary["racket"]["spec"]["length"] == 0.66
