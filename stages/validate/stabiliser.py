"""A ZMP stabiliser in the spirit of Kajita et al. 2010 (the paper's [13]).

Kajita's stabiliser tracks a linear-inverted-pendulum reference: it feeds the COM
error back into a modified ZMP target, realises that ZMP with foot moment control
(ankle damping control) and keeps the body upright. Here, every control step:

1. COM feedback into the ZMP target (LIPM tracking)::

       p_d = p_ref + k_com (c - c_ref)_xy + k_com_velocity (c' - c'_ref)_xy

   projected into the planned support polygon shrunk by ``zmp_limit_margin_m`` (the
   steps where it had to be projected are counted).
2. Ankle damping control, per foot, in the sole's axes: the measured total ZMP p_m
   should move by e = p_d - p_m; the ankle reference angles (pitch about y, roll about
   x) follow::

       d(dtheta_pitch)/dt = + f_z e_x / D - dtheta_pitch / T
       d(dtheta_roll)/dt  = - f_z e_y / D - dtheta_roll / T

   (f_z the foot's measured normal force [N], D = ``ankle_damping`` [N m s/rad],
   T = ``ankle_recovery_s`` [s]; a positive pitch offset presses the toe, moving the
   centre of pressure forward). Each offset is limited to ``max_ankle_offset_rad``.
3. Hip (root) offset: the COM error and the body posture error move the hip through
   both legs (:attr:`~.reference.Reference.leg_map`, the soles stay where they are)::

       d(dr_xy)/dt = -k_hip (c - c_ref)_xy - dr_xy / T_hip
       dr_rp = -k_posture (rpy_m - rpy_ref)_(roll, pitch)

   with ``|dr_xy| <= max_hip_offset_m``.

The result is an offset (n_joints,) added to the leg joint references. Switched off
(``validate.stabiliser.enabled=false``) it returns zeros and the joints track the plan alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swingopt.stages.validate.reference import SIDES, Reference
from swingopt.stages.validate.settings import StabiliserGains

ANKLE_PITCH, ANKLE_ROLL = 4, 5
"""Positions of the ankle pitch and roll joints in a leg's six joints (hip yaw first)."""


@dataclass(frozen=True)
class Sensors:
    """What the stabiliser measures at one step.

    Attributes:
        zmp: (2,) measured ZMP [m] (centre of pressure of all sole contacts); NaN without contact.
        foot_fz: {side: normal force [N]}.
        com, com_velocity: (3,) measured COM [m] and its velocity [m/s].
        root_rpy: (3,) measured root roll, pitch, yaw [rad].
    """

    zmp: np.ndarray
    foot_fz: dict[str, float]
    com: np.ndarray
    com_velocity: np.ndarray
    root_rpy: np.ndarray


@dataclass(frozen=True)
class HalfPlanes:
    """A convex polygon as half-planes n_e . x <= c_e (outward unit normals n_e, (k, 2); offsets c_e, (k,))."""

    normals: np.ndarray
    offsets: np.ndarray
    centroid: np.ndarray

    @classmethod
    def of(cls, hull: np.ndarray) -> HalfPlanes:
        """From a counter-clockwise polygon (k, 2) [m]."""
        hull = np.asarray(hull, float)
        edges = np.roll(hull, -1, axis=0) - hull
        normals = np.c_[edges[:, 1], -edges[:, 0]] / np.linalg.norm(edges, axis=1)[:, None]  # outward for CCW
        return cls(normals, np.einsum("ij,ij->i", normals, hull), hull.mean(axis=0))

    def margin(self, point: np.ndarray) -> float:
        """min_e (c_e - n_e . x) [m]: inside, the distance to the boundary; outside, minus the largest edge violation."""
        return float(np.min(self.offsets - self.normals @ point))


def project_into(poly: HalfPlanes, point: np.ndarray, margin: float) -> tuple[np.ndarray, bool]:
    """``point`` moved straight towards the polygon's centroid until it is ``margin`` inside every edge.

    x(s) = p + s (g - p) meets n_e . x(s) <= c_e - margin for
    s >= (n_e . p - c_e + margin) / (n_e . (p - g)) on the edges with n_e . (p - g) > 0
    (exact; s <= 1 while the centroid itself is ``margin`` inside).

    Returns:
        The point (2,) and whether it had to be moved.
    """
    excess = poly.normals @ point - poly.offsets + margin
    if np.all(excess <= 0):
        return point, False
    toward = poly.normals @ (point - poly.centroid)
    pos = toward > 0
    s = float(np.clip(np.max(excess[pos] / toward[pos]), 0.0, 1.0)) if np.any(pos) else 1.0
    return point + s * (poly.centroid - point), True


class Stabiliser:
    """Kajita-style ZMP stabiliser acting on the leg joint references.

    Args:
        gains: the gains.
        ref: the plan at the control rate.
        hull: (k, 2) the planned support polygon, counter-clockwise [m].
        n_joints: number of joints.
        dt: control period [s].
    """

    def __init__(self, gains: StabiliserGains, ref: Reference, hull: np.ndarray, n_joints: int, dt: float) -> None:
        self.g, self.ref, self.n, self.dt = gains, ref, n_joints, dt
        self.poly = HalfPlanes.of(hull)
        self.ankle = {side: np.zeros(2) for side in SIDES}  # (pitch, roll) offsets [rad]
        self.hip_xy = np.zeros(2)
        self.zmp_target = np.full(2, np.nan)
        self.projected_steps = 0
        self.yaw = {side: ref.soles[side].yaw for side in SIDES}

    def offsets(self, k: int, s: Sensors) -> np.ndarray:
        """Leg joint reference offsets (n_joints,) [rad] at sample ``k`` of the reference."""
        out = np.zeros(self.n)
        if not self.g.enabled:
            return out
        g, ref, dt = self.g, self.ref, self.dt
        com_err = s.com[:2] - ref.com[k, :2]
        p_d = ref.zmp[k] + g.k_com * com_err + g.k_com_velocity * (s.com_velocity[:2] - ref.com_velocity[k, :2])
        p_d, moved = project_into(self.poly, p_d, g.zmp_limit_margin_m)
        self.projected_steps += moved
        self.zmp_target = p_d
        e_world = p_d - s.zmp if np.all(np.isfinite(s.zmp)) else np.zeros(2)
        self.hip_xy += dt * (-g.k_hip * com_err - self.hip_xy / g.hip_recovery_s)
        norm = np.linalg.norm(self.hip_xy)
        if norm > g.max_hip_offset_m:
            self.hip_xy *= g.max_hip_offset_m / norm
        rp_err = s.root_rpy[:2] - ref.q[k, 3:5]
        root = np.array([self.hip_xy[0], self.hip_xy[1], -g.k_posture * rp_err[0], -g.k_posture * rp_err[1]])
        for side in SIDES:
            c, sn = np.cos(self.yaw[side]), np.sin(self.yaw[side])
            e = np.array([c * e_world[0] + sn * e_world[1], -sn * e_world[0] + c * e_world[1]])  # sole axes
            fz = s.foot_fz[side]
            rate = np.array([fz * e[0], -fz * e[1]]) / g.ankle_damping - self.ankle[side] / g.ankle_recovery_s
            self.ankle[side] = np.clip(self.ankle[side] + dt * rate, -g.max_ankle_offset_rad, g.max_ankle_offset_rad)
            legs = ref.leg_joints[side]
            out[legs] += ref.leg_map[side][k] @ root
            out[legs[ANKLE_PITCH]] += self.ankle[side][0]
            out[legs[ANKLE_ROLL]] += self.ankle[side][1]
        return out
