"""The planned swing as a 1 kHz reference: joint targets, feed-forward torques, ZMP, COM and racket.

Everything the controller and the measurements need from the plan is computed once,
vectorised over the whole swing, before the simulation starts:

* ``q, qd, qdd`` (N, 39) from the offline B-spline (:class:`~swingopt.robots.bspline.UniformBSpline`),
  optionally time-scaled: ``q_s(t) = q(s t)`` on ``[0, t_f / s]`` (s = ``validate.time_scale``,
  1.3 = "30 % faster"), so ``qd_s = s qd`` and ``qdd_s = s^2 qdd``;
* the feed-forward joint torques tau_ff (N, 33) by backward Newton-Euler
  (:func:`swingopt.robots.contact.joint_torques`) with the planned ground wrench split
  between the soles. ``split="cone"`` (default, :func:`cone_split`): least-squares corner
  forces inside the floor's friction pyramids, so a yaw moment is taken partly as a couple
  of opposite horizontal forces on the feet and no lightly loaded sole is asked for more
  torsion than its load holds. ``split="cop"`` (:func:`sole_wrenches`): each sole's
  centre of pressure near its own centre and the yaw moment shared by the load shares
  (the friction-limited paper_cwc swing slips at 0.73 s with it: a lightly loaded sole
  is asked for its load share of the yaw moment). The split of
  :func:`swingopt.robots.contact.foot_wrenches` puts both centres of pressure at the
  total ZMP, between the feet, which asks the ankle-roll joints for 72-83 % of their
  peak torque while standing still;
* the planned ZMP (full dynamics, :func:`swingopt.robots.dynamics.zmp`), COM and its
  velocity, and the left sole's share of the vertical force;
* the racket sweet spot, its face normal n and the normal speed n^T J qd;
* for each leg, the map ``M`` (N, 6, 4) from a root offset (dx, dy [m], droll, dpitch
  [rad]) to the leg-joint offsets that keep that sole fixed:
  ``dq_leg = -J_leg^-1 J_root[:, (x, y, roll, pitch)] droot`` (the stabiliser moves the hip with it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from swingopt.robots import contact
from swingopt.robots.assembly import SWEET_SPOT_FRAME
from swingopt.robots.dynamics import RigidBodyTree, center_of_mass, zmp
from swingopt.robots.loader import SwingModel
from swingopt.robots.rotations import rpy_to_matrix
from swingopt.robots.support import SolePose
from swingopt.robots.bspline import UniformBSpline

SIDES = ("left", "right")
ROOT_OFFSET_DOFS = (0, 1, 3, 4)
"""Root DoFs the stabiliser offsets: x, y, roll, pitch."""


@dataclass(frozen=True)
class Reference:
    """The plan sampled at the control rate (N samples, t[0] = 0).

    Attributes:
        t: (N,) times [s].
        q, qd, qdd: (N, 39) configuration and its derivatives (root convention of offline.mcap).
        tau_ff: (N, 33) feed-forward joint torques [N m], model joint order.
        zmp: (N, 2) planned ZMP [m].
        com: (N, 3) planned COM [m]; com_velocity (N, 3) [m/s].
        left_share: (N,) left sole's share of the vertical contact force.
        sweet_spot: (N, 3) planned sweet-spot position [m]; normal (N, 3) face normal.
        normal_speed: (N,) planned n^T J qd [m/s].
        leg_joints: {side: (6,) indices into the 33 joints}.
        leg_map: {side: (N, 6, 4)} root offset -> leg joint offsets.
        root_z_axis: (N, 3) the planned root link's z axis (for the tilt check).
        hit_time_s: t_h of the (time-scaled) plan [s].
        duration_s: t_f of the (time-scaled) plan [s].
        time_scale: s.
        soles: the fixed sole poses of the plan.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau_ff: np.ndarray
    zmp: np.ndarray
    com: np.ndarray
    com_velocity: np.ndarray
    left_share: np.ndarray
    sweet_spot: np.ndarray
    normal: np.ndarray
    normal_speed: np.ndarray
    leg_joints: dict[str, np.ndarray]
    leg_map: dict[str, np.ndarray]
    root_z_axis: np.ndarray
    hit_time_s: float
    duration_s: float
    time_scale: float
    soles: dict[str, SolePose]

    def index(self, t: float) -> int:
        """Sample index nearest to time ``t`` [s]."""
        return int(np.clip(round(t / (self.t[1] - self.t[0])), 0, len(self.t) - 1))


