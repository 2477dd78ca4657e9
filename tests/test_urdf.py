"""The JAXON URDF: joints, limits, masses, geometry, and loading in PyBullet and pytorch-kinematics."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import yaml

from swingopt.robots.description import PACKAGE_DIR, load_description, resolve_robot_dir
from swingopt.robots.figures import load_figures
from swingopt.robots.urdf_builder import build_urdf

JAXON = PACKAGE_DIR / "jaxon"
FIGURES = load_figures(JAXON / "figures.yaml")
PAPER_VELOCITY = {"HEAD": 4.0, "CHEST": 4.0, "RARM": 4.0, "LARM": 4.0, "RLEG": 9.0, "LLEG": 9.0}


def _joints(urdf_text: str) -> dict[str, ET.Element]:
    return {j.get("name"): j for j in ET.fromstring(urdf_text).findall("joint")}


def test_committed_urdf_is_generated_from_figures():
    desc = load_description(JAXON)
    assert desc.urdf_path.read_text() == build_urdf(FIGURES, [s.frame for s in desc.soles.values()], name=desc.name)


def test_33_actuated_joints_with_figures_limits_and_paper_velocities():
    joints = _joints((JAXON / "jaxon.urdf").read_text())
    actuated = {n: j for n, j in joints.items() if j.get("type") == "revolute"}
    assert len(actuated) == 33
    assert sorted(actuated) == sorted(j.name for j in FIGURES.joints)
    for jf in FIGURES.joints:
        lim = actuated[jf.name].find("limit")
        assert float(lim.get("lower")) == pytest.approx(jf.lower, abs=1e-12)
        assert float(lim.get("upper")) == pytest.approx(jf.upper, abs=1e-12)
        assert float(lim.get("effort")) == pytest.approx(jf.peak_torque, abs=1e-9)
        assert float(lim.get("velocity")) == PAPER_VELOCITY[jf.name.split("_")[0]]
    # fingers and laser scanner are fixed children, not actuated
    for fj in FIGURES.fixed_joints:
        assert joints[fj.name].get("type") == "fixed"


def test_total_mass_equals_figures_plus_racket(swing_model):
    urdf_mass = sum(float(e.find("inertial/mass").get("value")) for e in ET.fromstring((JAXON / "jaxon.urdf").read_text()).findall("link"))
    assert urdf_mass == pytest.approx(FIGURES.total_mass, abs=1e-9)
    assert FIGURES.total_mass == pytest.approx(112.913, abs=1e-9)
    assert swing_model.kinematics.total_mass == pytest.approx(FIGURES.total_mass + swing_model.racket.mass, abs=1e-9)
    assert swing_model.racket.mass == pytest.approx(0.300, abs=1e-12)


def test_every_link_has_an_explicit_inertial(swing_model):
    """PyBullet gives a link without <inertial> a phantom 1 kg."""
    for link in ET.fromstring(swing_model.urdf).findall("link"):
        assert link.find("inertial") is not None, link.get("name")


def test_sole_rectangles_are_the_foot_box_footprints_and_boxes_end_at_the_sole():
    desc = load_description(JAXON)
    for side, prefix in (("left", "LLEG"), ("right", "RLEG")):
        sole = desc.soles[side]
        frame = FIGURES.frames[sole.frame]
        box = FIGURES.links[frame.parent].boxes[0]
        c, s = np.array(box.center) - np.array(frame.xyz), np.array(box.size)
        assert sole.x_range == pytest.approx((c[0] - s[0] / 2, c[0] + s[0] / 2), abs=1e-9)
        assert sole.y_range == pytest.approx((c[1] - s[1] / 2, c[1] + s[1] / 2), abs=1e-9)
        link = next(e for e in ET.parse(desc.urdf_path).getroot().findall("link") if e.get("name") == frame.parent)
        col = link.find("collision")
        zc = float(col.find("origin").get("xyz").split()[2])
        zs = float(col.find("geometry/box").get("size").split()[2])
        assert zc - zs / 2 == pytest.approx(frame.xyz[2], abs=1e-12), f"{prefix} foot box bottom is not at the sole plane"


def test_loads_in_pybullet_without_warnings_and_masses_agree(swing_model, tmp_path):
    urdf = tmp_path / "robot.urdf"
    urdf.write_text(swing_model.urdf)
    script = textwrap.dedent(f"""
        import pybullet as p
        c = p.connect(p.DIRECT)
        r = p.loadURDF({str(urdf)!r}, flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=c)
        n = p.getNumJoints(r, physicsClientId=c)
        m = p.getDynamicsInfo(r, -1, physicsClientId=c)[0] + sum(p.getDynamicsInfo(r, i, physicsClientId=c)[0] for i in range(n))
        rev = sum(1 for i in range(n) if p.getJointInfo(r, i, physicsClientId=c)[2] == p.JOINT_REVOLUTE)
        print("RESULT", n, rev, repr(m))
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    out = [ln for ln in (proc.stdout + proc.stderr).splitlines() if ln.strip() and not ln.startswith("pybullet build time")]
    result = [ln for ln in out if ln.startswith("RESULT")]
    assert result and len(out) == 1, f"PyBullet printed warnings: {out}"
    _, n, rev, mass = result[0].split()
    assert int(rev) == 33
    assert float(mass) == pytest.approx(swing_model.kinematics.total_mass, abs=1e-9)


