"""Sole poses r_L, r_R and the support polygon S(r_L, r_R) of Eqs. 11 and 14.

A sole is flat on the floor: its pose is the sole-centre position (x, y, z) [m] and
a yaw [rad]. The support polygon of double support is the convex hull of both sole
rectangles (robot.yaml ``soles.*.rectangle``) placed at those poses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swingopt.robots.description import SoleSpec


@dataclass(frozen=True)
class SolePose:
    """A flat sole pose.

    Attributes:
        side: ``"left"`` or ``"right"``.
        frame: sole frame name.
        position: (3,) sole-centre position [m] in the world.
        yaw: rotation about the vertical [rad].
    """

    side: str
    frame: str
    position: np.ndarray
    yaw: float

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) orientation: Rz(yaw)."""
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def corners_xy(self, spec: SoleSpec) -> np.ndarray:
        """Sole rectangle corners (4, 2) in world x-y [m], counter-clockwise."""
        local = np.array(spec.corners())
        return local @ self.rotation[:2, :2].T + self.position[:2]


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (k, 2) of points (n, 2), counter-clockwise, no repeated end (monotone chain)."""
    pts = sorted(map(tuple, np.asarray(points, float)))
    if len(pts) < 3:
        return np.array(pts)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    upper: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def signed_distance(hull: np.ndarray, point: np.ndarray) -> float:
    """Signed distance [m] from ``point`` (2,) to the boundary of convex ``hull`` (k, 2).

    Positive inside (the distance to the nearest edge, d(S, r_zmp) of Eq. 14 with
    delta = +1), negative outside (minus the Euclidean distance to the polygon).
    """
    p = np.asarray(point, float)
    a, b = hull, np.roll(hull, -1, axis=0)
    edge = b - a
    normal_in = np.stack([-edge[:, 1], edge[:, 0]], 1) / np.linalg.norm(edge, axis=1, keepdims=True)
    d_lines = np.einsum("ij,ij->i", p - a, normal_in)
    if np.all(d_lines >= 0):
        return float(np.min(d_lines))
    t = np.clip(np.einsum("ij,ij->i", p - a, edge) / np.einsum("ij,ij->i", edge, edge), 0.0, 1.0)
    closest = a + t[:, None] * edge
    return -float(np.min(np.linalg.norm(p - closest, axis=1)))


@dataclass(frozen=True)
class SupportPolygon:
    """Both sole rectangles and their convex hull in world x-y [m]."""

    left_corners: np.ndarray  # (4, 2)
    right_corners: np.ndarray  # (4, 2)
    hull: np.ndarray  # (k, 2), counter-clockwise

    @classmethod
    def of(cls, left: SolePose, right: SolePose, left_spec: SoleSpec, right_spec: SoleSpec) -> SupportPolygon:
        lc, rc = left.corners_xy(left_spec), right.corners_xy(right_spec)
        return cls(lc, rc, convex_hull(np.vstack([lc, rc])))
