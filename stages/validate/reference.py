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

import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import torch

from swingopt.robots import contact
from swingopt.robots.assembly import SWEET_SPOT_FRAME
from swingopt.robots.bspline import UniformBSpline
from swingopt.robots.dynamics import RigidBodyTree, center_of_mass, zmp
from swingopt.robots.loader import SwingModel
from swingopt.robots.rotations import rpy_to_matrix
from swingopt.robots.support import SolePose
from swingopt.robots.wrench_cone import distribute_wrench
from swingopt.stages.keypose.messages import SupportPolygon as SupportMessage
from swingopt.stages.offline.messages import BSplineMessage
from swingopt.stages.validate.settings import ReferenceSettings

SIDES = ("left", "right")
ROOT_OFFSET_DOFS = (0, 1, 3, 4)
"""Root DoFs the stabiliser offsets: x, y, roll, pitch."""
SAMPLED = ("t", "q", "qd", "qdd", "tau_ff", "zmp", "com", "com_velocity", "left_share", "sweet_spot", "normal",
           "normal_speed", "root_z_axis")
"""The per-sample arrays of a :class:`Reference` (first axis: sample); ``leg_map`` holds one more per side."""
SPLITS = ("cone", "cop")
"""How the feed-forward splits the planned ground wrench between the soles (``validate.feedforward_split``)."""
SPLIT_RATE_HZ = 50.0
"""Rate of the ``cone`` split's QPs; linear interpolation in between [Hz]."""


@dataclass(frozen=True)
class Reference:
    """The plan sampled at the control rate: samples ``start`` .. ``start + N - 1`` of the whole swing.

    A whole plan has ``start`` 0 and t[0] = 0; :func:`build_reference` with ``from_time`` gives the samples from
    t_c on (``start`` > 0), which :meth:`~swingopt.stages.validate.live.LiveReference.splice` puts into a running
    simulation.

    Attributes:
        t: (N,) times [s] of the swing (t = (start + i) dt).
        q, qd, qdd: (N, 39) configuration and its derivatives (root convention of offline.mcap).
        tau_ff: (N, 33) feed-forward joint torques [N m], model joint order.
        zmp: (N, 2) planned ZMP [m].
        com: (N, 3) planned COM [m]; com_velocity (N, 3) [m/s].
        left_share: (N,) left sole's share of the vertical contact force.
        sweet_spot: (N, 3) planned sweet-spot position [m]; normal (N, 3) face normal.
        normal_speed: (N,) planned n^T J qd [m/s].
        root_z_axis: (N, 3) the planned root link's z axis (for the tilt check).
        leg_map: {side: (N, 6, 4)} root offset -> leg joint offsets.
        leg_joints: {side: (6,) indices into the 33 joints}.
        hit_time_s: t_h of the (time-scaled) plan [s].
        duration_s: t_f of the (time-scaled) plan [s].
        time_scale: s.
        soles: the fixed sole poses of the plan.
        start: index of the first sample in the whole plan.
        time_step_s: the sample step dt [s].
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
    root_z_axis: np.ndarray
    leg_map: dict[str, np.ndarray]
    leg_joints: dict[str, np.ndarray]
    hit_time_s: float
    duration_s: float
    time_scale: float
    soles: dict[str, SolePose]
    start: int
    time_step_s: float

    @property
    def stop(self) -> int:
        """Index (in the whole plan) one past the last sample."""
        return self.start + len(self.t)

    def index(self, t: float) -> int:
        """Index into these samples of the sample nearest to swing time ``t`` [s] (clipped to them)."""
        return int(np.clip(round(t / self.time_step_s) - self.start, 0, len(self.t) - 1))

    def window(self, first: int, stop: int | None = None) -> Reference:
        """A copy of the samples ``first`` .. ``stop - 1`` (indices of the whole plan; ``stop`` None: to the end)."""
        stop = self.stop if stop is None else stop
        if not self.start <= first < stop <= self.stop:
            raise ValueError(f"samples {first}..{stop - 1} are not within {self.start}..{self.stop - 1}")
        sl = slice(first - self.start, stop - self.start)
        arrays = {name: getattr(self, name)[sl].copy() for name in SAMPLED}
        return Reference(**arrays, leg_map={s: m[sl].copy() for s, m in self.leg_map.items()}, leg_joints=self.leg_joints,
                         hit_time_s=self.hit_time_s, duration_s=self.duration_s, time_scale=self.time_scale,
                         soles=self.soles, start=first, time_step_s=self.time_step_s)

    def copy(self) -> Reference:
        """A copy with arrays of its own."""
        return self.window(self.start)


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


def sole_poses(support: SupportMessage, sm: SwingModel) -> dict[str, SolePose]:
    """The plan's fixed sole poses from a ``swingopt.SupportPolygon`` message."""
    soles = {"left": support.left_sole, "right": support.right_sole}
    return {side: SolePose(side, sm.desc.soles[side].frame, np.array(soles[side].xyz, float), float(soles[side].yaw_rad))
            for side in SIDES}


