"""Box-box pair distances from PyBullet (robots/box_distance.py): closed-form distances, the ordering
against the capsule model, the closed-form Jacobian against finite differences, the config switch."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from configs import conf
from conftest import QUICK, swingopt_cmd

from swingopt.pipeline.errors import EXIT_CODE
from swingopt.robots.box_distance import BoxPairDistances
from swingopt.robots.collision import PairDistances
from swingopt.robots.model import RobotModel

DT = torch.float64
# base box 0.2 x 0.4 x 0.6 m at the base origin; the base's inertial frame is offset and rotated (PyBullet's
# base is that frame); a 0.2 m cube on ARM at (L, 0, 0) from a z-axis hinge at the base origin.
_TWO_BOXES = """<robot name="two">
  <link name="BASE">
    <inertial><origin xyz="0.05 -0.03 0.02" rpy="0.3 -0.2 0.5"/><mass value="2"/>
      <inertia ixx="0.1" iyy="0.2" izz="0.3" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><box size="0.2 0.4 0.6"/></geometry></collision>
  </link>
  <link name="ARM">
    <inertial><origin xyz="{L} 0 0"/><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="{L} 0 0"/><geometry><box size="0.2 0.2 0.2"/></geometry></collision>
  </link>
  <joint name="HINGE" type="revolute"><parent link="BASE"/><child link="ARM"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
</robot>"""


def _two_boxes(arm_offset_m: float) -> BoxPairDistances:
    urdf = _TWO_BOXES.format(L=arm_offset_m)
    return BoxPairDistances(RobotModel(urdf), urdf, [("ARM", "BASE")])


def _q(root, hinge):
    return torch.tensor([list(root) + [hinge]], dtype=DT)


@pytest.mark.parametrize("offset, hinge, expected", [
    (1.0, 0.0, 1.0 - 0.1 - 0.1),          # along x: half widths 0.1 + 0.1
    (1.0, np.pi / 2, 1.0 - 0.1 - 0.2),    # along y: the base's half width 0.2
    (0.25, np.pi / 2, 0.25 - 0.1 - 0.2),  # 5 cm deep: negative (penetration)
])
def test_two_boxes_closed_form_any_root_pose(offset, hinge, expected):
    boxes = _two_boxes(offset)
    try:
        for root in ([0, 0, 0, 0, 0, 0], [0.3, -1.2, 0.7, 0.4, -0.8, 2.1]):
            d = boxes(_q(root, hinge)).numpy()
            assert d.shape == (1, 1)
            assert d[0, 0] == pytest.approx(expected, abs=1e-3)
    finally:
        boxes.close()


def test_far_pair_reports_the_query_distance_and_a_zero_row():
    boxes = _two_boxes(3.0)  # 2.8 m apart, beyond the 1 m query distance
    d, jac = boxes.distances_and_jacobian(_q([0, 0, 0, 0.1, 0.2, 0.3], 0.0))
    assert d.item() == 1.0 and torch.all(jac == 0)
    boxes.close()
    assert boxes._cid is None
    assert boxes(_q([0] * 6, 0.0)).item() == 1.0  # reopens lazily


@pytest.fixture(scope="module")
def jaxon(swing_model):
    from swingopt.stages.keypose.stage import solve_key_poses

    kp = conf().keypose
    keys = torch.tensor(np.stack([s.q for s in solve_key_poses(kp, swing_model)[2]]))
    # robot.yaml's pairs plus the one it leaves out because its boxes overlap in Table I's hitting pose
    pairs = list(swing_model.desc.collision_pairs) + [("RARM_LINK3", "CHEST_LINK2")]
    assert ("RARM_LINK3", "CHEST_LINK2") not in [tuple(p) for p in swing_model.desc.collision_pairs]
    boxes = BoxPairDistances(swing_model.kinematics, swing_model.urdf, pairs)
    yield boxes, PairDistances(swing_model.kinematics, swing_model.urdf, pairs), keys
    boxes.close()


def _near_keys(keys: torch.Tensor, n: int, scale: float, seed: int) -> torch.Tensor:
    rng = np.random.default_rng(seed)
    q = keys[rng.integers(0, 3, n)].numpy().copy()
    q += rng.normal(0, scale, q.shape)
    q[:, 3:6] += rng.normal(0, 0.5, (n, 3))  # root rotation: the distances must not change
    return torch.tensor(q)


def test_boxes_are_no_farther_than_the_capsules_beyond_their_protrusion(jaxon):
    """Each capsule lies in its link's largest box except along the box's smaller cross-section side, where it
    sticks out by p = r - s_min / 2 (r is the larger half cross-section), so d_box <= d_capsule + p_a + p_b."""
    from swingopt.robots.geometry import urdf_boxes

    boxes, capsules, keys = jaxon
    largest = {}
    for b in urdf_boxes(boxes.urdf):
        if b.link not in largest or np.prod(b.size) > np.prod(largest[b.link].size):
            largest[b.link] = b
    protrusion = {}
    for link, b in largest.items():
        others = np.delete(np.asarray(b.size, float), int(np.argmax(b.size)))
        protrusion[link] = float(others.max() - others.min()) / 2
    slack = np.array([protrusion[a] + protrusion[b] for a, b in boxes.pairs])
    q = _near_keys(keys, 30, 0.1, 1)
    d, c = boxes(q).numpy(), capsules(q).numpy()
    near = c < boxes.query_distance_m - 0.05
    assert near.sum() > 300
    assert np.all((d <= c + slack[None, :] + 1e-6)[near])
    # where both boxes are near-square the bound is tight: some pair is >= 5 cm closer as boxes (the box corners)
    square = slack < 0.025
    assert square.sum() >= 5 and (c - d)[near & square[None, :]].max() > 0.05


def test_key_pose_box_distances(jaxon):
    """The figures docs/offline.md quotes: Table I's hitting pose has the upper-arm box 2.85 cm inside the chest box."""
    boxes, capsules, keys = jaxon
    d, c = boxes(keys).numpy(), capsules(keys).numpy()
    j = boxes.names.index("RARM_LINK3-CHEST_LINK2")
    assert d[1, j] == pytest.approx(-0.0285, abs=1e-3)
    assert c[1, j] == pytest.approx(0.117, abs=2e-3)
    assert int(np.argmin(d[1])) == j
    assert d[0].min() == pytest.approx(0.090, abs=1e-3)  # initial: RARM_LINK5-CHEST_LINK2
    assert d[2].min() == pytest.approx(0.0377, abs=1e-3)  # final: RARM_LINK3-CHEST_LINK2


