"""Cheap lower bounds on the box distances of link pairs, to skip the PyBullet queries that cannot come close.

Each collision box of a link lies inside its enclosing capsule: the segment along the box's longest
edge through its centre, with the radius of the half-diagonal of the other two edges. Two boxes are
therefore at least ``segment distance - r_a - r_b`` apart (negative when the capsules overlap), and a
link pair at least the smallest of these over its box pairs. The bound is exact for the capsules, costs
one batched forward kinematics and one batched segment distance for all pairs and times, and is used by
:class:`~swingopt.stages.offline.families.collision.PairPool` to query PyBullet only where a pair may be
within the margin.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import torch

from swingopt.robots.collision import segment_distance
from swingopt.robots.geometry import urdf_boxes
from swingopt.robots.model import RobotModel

DT = torch.float64


class BoxDistanceBound:
    """Lower bounds (T, P) [m] on the signed box distances of ``pairs`` at configurations q (T, n_dof).

    Args:
        model: kinematics (q = [root xyz (3) [m], root rpy (3) [rad], joints (n_joints) [rad]]).
        urdf: the URDF text whose ``<collision>`` boxes PyBullet collides.
        pairs: link-name pairs (A, B).
        softness_m: s of the soft minimum over a pair's box pairs that the bounded distance uses
            (:class:`~swingopt.robots.box_distance.BoxPairDistances`): the bound is lowered by
            ``s * ln(n)`` for a pair of n box pairs, since the soft minimum lies at most that far below
            the smallest box distance (0: the exact minimum).

    A link with a non-box collision shape has no capsule: its pairs read ``-inf`` (always queried).
    """

    def __init__(self, model: RobotModel, urdf: str, pairs: list[tuple[str, str]], softness_m: float = 0.0) -> None:
        self.model, self.pairs = model, [tuple(p) for p in pairs]
        boxes = urdf_boxes(urdf)
        boxed = {b.link for b in boxes}
        other_shapes = _links_with_other_shapes(urdf)
        self.links = sorted({x for p in self.pairs for x in p if x in boxed and x not in other_shapes})
        cap_link, ends_a, ends_b, radius = [], [], [], []
        for b in boxes:
            if b.link not in self.links:
                continue
            i = int(np.argmax(b.size))
            axis, half = b.rotation[:, i], 0.5 * b.size[i]
            cap_link.append(self.links.index(b.link))
            ends_a.append(b.center - half * axis)
            ends_b.append(b.center + half * axis)
            radius.append(0.5 * math.hypot(*(b.size[j] for j in range(3) if j != i)))
        links = np.array(cap_link, int)
        self._cap_link = torch.as_tensor(links)
        self._a = torch.as_tensor(np.array(ends_a).reshape(-1, 3), dtype=DT)
        self._b = torch.as_tensor(np.array(ends_b).reshape(-1, 3), dtype=DT)
        self._radius = torch.as_tensor(radius, dtype=DT)
        first, second, owner, unbounded, drop = [], [], [], [], []
        for k, (a, b) in enumerate(self.pairs):
            if a not in self.links or b not in self.links:
                unbounded.append(k)
                continue
            ia, ib = np.flatnonzero(links == self.links.index(a)), np.flatnonzero(links == self.links.index(b))
            first += [int(i) for i in ia for _ in ib]
            second += [int(j) for _ in ia for j in ib]
            owner += [k] * (len(ia) * len(ib))
            drop.append(softness_m * math.log(len(ia) * len(ib)))
        self._first, self._second = torch.as_tensor(first, dtype=torch.long), torch.as_tensor(second, dtype=torch.long)
        self._owner = torch.as_tensor(owner, dtype=torch.long)
        self._unbounded = torch.as_tensor(unbounded, dtype=torch.long)
        self._soft_drop = torch.zeros(len(self.pairs), dtype=DT)
        bounded = [k for k in range(len(self.pairs)) if k not in set(unbounded)]
        self._soft_drop[bounded] = torch.as_tensor(drop, dtype=DT)

    def __call__(self, q: torch.Tensor) -> torch.Tensor:
        """(T, P) lower bounds [m] on the pairs' box distances at q (T, n_dof)."""
        q = torch.as_tensor(q, dtype=DT)
        out = torch.full((q.shape[0], len(self.pairs)), math.inf, dtype=DT)
        if len(self._owner):
            with torch.no_grad():
                poses = self.model.link_poses(q, self.links)
                frames = torch.stack([poses[name] for name in self.links], 1)[:, self._cap_link]  # (T, C, 4, 4)
                rot, origin = frames[..., :3, :3], frames[..., :3, 3]
                wa = (rot @ self._a[None, :, :, None])[..., 0] + origin
                wb = (rot @ self._b[None, :, :, None])[..., 0] + origin
                i, j = self._first, self._second
                gap = segment_distance(wa[:, i], wb[:, i], wa[:, j], wb[:, j]) - self._radius[i] - self._radius[j]
                out = out.scatter_reduce(1, self._owner.expand(q.shape[0], -1), gap, reduce="amin")
        out = out - self._soft_drop
        out[:, self._unbounded] = -math.inf
        return out


def _links_with_other_shapes(urdf: str) -> set[str]:
    """Links with a ``<collision>`` that is not a box (mesh, cylinder, sphere): no capsule bounds them here."""
    root = ET.fromstring(urdf)
    return {str(link.get("name")) for link in root.findall("link")
            for col in link.findall("collision") if col.find("geometry/box") is None}
