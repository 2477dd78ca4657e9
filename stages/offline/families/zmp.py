"""Eqs. 14-15: the ZMP (full multibody dynamics) at least epsilon_b inside the support polygon.

One formula for the NLP, the exchange trigger and the dense check: the inward distance of the
ZMP to each edge of the (convex) support polygon, n_e . p - c_e, minus epsilon_b
(``offline.zmp_margin_m``). The NLP has one row per edge and grid time; the dense margin is
the minimum over the edges, which is the distance to the boundary inside the polygon and
negative outside (there it is minus the largest distance beyond an edge's line, not the
Euclidean distance to the polygon: both are negative exactly outside).
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.optimize import linprog

from swingopt.pipeline.errors import InfeasibleError
from swingopt.robots.dynamics import zmp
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

ZMP_TOL_M = 1e-3
"""Dense-grid tolerance of the ZMP margin [m]."""


def edge_half_planes(hull) -> tuple[torch.Tensor, torch.Tensor]:
    """Inward unit normals n_e (E, 2) and offsets c_e (E,) of a counter-clockwise convex polygon's edges (k, 2):
    a point p is inside iff n_e . p - c_e >= 0 for every edge e."""
    hull = torch.as_tensor(np.asarray(hull, float), dtype=DT)
    edge = torch.roll(hull, -1, 0) - hull
    normals = torch.stack([-edge[:, 1], edge[:, 0]], 1) / edge.norm(dim=1, keepdim=True)  # inward
    return normals, (normals * hull).sum(1)


def edge_distances(points: torch.Tensor, normals: torch.Tensor, offsets: torch.Tensor) -> torch.Tensor:
    """Inward distances (T, E) of points (T, 2) to the lines of the edges (positive inside)."""
    return points @ normals.T - offsets


class Zmp(Family, name="zmp", unit="m",
          quantity="min over the support polygon's edges of the ZMP's inward distance, minus epsilon_b"):
    """Edge rows n_e . p_zmp(t) - c_e - epsilon_b >= 0 (Eq. 14 with delta = +1: inside with margin)."""


    @classmethod
    def build(cls, ctx: BuildContext) -> Zmp | None:
        return cls(ctx, ctx.off.zmp_margin_m) if ctx.off.zmp else None

    def __init__(self, ctx: BuildContext, zmp_margin_m: float) -> None:
        super().__init__(ctx.problem, ZMP_TOL_M)
        self.tree, self.zmp_margin_m = ctx.tree, zmp_margin_m
        self.screen = ctx.off.zmp_screen_m
        self.normals, self.offsets = edge_half_planes(ctx.polygon.hull)

    def point(self, q: torch.Tensor, qd: torch.Tensor, qdd: torch.Tensor) -> torch.Tensor:
        """The ZMP (T, 2) from full dynamics."""
        return zmp(self.tree, q, qd, qdd)

    def edge_margins(self, points: torch.Tensor) -> torch.Tensor:
        """The family's formula: inward edge distance minus epsilon_b, (T, E) of ZMPs (T, 2)."""
        return edge_distances(points, self.normals, self.offsets) - self.zmp_margin_m

    def rows(self, x: np.ndarray) -> FamilyEval:
        return self._rows(x, None)

    def needed_rows(self, x: np.ndarray, needed: np.ndarray) -> FamilyEval:
        """Only the grid times with a needed edge row run the dynamics (and its backward pass)."""
        return self._rows(x, needed_times(needed, len(self.offsets)))

    def _rows(self, x: np.ndarray, times: np.ndarray | None) -> FamilyEval:
        z, _ = self.problem.unpack(x)
        val, jac = per_sample_jacobian(self.problem, self.point, z, (0, 1, 2), self.name, times)
        djac = torch.einsum("ek,tkx->tex", self.normals, jac)
        margins = self.edge_margins(torch.nan_to_num(val, posinf=0.0))
        if times is not None:
            margins[~torch.as_tensor(times)] = torch.inf
        return grid_eval(self, margins, djac, [f"edge {e}" for e in range(len(self.offsets))])

    def values(self, x: np.ndarray) -> np.ndarray:
        z, _ = self.problem.unpack(x)
        with torch.no_grad():
            return self.edge_margins(self.point(*self.problem.grid_state(z, self.name))).reshape(-1).numpy()

    def margins(self, swing: DenseSwing) -> list[FamilyMargin]:
        m = self.edge_margins(self.point(swing.q, swing.qd, swing.qdd)).numpy()
        return [worst_margin(self, m, [f"edge {e}" for e in range(m.shape[1])], swing.t.numpy())]

    def exchange_margin(self, swing: DenseSwing, trigger: float) -> np.ndarray:
        return self.edge_margins(self.point(swing.q, swing.qd, swing.qdd)).min(1).values.numpy() + trigger * self.tolerance

    def check_feasible(self) -> None:
        """epsilon_b must be smaller than the polygon's inradius (the largest distance any point has from all its
        edges: the Chebyshev centre LP), and the rest poses' COM projections must keep it."""
        normals, offsets = self.normals.numpy(), self.offsets.numpy()
        # max r s.t. n_e . p - c_e >= r for every edge e
        res = linprog([0, 0, -1], A_ub=np.c_[-normals, np.ones(len(normals))], b_ub=-offsets, bounds=[(None, None)] * 2 + [(0, None)],
                      method="highs")
        inradius = float(-res.fun)
        if self.zmp_margin_m >= inradius:
            raise InfeasibleError("zmp", "offline.zmp_margin_m", self.zmp_margin_m, f"< {inradius:.4f} m, the support polygon's inradius",
                                  "no point of the support polygon is that far from all its edges")
        # at t = 0 and t_f the robot is at rest (Eq. 10), so the ZMP is the COM's ground projection
        p = self.problem
        for k, name in ((0, "initial"), (2, "final")):
            com = p.km.center_of_mass(p.key_poses[k])[0, :2].reshape(1, 2)
            d = float(edge_distances(com, self.normals, self.offsets).min())
            if d < self.zmp_margin_m:
                raise InfeasibleError("zmp", "offline.zmp_margin_m", self.zmp_margin_m, f"<= {d:.4f} m",
                                      f"the {name} key pose is at rest and its COM projection is {d:.4f} m inside the support polygon")