def sole_wrenches(tree: RigidBodyTree, q: torch.Tensor, qd: torch.Tensor, qdd: torch.Tensor,
                  soles: dict[str, SolePose]) -> tuple[dict[str, tuple[torch.Tensor, torch.Tensor]], torch.Tensor]:
    """Split the planned ground wrench between the soles with a centre of pressure per sole.

    The left share a of the vertical force is :func:`~swingopt.robots.contact.foot_split`
    of the ZMP p (on the soles' plane z0). The centres of pressure p_L, p_R are the
    closest to the sole centres c_L, c_R that reproduce the ZMP,
    a p_L + (1 - a) p_R = p, i.e. p_L = c_L + a mu, p_R = c_R + (1 - a) mu with
    mu = (p - a c_L - (1 - a) c_R) / (a^2 + (1 - a)^2). Each foot carries f_i = a_i f at
    P_i = (p_i, z0), plus the share a_i of the yaw moment left over; the two wrenches
    sum exactly to the total (f, n), so nothing is left at the root.

    Returns:
        ``{side: (force (T, 3) [N], moment about the sole centre (T, 3) [N m])}`` and the left share (T,).
    """
    f, n = contact.ground_wrench(tree, q, qd, qdd)
    c = {side: torch.as_tensor(soles[side].position, dtype=torch.float64) for side in SIDES}
    z0 = float(0.5 * (c["left"][2] + c["right"][2]))
    p = contact.zmp_of_wrench(f, n, z0)
    a = contact.foot_split(p, c["left"][:2], c["right"][:2])
    b = 1.0 - a
    mu = (p - a[:, None] * c["left"][:2] - b[:, None] * c["right"][:2]) / (a**2 + b**2)[:, None]
    cop = {"left": c["left"][:2] + a[:, None] * mu, "right": c["right"][:2] + b[:, None] * mu}
    share = {"left": a, "right": b}
    points = {side: torch.cat([cop[side], torch.full_like(cop[side][:, :1], z0)], 1) for side in SIDES}
    forces = {side: share[side][:, None] * f for side in SIDES}
    yaw_left = n[:, 2] - sum(torch.linalg.cross(points[s], forces[s], dim=-1)[:, 2] for s in SIDES)
    out = {}
    for side in SIDES:
        moment = torch.linalg.cross(points[side] - c[side], forces[side], dim=-1)
        moment[:, 2] = moment[:, 2] + share[side] * yaw_left
        out[side] = (forces[side], moment)
    return out, a


def sole_poses(support: dict, sm: SwingModel) -> dict[str, SolePose]:
    """The plan's fixed sole poses from a ``swingopt.SupportPolygon`` message."""
    return {side: SolePose(side, sm.desc.soles[side].frame, np.array(support[f"{side}_sole"]["xyz"], float),
                           float(support[f"{side}_sole"]["yaw_rad"])) for side in SIDES}


def leg_joint_indices(sm: SwingModel) -> dict[str, np.ndarray]:
    """Indices (into the 33 joints) of the six joints of each leg, hip to ankle (robot.yaml groups)."""
    names = sm.kinematics.joint_names
    return {side: np.array([names.index(j) for j in sm.desc.groups[f"{side}_leg"]]) for side in SIDES}


SPLITS = ("cone", "cop")
"""How the feed-forward splits the planned ground wrench between the soles (``validate.feedforward_split``)."""
SPLIT_RATE_HZ = 50.0
"""Rate of the ``cone`` split's QPs; linear interpolation in between [Hz]."""


def cone_split(tree: RigidBodyTree, q: torch.Tensor, qd: torch.Tensor, qdd: torch.Tensor, soles: dict[str, SolePose],
               specs: dict, mu: float, t: np.ndarray, rate_hz: float = SPLIT_RATE_HZ) -> tuple[dict, torch.Tensor]:
    """The ``cone`` split: corner forces inside friction pyramids of ``mu``, least squares
    (:func:`swingopt.robots.wrench_cone.distribute_wrench`), solved at ``rate_hz`` and interpolated.

    A yaw moment is taken by a couple of opposite horizontal forces on the feet as well as by each sole's
    torsion, and no sole is asked for more torsion than its load holds; the ``cop`` split asks the nearly
    unloaded sole for its share a_i of the yaw moment.

    Returns:
        ``{side: (force (N, 3) [N], moment about the sole centre (N, 3) [N m])}`` and the left share (N,).
    """
    from swingopt.robots.wrench_cone import distribute_wrench

    step = max(1, int(round(1 / (rate_hz * (t[1] - t[0]))))) if len(t) > 1 else 1
    idx = np.unique(np.r_[np.arange(0, len(t), step), len(t) - 1])
    with torch.no_grad():
        f, n = (x.numpy() for x in contact.ground_wrench(tree, q[idx], qd[idx], qdd[idx]))
    d = distribute_wrench(f, n, soles, specs, mu)
    out = {}
    for side in SIDES:
        parts = []
        for arr in (d.force[side], d.moment[side]):
            parts.append(torch.as_tensor(np.stack([np.interp(t, t[idx], arr[:, j]) for j in range(3)], 1), dtype=torch.float64))
        out[side] = tuple(parts)
    fz = out["left"][0][:, 2] + out["right"][0][:, 2]
    return out, out["left"][0][:, 2] / torch.clamp(fz, min=1e-9)