def leg_joint_indices(sm: SwingModel) -> dict[str, np.ndarray]:
    """Indices (into the 33 joints) of the six joints of each leg, hip to ankle (robot.yaml groups)."""
    names = sm.kinematics.joint_names
    return {side: np.array([names.index(j) for j in sm.desc.groups[f"{side}_leg"]]) for side in SIDES}


@contextmanager
def _timed(timings: dict[str, float] | None, part: str) -> Iterator[None]:
    """Add the wall time of the block to ``timings[part]`` [s] (nothing when ``timings`` is None)."""
    t0 = time.perf_counter()
    yield
    if timings is not None:
        timings[part] = timings.get(part, 0.0) + time.perf_counter() - t0


@dataclass(frozen=True)
class SampleRange:
    """Which samples of the whole plan one build computes.

    Attributes:
        n: samples of the whole plan (t_f / s at 1 / dt, both ends included).
        first, stop: the samples asked for (``first`` .. ``stop - 1``).
        lo, hi: the samples evaluated: one more on each side where there is one (the COM velocity's central
            difference) and the ``cone`` split's QP samples around them (:func:`split_grid`).
    """

    n: int
    first: int
    stop: int
    lo: int
    hi: int


def split_grid(first: int, stop: int, n: int, step: int) -> np.ndarray:
    """The ``cone`` split's QP samples (every ``step``-th of the whole plan, and its last) that bracket ``first`` ..
    ``stop - 1``, so a window interpolates between the same QP solutions as the whole plan."""
    grid = np.unique(np.r_[np.arange(0, n, step), n - 1])
    lo = grid[int(np.searchsorted(grid, first, side="right")) - 1]
    hi = grid[min(int(np.searchsorted(grid, stop - 1, side="left")), len(grid) - 1)]
    return grid[(grid >= lo) & (grid <= hi)]


def sample_range(spline: BSplineMessage, settings: ReferenceSettings, from_time: float | None,
                 to_time: float | None) -> SampleRange:
    """The samples of the plan from ``from_time`` (None: 0) to ``to_time`` (None: t_f), both included [s]."""
    rate_hz = 1 / settings.time_step_s
    n = int(round(spline.duration_s / settings.time_scale * rate_hz)) + 1
    first = 0 if from_time is None else int(np.clip(np.ceil(from_time * rate_hz - 1e-9), 0, n - 1))
    stop = n if to_time is None else int(np.clip(np.floor(to_time * rate_hz + 1e-9) + 1, first + 1, n))
    lo, hi = max(first - 1, 0), min(stop + 1, n)
    if settings.feedforward_split == "cone":
        grid = split_grid(first, stop, n, _split_step(settings))
        lo, hi = min(lo, int(grid[0])), max(hi, int(grid[-1]) + 1)
    return SampleRange(n, first, stop, lo, hi)


def _split_step(settings: ReferenceSettings) -> int:
    return max(1, int(round(1 / (SPLIT_RATE_HZ * settings.time_step_s))))


def sample_spline(spline: BSplineMessage, t: np.ndarray, time_scale: float) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """q, qd, qdd (T, 39) of the time-scaled plan at swing times ``t`` [s]: q_s(t) = q(s t), qd_s = s qd, qdd_s = s^2 qdd."""
    curve = UniformBSpline(spline.n_ctrl, spline.degree, spline.duration_s)
    ctrl = torch.as_tensor(np.array(spline.control_points, float), dtype=torch.float64)
    tp = torch.as_tensor(np.minimum(t * time_scale, spline.duration_s), dtype=torch.float64)
    return (curve.evaluate(ctrl, tp), curve.evaluate(ctrl, tp, 1) * time_scale, curve.evaluate(ctrl, tp, 2) * time_scale**2)