def _central_differences(distances, q: torch.Tensor, h: float = 1e-6) -> torch.Tensor:
    """(T, n_pairs, n_dof) central differences of ``distances(q)`` in every DoF of q (T, n_dof)."""
    cols = []
    for i in range(q.shape[1]):
        e = torch.zeros(q.shape[1], dtype=DT)
        e[i] = h
        cols.append((distances(q + e) - distances(q - e)) / (2 * h))
    return torch.stack(cols, -1)


def test_jacobian_matches_central_differences(jaxon):
    boxes, _, keys = jaxon
    q = _near_keys(keys, 4, 0.05, 2)
    d, jac = boxes.distances_and_jacobian(q)
    assert jac.shape == (4, len(boxes.names), q.shape[1])
    assert torch.allclose(d, boxes(q))
    cols = (d < boxes.query_distance_m).numpy()
    assert cols.sum() > 30
    fd = _central_differences(boxes, q)
    err = (fd - jac).abs().numpy()[cols]
    assert err.max() < 1e-4, err.max()
    assert jac.abs().numpy()[cols].max() > 0.1  # not trivially zero


def test_soft_minimum_bounds_and_jacobian(swing_model, jaxon):
    """The soft minimum over a pair's box pairs: below the exact minimum by at most s log(n boxes pairs),
    and its softmax-weighted closed-form Jacobian matches central differences (racket against the left forearm:
    the racket has several boxes)."""
    _, _, keys = jaxon
    pairs = [("RACKET", "LARM_LINK6"), ("RACKET", "LARM_LINK5"), ("RARM_LINK7", "LARM_LINK4")]
    s = 0.01
    soft = BoxPairDistances(swing_model.kinematics, swing_model.urdf, pairs, softness_m=s)
    hard = BoxPairDistances(swing_model.kinematics, swing_model.urdf, pairs)
    q = _near_keys(keys, 6, 0.2, 4)
    d_soft, jac = soft.distances_and_jacobian(q)
    d_hard = hard(q)
    near = (d_hard < 0.9).numpy()
    assert near.sum() >= 6
    gap = (d_hard - d_soft).numpy()[near]
    assert np.all(gap >= -1e-12) and np.all(gap <= s * np.log(16) + 1e-12) and gap.max() > 1e-4  # strictly soft somewhere
    fd = _central_differences(soft, q)
    err = (fd - jac).abs().numpy()[near]
    assert err.max() < 1e-4, err.max()
    with pytest.raises(ValueError, match="softness_m"):
        BoxPairDistances(swing_model.kinematics, swing_model.urdf, pairs, softness_m=-1.0)
    soft.close()
    hard.close()


@pytest.mark.slow
def test_unknown_collision_geometry_exits_2(tmp_path):
    proc = swingopt_cmd(f"hydra.run.dir={tmp_path / 'run'}", QUICK, "keypose.render=false", "offline.collision_geometry=foo", cwd=tmp_path)
    assert proc.returncode == EXIT_CODE, proc.stdout + proc.stderr
    assert "offline.collision_geometry" in proc.stderr and "'foo'" in proc.stderr and "boxes" in proc.stderr
    assert not list(tmp_path.rglob("*.mcap"))
