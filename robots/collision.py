"""Self-collision distances of Eq. 13 between link capsules.

Each link in a checked pair is represented by a capsule fitted to its main box (the
largest by volume): the segment runs along the box's longest axis, the radius is the
larger half-extent of the two other axes, and the segment's half-length is the
box's half-length minus the radius (at least 0). The capsule covers the box except
for the edges of its cross-section. This is finer than the paper's representative
points; d(L_i, L_j) is the capsule distance (negative when they overlap):

    d = |closest points of the two segments| - r_i - r_j.

The closest points of two segments follow Ericson (Real-Time Collision Detection,
5.1.9), vectorised over time samples and differentiable (away from parallel segments).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from swingopt.robots.geometry import LinkBox, urdf_boxes
from swingopt.robots.model import RobotModel
from swingopt.robots.rotations import skew

DT = torch.float64


@dataclass(frozen=True)
class Capsule:
    """A capsule in a link frame: segment ends a, b (3,) [m] and radius [m]."""

    link: str
    a: np.ndarray
    b: np.ndarray
    radius: float


def link_capsules(urdf: str, links: set[str]) -> dict[str, Capsule]:
    """Capsules of ``links`` from their largest collision box."""
    best: dict[str, tuple[float, LinkBox]] = {}
    for box in urdf_boxes(urdf):
        if box.link in links:
            vol = float(np.prod(box.size))
            if box.link not in best or vol > best[box.link][0]:
                best[box.link] = (vol, box)
    out = {}
    for link in links:
        if link not in best:
            raise ValueError(f"link {link!r} has no collision box")
        box = best[link][1]
        axis = int(np.argmax(box.size))
        others = [i for i in range(3) if i != axis]
        radius = float(max(box.size[others]) / 2)
        half = max(float(box.size[axis]) / 2 - radius, 0.0)
        direction = box.rotation[:, axis]
        out[link] = Capsule(link, box.center - half * direction, box.center + half * direction, radius)
    return out


def _world_ends(capsule: Capsule, pose: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The capsule's segment ends a, b in world coordinates, each (T, 3) [m], from its link's poses (T, 4, 4)."""
    rot, origin = pose[:, :3, :3], pose[:, :3, 3]
    return rot @ torch.as_tensor(capsule.a, dtype=DT) + origin, rot @ torch.as_tensor(capsule.b, dtype=DT) + origin


def segment_distance(p1: torch.Tensor, q1: torch.Tensor, p2: torch.Tensor, q2: torch.Tensor, closest: bool = False):
    """Distance (...,) between segments [p1, q1] and [p2, q2] (..., 3).

    With ``closest=True`` also return the segment parameters s, t (...,) of the closest points.
    """
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = (d1 * d1).sum(-1)
    e = (d2 * d2).sum(-1)
    f = (d2 * r).sum(-1)
    c = (d1 * r).sum(-1)
    b = (d1 * d2).sum(-1)
    eps = 1e-12
    denom = a * e - b * b
    safe_denom = torch.where(denom > eps, denom, torch.ones_like(denom))
    s = torch.where(denom > eps, ((b * f - c * e) / safe_denom).clamp(0, 1), torch.zeros_like(a))
    t = (b * s + f) / e.clamp_min(eps)
    s = torch.where(t < 0, (-c / a.clamp_min(eps)).clamp(0, 1), torch.where(t > 1, ((b - c) / a.clamp_min(eps)).clamp(0, 1), s))
    t = t.clamp(0, 1)
    diff = p1 + d1 * s.unsqueeze(-1) - (p2 + d2 * t.unsqueeze(-1))
    dist = torch.sqrt((diff * diff).sum(-1) + 1e-18)
    return (dist, s, t) if closest else dist


class PairDistances:
    """d(L_i, L_j) for the configured pairs, batched over configurations.

    Args:
        model: kinematics.
        urdf: the URDF text (boxes).
        pairs: link-name pairs.
    """

    def __init__(self, model: RobotModel, urdf: str, pairs: list[tuple[str, str]]) -> None:
        self.model, self.pairs = model, [tuple(p) for p in pairs]
        self.capsules = link_capsules(urdf, {l for p in self.pairs for l in p})
        self.names = [f"{a}-{b}" for a, b in self.pairs]

    def distances_and_jacobian(self, q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Distances (T, n_pairs) [m] and their Jacobian (T, n_pairs, n_dof) in closed form.

        The distance between closest points c_a, c_b is stationary in the segment
        parameters, so d d / d q = u^T (J_{c_a} - J_{c_b}) with u the unit vector from c_b
        to c_a and J_c = J_v - [c - o]x J_omega the Jacobian of a point fixed in its link.
        """
        km = self.model
        links = sorted(self.capsules)
        poses = km.link_poses(q, km.jacobian_frames(links))
        jacs = {l: km.jacobian(q, l, poses=poses) for l in links}
        ends = {l: _world_ends(self.capsules[l], poses[l]) for l in links}
        dists, grads = [], []
        for a, b in self.pairs:
            d, s, t = segment_distance(*ends[a], *ends[b], closest=True)
            ca = ends[a][0] + (ends[a][1] - ends[a][0]) * s.unsqueeze(-1)
            cb = ends[b][0] + (ends[b][1] - ends[b][0]) * t.unsqueeze(-1)
            u = (ca - cb) / d.unsqueeze(-1)
            ja = jacs[a][:, :3] - skew(ca - poses[a][:, :3, 3]) @ jacs[a][:, 3:]
            jb = jacs[b][:, :3] - skew(cb - poses[b][:, :3, 3]) @ jacs[b][:, 3:]
            dists.append(d - self.capsules[a].radius - self.capsules[b].radius)
            grads.append(torch.einsum("ti,tik->tk", u, ja - jb))
        return torch.stack(dists, 1), torch.stack(grads, 1)

    def __call__(self, q: torch.Tensor) -> torch.Tensor:
        """(T, n_pairs) distances [m] at configurations q (T, n_dof)."""
        links = sorted(self.capsules)
        poses = self.model.link_poses(q, links)
        ends = {l: _world_ends(self.capsules[l], poses[l]) for l in links}
        out = []
        for a, b in self.pairs:
            d = segment_distance(*ends[a], *ends[b])
            out.append(d - self.capsules[a].radius - self.capsules[b].radius)
        return torch.stack(out, 1)