def build_reference(sm: SwingModel, spline_msg: dict, soles: dict[str, SolePose], rate_hz: float = 1000.0,
                    time_scale: float = 1.0, chunk: int = 400, split: str = "cone", split_mu: float = 0.8) -> Reference:
    """Sample the plan and everything derived from it.

    Args:
        sm: the swing model (from the artefacts' ``robot.urdf``).
        spline_msg: the ``/offline/spline`` message.
        soles: the plan's fixed sole poses.
        rate_hz: control rate [Hz].
        time_scale: s > 0; s > 1 runs the same path faster.
        chunk: samples per batch of the torch computations (bounds memory).
        split: how the feed-forward torques split the ground wrench between the soles: ``cone``
            (:func:`cone_split`, corner forces in friction pyramids of ``split_mu``) or ``cop``
            (:func:`sole_wrenches`, each sole's centre of pressure near its centre).
        split_mu: friction coefficient of the ``cone`` split (the floor's).
    """
    if split not in SPLITS:
        raise ValueError(f"feed-forward split {split!r}: allowed {', '.join(SPLITS)}")
    km = sm.kinematics
    spline = UniformBSpline(int(spline_msg["n_ctrl"]), int(spline_msg["degree"]), float(spline_msg["duration_s"]))
    ctrl = torch.as_tensor(np.array(spline_msg["control_points"], float), dtype=torch.float64)
    duration = float(spline_msg["duration_s"]) / time_scale
    n = int(round(duration * rate_hz)) + 1
    t = np.arange(n) / rate_hz
    tp = torch.as_tensor(np.minimum(t * time_scale, float(spline_msg["duration_s"])), dtype=torch.float64)
    q = spline.evaluate(ctrl, tp)
    qd = spline.evaluate(ctrl, tp, 1) * time_scale
    qdd = spline.evaluate(ctrl, tp, 2) * time_scale**2
    tree = RigidBodyTree(km, sm.urdf)
    frames = {side: sp.frame for side, sp in soles.items()}
    legs = leg_joint_indices(sm)
    out = {k: [] for k in ("tau", "zmp", "com", "share", "ss", "normal", "speed", "map_left", "map_right")}
    if split == "cone":
        cone_feet, cone_share = cone_split(tree, q, qd, qdd, soles, {side: sm.desc.soles[side] for side in SIDES}, split_mu, t)
    with torch.no_grad():
        for a in range(0, n, chunk):
            sl = slice(a, min(n, a + chunk))
            qs, qds, qdds = q[sl], qd[sl], qdd[sl]
            if split == "cone":
                feet, share = {side: (cone_feet[side][0][sl], cone_feet[side][1][sl]) for side in SIDES}, cone_share[sl]
            else:
                feet, share = sole_wrenches(tree, qs, qds, qdds, soles)
            out["tau"].append(contact.joint_torques(tree, qs, qds, qdds, feet, frames, centers=soles))
            out["zmp"].append(zmp(tree, qs, qds, qdds))
            out["com"].append(center_of_mass(tree, qs))
            out["share"].append(share)
            need = km.jacobian_frames([SWEET_SPOT_FRAME] + list(frames.values()))
            poses = km.link_poses(qs, need)
            jac = km.jacobian(qs, SWEET_SPOT_FRAME, poses=poses)
            nrm = poses[SWEET_SPOT_FRAME][:, :3, 2]
            out["ss"].append(poses[SWEET_SPOT_FRAME][:, :3, 3])
            out["normal"].append(nrm)
            out["speed"].append(torch.einsum("bi,bij,bj->b", nrm, jac[:, :3], qds))
            for side in SIDES:
                js = km.jacobian(qs, frames[side], poses=poses)
                j_leg = js[:, :, 6 + torch.as_tensor(legs[side])]
                j_root = js[:, :, list(ROOT_OFFSET_DOFS)]
                out[f"map_{side}"].append(-torch.linalg.solve(j_leg, j_root))
    cat = {k: torch.cat(v).numpy() for k, v in out.items()}
    com = cat["com"]
    return Reference(
        t=t, q=q.numpy(), qd=qd.numpy(), qdd=qdd.numpy(), tau_ff=cat["tau"], zmp=cat["zmp"], com=com,
        com_velocity=np.gradient(com, t, axis=0), left_share=cat["share"], sweet_spot=cat["ss"], normal=cat["normal"],
        normal_speed=cat["speed"], root_z_axis=rpy_to_matrix(q[:, 3:6])[:, :, 2].numpy(), leg_joints=legs, leg_map={s: cat[f"map_{s}"] for s in SIDES},
        hit_time_s=float(spline_msg["hit_time_s"]) / time_scale, duration_s=duration, time_scale=time_scale, soles=soles,
    )
