"""verify() on crafted swings whose margins are known in closed form.

The robot stands with every joint at zero (both soles flat, at (0, +-0.1) under the root): a root
motion moves the soles rigidly, so their drift from crafted sole targets is known exactly.

* soles: the root rises by a bump a g(t - 0.6 s) and turns by a yaw bump b g(t - 1.4 s) about the
  vertical axis through the right sole's centre; the left target is a0 below the left sole, the
  right target turned by -c. Worst position drift: the left sole at 0.6 s, a + a0; worst rotation
  drift: the right sole at 1.4 s, b + c;
* hit pose: theta(t_h) off theta_h by a known amount on one joint;
* collision: the standing pose held still, against the pair distances of PyBullet's boxes;
* ZMP: the robot translates backwards at a constant velocity (no acceleration: the ZMP is the COM's
  ground projection), the soles are placed so that the polygon's back edge is d0 behind the COM at
  t = 0; the ZMP's distance to it is d0 + v t, smallest at the end.

Each worst margin, its ``where`` and ``time_s`` are asserted, and ``ok`` flips exactly at the tolerance.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from configs import conf

from swingopt.robots.dynamics import center_of_mass
from swingopt.robots.support import SolePose, SupportPolygon
from swingopt.stages.offline.families.base import DenseSwing
from swingopt.stages.offline.families.collision import Collision
from swingopt.stages.offline.families.hit_pose import HitPose
from swingopt.stages.offline.families.sole import Sole
from swingopt.stages.offline.families.zmp import Zmp
from swingopt.stages.offline.problem import build_problem
from swingopt.stages.offline.verify import verify

DT = torch.float64
T = torch.linspace(0.0, 2.0, 2001, dtype=DT)  # 1 kHz
A, A0 = 3e-4, 2e-4  # root rise [m], left target below the sole [m]
B, C = 6e-4, 4e-4  # root yaw bump [rad], right target turned by -C [rad]
T_RISE, T_YAW, WIDTH = 0.6, 1.4, 0.1  # bump centres and width [s]


def bump(t: torch.Tensor, centre: float) -> torch.Tensor:
    return torch.exp(-(((t - centre) / WIDTH) ** 2))


def standing(sm) -> torch.Tensor:
    """The standing pose: root 1 m up, every joint at zero (both soles flat)."""
    q = torch.zeros(sm.kinematics.n_dof, dtype=DT)
    q[2] = 1.0
    return q


def sole_poses(sm, q: torch.Tensor) -> dict:
    """Sole frame poses (4, 4) of pose q (K,)."""
    frames = [sm.desc.soles[s].frame for s in ("left", "right")]
    poses = sm.kinematics.link_poses(q[None], frames)
    return {side: poses[f][0] for side, f in zip(("left", "right"), frames)}


def problem_with_soles(sm, soles: dict, *overrides: str):
    """A problem (collision off: not needed here) whose families check against ``soles``; the key poses are the standing pose."""
    keys = np.stack([standing(sm).numpy()] * 3)
    return build_problem(sm, keys, soles, conf("offline=paper", "offline.grid_rate_hz=2.0", "offline.collision=false", *overrides).offline)


def swing_of(q: torch.Tensor, qd: torch.Tensor | None = None) -> DenseSwing:
    qd = torch.zeros_like(q) if qd is None else qd
    return DenseSwing(T, q, qd, torch.zeros_like(q), 1.0, q[1000])


@pytest.fixture(scope="module")
def sole_case(swing_model):
    """The sole swing, its sole family and the closed-form drifts."""
    sm = swing_model
    q0 = standing(sm)
    rest = sole_poses(sm, q0)
    assert torch.allclose(rest["left"][:3, :3], torch.eye(3, dtype=DT), atol=1e-15)  # flat, yaw 0
    c_r = rest["right"][:2, 3]  # the right sole's centre: the yaw axis
    soles = {"left": SolePose("left", sm.desc.soles["left"].frame, rest["left"][:3, 3].numpy() + [0.0, 0.0, -A0], 0.0),
             "right": SolePose("right", sm.desc.soles["right"].frame, rest["right"][:3, 3].numpy(), -C)}
    psi = B * bump(T, T_YAW)
    q = q0.repeat(len(T), 1)
    rot = torch.stack([torch.stack([torch.cos(psi), -torch.sin(psi)], 1), torch.stack([torch.sin(psi), torch.cos(psi)], 1)], 1)
    q[:, :2] = c_r + torch.einsum("tij,j->ti", rot, q0[:2] - c_r)  # root turned about the right sole's vertical axis
    q[:, 2] = 1.0 + A * bump(T, T_RISE)
    q[:, 5] = psi
    lever = float((rest["left"][:2, 3] - c_r).norm())  # 0.2 m: the left sole's distance from the axis
    drift = {"left pos": torch.sqrt((2 * lever * torch.sin(psi / 2)) ** 2 + (A * bump(T, T_RISE) + A0) ** 2),
             "right pos": A * bump(T, T_RISE), "left rot": psi, "right rot": psi + C}
    prob = problem_with_soles(sm, soles, "offline.max_sole_drift_m=6e-4", "offline.max_sole_drift_rad=1.2e-3")
    sole = next(f for f in prob.families if isinstance(f, Sole))
    return sole, swing_of(q), {k: v.numpy() for k, v in drift.items()}


def test_sole_drift_margins_in_closed_form(sole_case):
    """Worst position margin: the left sole at 0.6 s, max - (a + a0); worst rotation margin: the right sole at 1.4 s, max - (b + c)."""
    sole, swing, drift = sole_case
    pos, rot = sole.drifts(swing)
    np.testing.assert_allclose(pos, np.stack([drift["left pos"], drift["right pos"]], 1), rtol=0, atol=1e-14)
    np.testing.assert_allclose(rot, np.stack([drift["left rot"], drift["right rot"]], 1), rtol=0, atol=1e-14)
    m_pos, m_rot = sole.margins(swing)
    assert (m_pos.name, m_pos.where, m_pos.unit) == ("sole_position", "left", "m")
    assert m_pos.time_s == pytest.approx(T_RISE, abs=1e-12)
    assert m_pos.worst_margin == pytest.approx(6e-4 - (A + A0), abs=1e-14)
    assert (m_rot.name, m_rot.where, m_rot.unit) == ("sole_rotation", "right", "rad")
    assert m_rot.time_s == pytest.approx(T_YAW, abs=1e-12)
    assert m_rot.worst_margin == pytest.approx(1.2e-3 - (B + C), abs=1e-14)
    assert m_pos.ok and m_rot.ok and m_pos.hard and m_rot.hard


@pytest.mark.parametrize("delta, ok", [(-1e-9, False), (1e-9, True)])
def test_sole_ok_flips_at_the_allowed_drift(sole_case, delta, ok):
    """The drift band is the tolerance (no slack beyond): ok flips when the allowed drift crosses the worst drift."""
    sole, swing, _ = sole_case
    saved = sole.max_sole_drift_m, sole.max_sole_drift_rad
    try:
        sole.max_sole_drift_m, sole.max_sole_drift_rad = A + A0 + delta, B + C + delta
        m_pos, m_rot = (m for m in verify([sole], swing))
    finally:
        sole.max_sole_drift_m, sole.max_sole_drift_rad = saved
    assert (m_pos.ok, m_rot.ok) == (ok, ok)
    assert m_pos.worst_margin == pytest.approx(delta, abs=1e-14) and m_rot.worst_margin == pytest.approx(delta, abs=1e-14)


@pytest.fixture(scope="module")
def zmp_case(swing_model, tree):
    """A swing translating backwards at v and a polygon whose back edge is at a known distance from the ZMP."""
    sm = swing_model
    q0 = standing(sm)
    rest = sole_poses(sm, q0)
    com = center_of_mass(tree, q0[None])[0, :2].numpy()  # the whole-body COM of the dynamics model
    v = -0.002  # [m/s]
    q = q0.repeat(len(T), 1)
    q[:, 0] = v * T
    qd = torch.zeros_like(q)
    qd[:, 0] = v

    def case(d0: float):
        # both soles yaw 0 with their back edges on the line x = com_x - d0
        soles = {side: SolePose(side, sm.desc.soles[side].frame,
                                np.r_[com[0] - d0 - sm.desc.soles[side].x_range[0], rest[side][1, 3].item(), rest[side][2, 3].item()], 0.0)
                 for side in ("left", "right")}
        prob = problem_with_soles(sm, soles, "offline.soles=false", "offline.zmp_margin_m=0.02")
        zmp = next(f for f in prob.families if isinstance(f, Zmp))
        hull = SupportPolygon.of(soles["left"], soles["right"], sm.desc.soles["left"], sm.desc.soles["right"]).hull
        back = next(e for e in range(len(hull)) if np.allclose([hull[e][0], hull[(e + 1) % len(hull)][0]], com[0] - d0, atol=1e-12))
        return zmp, back

    return case, swing_of(q, qd), v


def test_zmp_margin_in_closed_form(zmp_case):
    """The ZMP's distance to the back edge is d0 + v t (smallest at t = 2 s); the margin is that minus epsilon_b."""
    case, swing, v = zmp_case
    zmp, back = case(0.03)
    (m,) = zmp.margins(swing)
    assert m.worst_margin == pytest.approx(0.03 + v * 2.0 - 0.02, abs=1e-12)
    assert (m.where, m.time_s, m.unit, m.tolerance) == (f"edge {back}", 2.0, "m", 1e-3)
    edges = zmp.edge_margins(zmp.point(swing.q, swing.qd, swing.qdd)).numpy()
    np.testing.assert_allclose(edges[:, back], 0.03 + v * swing.t.numpy() - 0.02, rtol=0, atol=1e-12)