def cone_split(tree: RigidBodyTree, q: torch.Tensor, qd: torch.Tensor, qdd: torch.Tensor, soles: dict[str, SolePose],
               specs: dict, mu: float, t: np.ndarray, grid: np.ndarray, timings: dict[str, float] | None = None
               ) -> tuple[dict, torch.Tensor]:
    """The ``cone`` split: corner forces inside friction pyramids of ``mu``, least squares
    (:func:`swingopt.robots.wrench_cone.distribute_wrench`), solved at the QP samples ``grid`` and interpolated.

    A yaw moment is taken by a couple of opposite horizontal forces on the feet as well as by each sole's
    torsion, and no sole is asked for more torsion than its load holds; the ``cop`` split asks the nearly
    unloaded sole for its share a_i of the yaw moment.

    Args:
        tree: the rigid-body tree.
        q, qd, qdd: (T, 39) samples at the times ``t``.
        soles, specs: the sole poses and rectangles; mu: friction coefficient of the pyramids.
        t: (T,) their times [s].
        grid: indices into ``t`` of the QP samples (the first and the last included).
        timings: optional wall-time accumulator (``cone_wrench``: the ground wrench, ``cone_qp``: the QPs).

    Returns:
        ``{side: (force (T, 3) [N], moment about the sole centre (T, 3) [N m])}`` and the left share (T,).
    """
    with _timed(timings, "cone_wrench"), torch.no_grad():
        f, n = (x.numpy() for x in contact.ground_wrench(tree, q[grid], qd[grid], qdd[grid]))
    with _timed(timings, "cone_qp"):
        d = distribute_wrench(f, n, soles, specs, mu)
    out = {}
    for side in SIDES:
        parts = []
        for arr in (d.force[side], d.moment[side]):
            parts.append(torch.as_tensor(np.stack([np.interp(t, t[grid], arr[:, j]) for j in range(3)], 1), dtype=torch.float64))
        out[side] = tuple(parts)
    fz = out["left"][0][:, 2] + out["right"][0][:, 2]
    return out, out["left"][0][:, 2] / torch.clamp(fz, min=1e-9)


