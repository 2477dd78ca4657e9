"""Beyond the paper: the listed links stay above the floor (``offline.floor_links``, ``offline.floor_clearance_m``).

The paper's swing keeps the racket high; a swing moved online towards a lower ball (issue 9's -z sweep) brought the
racket head down onto the floor in PyBullet (``non_sole_contact: RACKET touches the floor`` at -z 0.28 m/s on
paper_cwc). The row of a collision box of a listed link is the height of its lowest corner above the floor, minus
epsilon_f:

    c_z + p_z - sum_j |R_zj| h_j - z_floor - epsilon_f >= 0,

with c the box centre and R its axes in the world (the link's pose times the box's own), h its half edges and z_floor
the soles' height (the floor the validation puts them on). It is exact for the box (the lowest corner, not a bound)
and PyBullet collides the same boxes with the floor plane. One row per box and grid time; the dense check is the
same formula at 1 kHz.
"""

from __future__ import annotations

import numpy as np
import torch

from swingopt.pipeline.errors import ConfigError
from swingopt.robots.geometry import LinkBox, urdf_boxes
from swingopt.robots.loader import SwingModel
from swingopt.stages.offline.families.base import (
    DT,
    BuildContext,
    DenseSwing,
    Family,
    FamilyEval,
    grid_eval,
    needed_times,
    per_sample_jacobian,
    worst_margin,
)
from swingopt.stages.offline.messages import FamilyMargin

FLOOR_TOL_M = 1e-3
"""Dense-grid tolerance of the floor clearance [m]."""


def check_floor_links(model: SwingModel, links: list[str]) -> list[LinkBox]:
    """Every link of ``offline.floor_links`` has a collision box in the model's URDF; returns those links' boxes.

    Raises:
        ConfigError: naming the link and listing those that have boxes.
    """
    boxes = urdf_boxes(model.urdf)
    boxed = sorted({b.link for b in boxes})
    for link in links:
        if link not in boxed:
            raise ConfigError("offline.floor_links", list(links), f"links with collision boxes: {boxed}",
                              f"{link!r} has no collision box" if link in model.kinematics.link_names else f"unknown link {link!r}")
    return [b for b in boxes if b.link in links]


class FloorClearance(Family, name="floor", unit="m",
                     quantity="lowest corner of the listed links' collision boxes above the floor, minus epsilon_f"):
    """Rows lowest corner z - z_floor - epsilon_f >= 0 per collision box of ``offline.floor_links``.

    Args:
        ctx: the build context (the model's URDF boxes and kinematics, the soles' height).
        clearance_m: epsilon_f [m].
        links: the links whose boxes the rows keep above the floor.

    Raises:
        ConfigError: a listed link is not in the robot, or has no collision box (the message lists those that have).
    """

    @classmethod
    def build(cls, ctx: BuildContext) -> FloorClearance | None:
        off = ctx.off
        if off.floor_clearance_m is None or not off.floor_links:
            return None
        return cls(ctx, float(off.floor_clearance_m), list(off.floor_links))

    def __init__(self, ctx: BuildContext, clearance_m: float, links: list[str]) -> None:
        super().__init__(ctx.problem, FLOOR_TOL_M)
        self.km = ctx.model.kinematics
        mine = check_floor_links(ctx.model, links)
        self.links = list(dict.fromkeys(links))
        self._link_of_box = [self.links.index(b.link) for b in mine]
        self._center = torch.as_tensor(np.array([b.center for b in mine]), dtype=DT)  # (B, 3) in the link frame
        self._axes = torch.as_tensor(np.array([b.rotation for b in mine]), dtype=DT)  # (B, 3, 3) box axes in the link frame
        self._half = torch.as_tensor(np.array([0.5 * b.size for b in mine]), dtype=DT)  # (B, 3)
        self.floor_z = float(min(s.position[2] for s in ctx.soles.values()))
        self.clearance_m = clearance_m
        counts: dict[str, int] = {}
        self.labels = []
        for b in mine:
            counts[b.link] = counts.get(b.link, 0) + 1
            self.labels.append(f"{b.link} box {counts[b.link] - 1}")

    def heights(self, q: torch.Tensor) -> torch.Tensor:
        """(T, B) the lowest corner of every box above the floor, minus epsilon_f [m], at configurations q (T, K)."""
        poses = self.km.link_poses(q, self.links)
        stacked = torch.stack([poses[link] for link in self.links], 1)  # (T, L, 4, 4)
        pose = stacked[:, self._link_of_box]  # (T, B, 4, 4)
        rot, origin = pose[..., :3, :3], pose[..., :3, 3]
        centre_z = (rot[..., 2, :] * self._center).sum(-1) + origin[..., 2]  # (T, B)
        axes_z = torch.einsum("tbj,bjk->tbk", rot[..., 2, :], self._axes)  # the z row of the box's world axes
        return centre_z - (axes_z.abs() * self._half).sum(-1) - self.floor_z - self.clearance_m

    def rows(self, x: np.ndarray) -> FamilyEval:
        return self._rows(x, None)

    def needed_rows(self, x: np.ndarray, needed: np.ndarray) -> FamilyEval:
        return self._rows(x, needed_times(needed, len(self.labels)))

    def _rows(self, x: np.ndarray, times: np.ndarray | None) -> FamilyEval:
        z, _ = self.problem.unpack(x)
        val, jac = per_sample_jacobian(self.problem, lambda q, qd, qdd: self.heights(q), z, (0,), self.name, times)
        return grid_eval(self, val, jac, self.labels)

    def values(self, x: np.ndarray) -> np.ndarray:
        z, _ = self.problem.unpack(x)
        with torch.no_grad():
            return self.heights(self.problem.grid_state(z, self.name)[0]).reshape(-1).numpy()

    def margins(self, swing: DenseSwing) -> list[FamilyMargin]:
        with torch.no_grad():
            m = self.heights(swing.q).numpy()
        return [worst_margin(self, m, self.labels, swing.t.numpy())]

    def exchange_margin(self, swing: DenseSwing, trigger: float) -> np.ndarray:
        with torch.no_grad():
            return self.heights(swing.q).min(1).values.numpy() + trigger * self.tolerance