@pytest.mark.parametrize("delta, ok", [(-1e-7, False), (1e-7, True)])
def test_zmp_ok_flips_at_the_tolerance(zmp_case, delta, ok):
    """Margin -1 mm (the tolerance) +- 1e-7 m: ok flips there."""
    case, swing, v = zmp_case
    d0 = 0.02 - 1e-3 - v * 2.0 + delta  # worst distance d0 + 2 v = epsilon_b - tolerance + delta
    zmp, _ = case(d0)
    (m,) = verify([zmp], swing)
    assert m.worst_margin == pytest.approx(-1e-3 + delta, abs=1e-12)
    assert m.ok is ok


@pytest.mark.parametrize("offset, ok", [(9.99e-7, True), (1.001e-6, False)])
def test_hit_pose_margin_names_the_joint_and_t_h(swing_model, offset, ok):
    """theta(t_h) = theta_h + offset on RARM_JOINT2 (and a tenth of it on the root z): margin -offset there, at t_h."""
    sm = swing_model
    prob = problem_with_soles(sm, {side: SolePose(side, sm.desc.soles[side].frame, np.zeros(3), 0.0) for side in ("left", "right")})
    hit = next(f for f in prob.families if isinstance(f, HitPose))
    q = standing(sm).repeat(len(T), 1)
    q_hit = standing(sm).clone()
    q_hit[sm.kinematics.dof_names.index("RARM_JOINT2")] += offset
    q_hit[2] -= 0.1 * offset
    (m,) = hit.margins(DenseSwing(T, q, torch.zeros_like(q), torch.zeros_like(q), 1.234, q_hit))
    assert (m.where, m.time_s, m.ok) == ("RARM_JOINT2", 1.234, ok)
    assert m.worst_margin == pytest.approx(-offset, abs=1e-15)