def test_pytorch_kinematics_chain_is_float64(swing_model):
    import torch

    chain = swing_model.kinematics.chain
    assert chain.dtype == torch.float64
    assert len(chain.get_joint_parameter_names()) == 33


def test_fk_matches_pybullet_link_frames(swing_model, tmp_path):
    """World poses of every link from our floating-base FK equal PyBullet's (independent implementation)."""
    import pybullet as p
    import torch

    from swingopt.robots.geometry import matrix_to_quat_xyzw
    from swingopt.robots.rotations import rpy_to_matrix

    km = swing_model.kinematics
    urdf = tmp_path / "robot.urdf"
    urdf.write_text(swing_model.urdf)
    rng = np.random.default_rng(0)
    q = np.r_[rng.normal(0, 0.2, 3), rng.normal(0, 0.3, 3), rng.uniform(km.limits.lower, km.limits.upper)]
    cid = p.connect(p.DIRECT)
    try:
        # PyBullet places the base by its local inertial frame (COM, principal axes): compose it with the root pose
        rob = p.loadURDF(str(urdf), flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
        r_root = rpy_to_matrix(torch.tensor(q[3:6])).numpy()
        dyn = p.getDynamicsInfo(rob, -1, physicsClientId=cid)
        pos, orn = p.multiplyTransforms(q[:3], matrix_to_quat_xyzw(r_root), dyn[3], dyn[4])
        p.resetBasePositionAndOrientation(rob, pos, orn, physicsClientId=cid)
        names = {}
        for i in range(p.getNumJoints(rob, physicsClientId=cid)):
            info = p.getJointInfo(rob, i, physicsClientId=cid)
            names[info[12].decode()] = i
            if info[2] == p.JOINT_REVOLUTE:
                p.resetJointState(rob, i, q[km.index(info[1].decode())], physicsClientId=cid)
        poses = km.link_poses(torch.tensor(q))
        worst = 0.0
        for link, idx in names.items():
            st = p.getLinkState(rob, idx, computeForwardKinematics=True, physicsClientId=cid)
            pos, quat = np.array(st[4]), np.array(st[5])
            ours = poses[link][0].numpy()
            worst = max(worst, np.linalg.norm(ours[:3, 3] - pos))
            rq = np.array(p.getMatrixFromQuaternion(quat)).reshape(3, 3)
            worst = max(worst, np.abs(ours[:3, :3] - rq).max())
        assert worst < 1e-6
    finally:
        p.disconnect(cid)


def test_figures_yaml_matches_the_source_layout():
    data = yaml.safe_load((JAXON / "figures.yaml").read_text())
    assert data["root_link"] == "BODY"
    assert len(data["joints"]) == 33
    assert resolve_robot_dir("jaxon") == JAXON
