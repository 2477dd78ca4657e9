"""The floor rows (stages/offline/families/floor.py): PyBullet's racket-floor distance, finite differences, the config."""

from __future__ import annotations

import logging

import numpy as np
import pybullet as p
import pytest
import torch
from configs import conf

from swingopt.pipeline.errors import ConfigError
from swingopt.robots.box_distance import BoxPairDistances
from swingopt.stages.keypose.stage import solve_key_poses
from swingopt.stages.offline.families.floor import FloorClearance
from swingopt.stages.offline.problem import build_problem

LOG = logging.getLogger("test")


@pytest.fixture(scope="module")
def floor_setup(swing_model):
    _, soles, solved = solve_key_poses(conf().keypose, swing_model)
    keys = np.stack([s.q for s in solved])
    off = conf("offline=paper", "offline.grid_rate_hz=5.0", "offline.floor_clearance_m=0.03",
               "offline.floor_links=[RACKET,RARM_LINK7]").offline
    prob = build_problem(swing_model, keys, soles, off)
    fam = next(f for f in prob.families if isinstance(f, FloorClearance))
    return prob, fam, keys, soles, prob.start(1.6, LOG)


def test_the_floor_rows_are_pybullets_distance_of_each_link_to_the_floor(swing_model, floor_setup):
    """Lowest box corner above the floor (min over a link's boxes) = PyBullet's closest distance of the link to a floor
    plane, along the swing, with the root lowered and turned so that the racket goes through the floor."""
    prob, fam, *_, x = floor_setup
    swing = prob.dense_swing(x, 10.0)
    q = swing.q.clone()
    q[:, 2] -= torch.linspace(0.0, 1.2, len(q), dtype=torch.float64)  # down to 1.2 m lower: through the floor
    q[:, 3] += torch.linspace(-0.6, 0.6, len(q), dtype=torch.float64)  # roll
    q[:, 5] += torch.linspace(0.0, 2.0, len(q), dtype=torch.float64)  # yaw
    with torch.no_grad():
        ours = fam.heights(q).numpy() + fam.floor_z + fam.clearance_m  # (T, boxes)
    per_link = np.stack([ours[:, [i for i, lab in enumerate(fam.labels) if lab.startswith(f"{link} ")]].min(1) for link in fam.links], 1)
    bullet = BoxPairDistances(swing_model.kinematics, swing_model.urdf, [(link, swing_model.kinematics.root_link) for link in fam.links])
    bullet._connect()
    try:
        c = bullet._cid
        plane = p.createMultiBody(0, p.createCollisionShape(p.GEOM_PLANE, physicsClientId=c), basePosition=[0, 0, fam.floor_z],
                                  physicsClientId=c)
        pos, quat = bullet._base_poses(q.numpy())
        ref = np.zeros_like(per_link)
        for k in range(len(q)):
            bullet._set(pos[k], quat[k], q[k].numpy()[bullet._q_index])
            for j, link in enumerate(fam.links):
                pts = p.getClosestPoints(bullet._body, plane, 5.0, linkIndexA=bullet._link(link), physicsClientId=c)
                ref[k, j] = min(pt[8] for pt in pts)
    finally:
        bullet.close()
    assert per_link.min() < -0.05 and per_link.max() > 0.5  # above and through the floor
    np.testing.assert_allclose(per_link, ref, atol=1e-4)  # measured: 2e-6 m
    assert fam.floor_z == pytest.approx(0.0, abs=1e-9)  # the soles stand on the validation's floor plane


def test_the_floor_jacobian_matches_finite_differences(floor_setup):
    prob, fam, *_, x = floor_setup
    rows = fam.rows(x)
    np.testing.assert_array_equal(fam.values(x), rows.values)
    assert len(rows.values) == len(prob.family_grid("floor")[0]) * len(fam.labels)
    names = prob.km.dof_names
    rng = np.random.default_rng(5)
    dofs = [2, 3, 4, names.index("RARM_JOINT2"), names.index("CHEST_JOINT1"), names.index("RLEG_JOINT3")]
    cols = [j * prob.K + k for k in dofs for j in rng.choice(prob.elim.n_free, 2, replace=False)]
    h = 1e-6
    for col in cols:
        e = np.zeros_like(x)
        e[col] = h
        fd = (fam.values(x + e) - fam.values(x - e)) / (2 * h)
        np.testing.assert_allclose(rows.jac[:, col], fd, rtol=1e-5, atol=1e-7)
    assert np.abs(rows.jac[:, [2 * prob.K + 2]]).max() > 0.1  # the root's z moves every row


def test_the_floor_family_is_off_by_default_and_refuses_a_link_without_boxes(swing_model, floor_setup):
    prob, fam, keys, soles, _ = floor_setup
    default = build_problem(swing_model, keys, soles, conf("offline=paper", "offline.grid_rate_hz=2.0").offline)
    assert "floor" not in [f.name for f in default.families]
    assert [f.name for f in prob.families][-1] == "floor" and fam.links == ["RACKET", "RARM_LINK7"]
    assert {"RACKET box 0", "RACKET box 2", "RARM_LINK7 box 0"} <= set(fam.labels)
    for bad in ("NO_SUCH_LINK", "RACKET_SWEET_SPOT"):  # unknown; a frame without a collision box
        off = conf("offline=paper", "offline.grid_rate_hz=2.0", "offline.floor_clearance_m=0.02", f"offline.floor_links=[{bad}]").offline
        with pytest.raises(ConfigError, match="offline.floor_links.*links with collision boxes.*RACKET"):
            build_problem(swing_model, keys, soles, off)