@pytest.mark.parametrize("delta, ok", [(-1e-7, False), (1e-7, True)])
def test_collision_margin_of_a_still_pose(swing_model, delta, ok):
    """Table I's initial key pose held still: the worst margin is the smallest box-pair distance minus epsilon_c, at that
    pair, at t = 0 (every sample ties); epsilon_c = that distance + 1 mm (the tolerance) - delta flips ok at delta = 0."""
    from swingopt.stages.keypose.stage import solve_key_poses

    sm = swing_model
    _, soles, solved = solve_key_poses(conf().keypose, sm)
    still = torch.as_tensor(solved[0].q, dtype=DT)
    keys = np.stack([s.q for s in solved])
    probe = next(f for f in build_problem(sm, keys, soles, conf("offline=paper",
        "offline.grid_rate_hz=2.0").offline).families if isinstance(f, Collision))
    d = probe.pairs(still[None]).numpy()[0]
    eps = float(d.min()) + 1e-3 - delta
    prob = build_problem(sm, keys, soles, conf("offline=paper", "offline.grid_rate_hz=2.0", f"offline.collision_margin_m={eps}").offline)
    coll = next(f for f in prob.families if isinstance(f, Collision))
    (m,) = coll.margins(swing_of(still.repeat(len(T), 1)))
    assert (m.where, m.time_s, m.ok, m.unit) == (probe.pairs.names[int(np.argmin(d))], 0.0, ok, "m")
    assert m.worst_margin == pytest.approx(-1e-3 + delta, abs=1e-12)