class ReferenceBuilder:
    """Builds the references of one swing model, pair of soles and settings (the rigid-body tree made once).

    Args:
        sm: the swing model (from the artefacts' ``robot.urdf``).
        soles: the plan's fixed sole poses.
        settings: control step, time scale and feed-forward split (``validate``).
    """

    def __init__(self, sm: SwingModel, soles: dict[str, SolePose], settings: ReferenceSettings) -> None:
        if settings.feedforward_split not in SPLITS:
            raise ValueError(f"feed-forward split {settings.feedforward_split!r}: allowed {', '.join(SPLITS)}")
        self.sm, self.soles, self.settings = sm, soles, settings
        self.tree = RigidBodyTree(sm.kinematics, sm.urdf)
        self.legs = leg_joint_indices(sm)
        self.specs = {side: sm.desc.soles[side] for side in SIDES}

    def build(self, spline: BSplineMessage, from_time: float | None = None, to_time: float | None = None,
              chunk: int = 400, timings: dict[str, float] | None = None) -> Reference:
        """Sample the plan ``spline`` and everything derived from it, for the whole swing or for a window of it.

        Args:
            spline: the ``/offline/spline`` message (or a modified copy of it: the online stage's plan).
            from_time, to_time: only the samples from t_c = ``from_time`` to ``to_time`` [s] (None: from 0, to
                t_f). Each is the sample the whole build gives (to rounding, about 1e-12: torch batches of
                another size): the COM velocity's central difference and the ``cone`` split's QP samples are
                taken on the whole plan's grid.
            chunk: samples per batch of the torch computations (bounds memory).
            timings: optional wall-time accumulator per part [s] (``spline``, ``cone_wrench``, ``cone_qp``,
                ``newton_euler``, ``zmp_com``, ``racket``, ``leg_maps``).
        """
        settings, tree = self.settings, self.tree
        rng = sample_range(spline, settings, from_time, to_time)
        t = np.arange(rng.lo, rng.hi) / (1 / settings.time_step_s)
        with _timed(timings, "spline"):
            q, qd, qdd = sample_spline(spline, t, settings.time_scale)
        a, b = max(rng.first - 1, 0) - rng.lo, min(rng.stop + 1, rng.n) - rng.lo  # the samples and their neighbours
        if settings.feedforward_split == "cone":
            grid = split_grid(rng.first, rng.stop, rng.n, _split_step(settings)) - rng.lo
            feet_all, share_all = cone_split(tree, q, qd, qdd, self.soles, self.specs, settings.friction_mu, t, grid, timings)
        out: dict[str, list[torch.Tensor]] = {}
        with torch.no_grad():
            for c in range(a, b, chunk):
                sl = slice(c, min(b, c + chunk))
                if settings.feedforward_split == "cone":
                    feet, share = {side: (feet_all[side][0][sl], feet_all[side][1][sl]) for side in SIDES}, share_all[sl]
                else:
                    with _timed(timings, "newton_euler"):
                        feet, share = sole_wrenches(tree, q[sl], qd[sl], qdd[sl], self.soles)
                for key, value in {**self._derived(q[sl], qd[sl], qdd[sl], feet, timings), "share": share}.items():
                    out.setdefault(key, []).append(value)
        cat = {k: torch.cat(v).numpy() for k, v in out.items()}
        keep, own = slice(rng.first - rng.lo - a, rng.stop - rng.lo - a), slice(rng.first - rng.lo, rng.stop - rng.lo)
        return Reference(
            t=t[own], q=q[own].numpy(), qd=qd[own].numpy(), qdd=qdd[own].numpy(), tau_ff=cat["tau"][keep],
            zmp=cat["zmp"][keep], com=cat["com"][keep], com_velocity=np.gradient(cat["com"], t[a:b], axis=0)[keep],
            left_share=cat["share"][keep], sweet_spot=cat["ss"][keep], normal=cat["normal"][keep],
            normal_speed=cat["speed"][keep], root_z_axis=rpy_to_matrix(q[own, 3:6])[:, :, 2].numpy(),
            leg_map={s: cat[f"map_{s}"][keep] for s in SIDES}, leg_joints=self.legs,
            hit_time_s=spline.hit_time_s / settings.time_scale, duration_s=spline.duration_s / settings.time_scale,
            time_scale=settings.time_scale, soles=self.soles, start=rng.first, time_step_s=settings.time_step_s,
        )

    def _derived(self, q: torch.Tensor, qd: torch.Tensor, qdd: torch.Tensor, feet: dict,
                 timings: dict[str, float] | None) -> dict[str, torch.Tensor]:
        """One batch of the derived samples: feed-forward torques, ZMP, COM, racket and leg maps."""
        km, tree = self.sm.kinematics, self.tree
        frames = {side: sp.frame for side, sp in self.soles.items()}
        out = {}
        with _timed(timings, "newton_euler"):
            out["tau"] = contact.joint_torques(tree, q, qd, qdd, feet, frames, centers=self.soles)
        with _timed(timings, "zmp_com"):
            out["zmp"], out["com"] = zmp(tree, q, qd, qdd), center_of_mass(tree, q)
        with _timed(timings, "racket"):
            poses = km.link_poses(q, km.jacobian_frames([SWEET_SPOT_FRAME] + list(frames.values())))
            jac = km.jacobian(q, SWEET_SPOT_FRAME, poses=poses)
            out["normal"] = poses[SWEET_SPOT_FRAME][:, :3, 2]
            out["ss"] = poses[SWEET_SPOT_FRAME][:, :3, 3]
            out["speed"] = torch.einsum("bi,bij,bj->b", out["normal"], jac[:, :3], qd)
        with _timed(timings, "leg_maps"):
            for side in SIDES:
                js = km.jacobian(q, frames[side], poses=poses)
                legs = 6 + torch.as_tensor(self.legs[side])
                out[f"map_{side}"] = -torch.linalg.solve(js[:, :, legs], js[:, :, list(ROOT_OFFSET_DOFS)])
        return out


def build_reference(sm: SwingModel, spline: BSplineMessage, soles: dict[str, SolePose], settings: ReferenceSettings,
                    from_time: float | None = None, to_time: float | None = None,
                    timings: dict[str, float] | None = None) -> Reference:
    """The plan ``spline`` sampled at the control rate, whole or from ``from_time`` to ``to_time`` [s]
    (:meth:`ReferenceBuilder.build`; build a :class:`ReferenceBuilder` once to sample several plans)."""
    return ReferenceBuilder(sm, soles, settings).build(spline, from_time, to_time, timings=timings)
