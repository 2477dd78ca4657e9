"""Eq. 13: every collision pair at least epsilon_c apart (``offline.collision_margin_m``).

The pairs are robot.yaml's ``collision_pairs`` plus ``offline.extra_collision_pairs``; the distance
is ``offline.collision_geometry``'s: the URDF boxes PyBullet collides (soft minimum over a link
pair's boxes, ``offline.collision_softness_m``) or one capsule per link. The NLP, the exchange
trigger and the dense check all use distance - epsilon_c.
"""

from __future__ import annotations

import numpy as np
import torch

from swingopt.pipeline.errors import ConfigError, InfeasibleError
from swingopt.robots.box_distance import BoxPairDistances
from swingopt.robots.collision import PairDistances
from swingopt.robots.loader import SwingModel
from swingopt.stages.offline.families.base import BuildContext, DenseSwing, Family, FamilyEval, configuration_rows, worst_margin
from swingopt.stages.offline.messages import FamilyMargin

COLLISION_TOL_M = 1e-3
"""Dense-grid tolerance of the collision margin [m]."""


def collision_pairs(sm: SwingModel, off) -> list[tuple[str, str]]:
    """Eq. 13's link pairs: robot.yaml ``collision_pairs`` plus ``offline.extra_collision_pairs`` (duplicates dropped).

    Raises:
        ConfigError: an extra pair names a link the robot does not have (the message lists the links).
    """
    links = set(sm.kinematics.link_names)
    out = [tuple(p) for p in sm.desc.collision_pairs]
    seen = {frozenset(p) for p in out}
    for a, b in off.extra_collision_pairs:
        for link in (a, b):
            if link not in links:
                raise ConfigError("offline.extra_collision_pairs", [a, b], sorted(links), f"unknown link {link!r}")
        if frozenset((a, b)) not in seen:
            seen.add(frozenset((a, b)))
            out.append((a, b))
    return out


def pair_distances(sm: SwingModel, off) -> PairDistances | BoxPairDistances:
    """The distance function of ``offline.collision_geometry`` over :func:`collision_pairs`: q (T, K) -> (T, n_pairs) [m]."""
    names = collision_pairs(sm, off)
    if off.collision_geometry == "boxes":
        return BoxPairDistances(sm.kinematics, sm.urdf, names, softness_m=off.collision_softness_m)
    return PairDistances(sm.kinematics, sm.urdf, names)


class Collision(Family, name="collision", unit="m", quantity="pair distance (boxes or capsules) minus epsilon_c"):
    """Rows d_ij(theta(t)) - epsilon_c >= 0 per pair and grid time, with the distance's closed-form Jacobian."""


    @classmethod
    def build(cls, ctx: BuildContext) -> Collision | None:
        off = ctx.off
        return cls(ctx, pair_distances(ctx.model, off), off.collision_margin_m, off.collision_geometry) if off.collision else None

    def __init__(self, ctx: BuildContext, pairs: PairDistances | BoxPairDistances, collision_margin_m: float,
                 collision_geometry: str) -> None:
        super().__init__(ctx.problem, COLLISION_TOL_M)
        self.pairs, self.collision_margin_m, self.collision_geometry = pairs, collision_margin_m, collision_geometry
        self.screen = ctx.off.collision_screen_m
        self._pair_dofs: list[np.ndarray] | None = None

    def clearance(self, distances: torch.Tensor) -> torch.Tensor:
        """The family's formula: distance - epsilon_c."""
        return distances - self.collision_margin_m

    def rows(self, x: np.ndarray) -> FamilyEval:
        return self._rows(x, None)

    def needed_rows(self, x: np.ndarray, needed: np.ndarray) -> FamilyEval:
        """Only the needed (time, pair) rows are queried (with box geometry; capsules compute every row)."""
        return self._rows(x, np.asarray(needed, bool).reshape(-1, len(self.pairs.names)))

    def _rows(self, x: np.ndarray, needed: np.ndarray | None) -> FamilyEval:
        z, _ = self.problem.unpack(x)
        q = self.problem.grid_state(z, self.name)[0]
        with torch.no_grad():
            if needed is not None and isinstance(self.pairs, BoxPairDistances):
                val, gq = self.pairs.distances_and_jacobian(q, needed)
                val = torch.where(torch.as_tensor(needed), val, torch.inf)
            else:
                val, gq = self.pairs.distances_and_jacobian(q)
        return configuration_rows(self, self.clearance(val), gq, list(self.pairs.names))

    def values(self, x: np.ndarray) -> np.ndarray:
        z, _ = self.problem.unpack(x)
        with torch.no_grad():
            return self.clearance(self.pairs(self.problem.grid_state(z, self.name)[0])).reshape(-1).numpy()

    def margins(self, swing: DenseSwing) -> list[FamilyMargin]:
        return [worst_margin(self, self.clearance(self.pairs(swing.q)).numpy(), list(self.pairs.names), swing.t.numpy())]

    def exchange_margin(self, swing: DenseSwing, trigger: float) -> np.ndarray:
        return self.clearance(self.pairs(swing.q)).numpy().min(1) + trigger * self.tolerance

    def pair_dofs(self) -> list[np.ndarray]:
        """Per pair, the DoFs its distance can depend on: the root and the joints on both links' chains."""
        if self._pair_dofs is None:
            km = self.problem.km
            q = torch.as_tensor(self.problem.key_poses[1:2], dtype=torch.float64)
            out = []
            for a, b in self.pairs.pairs:
                poses = km.link_poses(q, km.jacobian_frames([a, b]))
                cols = set(range(6))
                for link in (a, b):
                    jac = km.jacobian(q, link, poses=poses)[0].numpy()
                    cols |= set(np.flatnonzero(np.abs(jac).sum(0) > 0).tolist())
                out.append(np.array(sorted(cols)))
            self._pair_dofs = out
        return self._pair_dofs

    def structural_mask(self, evaluated: FamilyEval) -> np.ndarray:
        """A row can depend on every coefficient of its pair's DoFs whose basis function is non-zero at its time,
        even where the distance is capped (a zero row at the sampled points)."""
        p = self.problem
        mask = np.zeros((len(evaluated.values), p.n_x), bool)
        _, basis_n, _ = p.family_grid(self.name)
        dofs = self.pair_dofs()
        for r in range(len(evaluated.values)):
            k, j = divmod(r, len(dofs))
            coeffs = np.flatnonzero(np.abs(basis_n[0][k].numpy()) > 0)
            mask[r, (coeffs[:, None] * p.K + dofs[j][None, :]).reshape(-1)] = True
        return mask

    def check_feasible(self) -> None:
        """The key poses themselves must keep epsilon_c (they are fixed by Eq. 10)."""
        d = self.pairs(torch.as_tensor(self.problem.key_poses)).numpy()
        k, j = np.unravel_index(int(np.argmin(d)), d.shape)
        if self.clearance(torch.as_tensor(d[k, j])) < 0:
            raise InfeasibleError("collision", "offline.collision_margin_m", self.collision_margin_m, f"<= {d[k, j]:.4f} m",
                                  f"the {['initial', 'hitting', 'final'][k]} key pose already has {self.pairs.names[j]} at {d[k, j]:.4f} m "
                                  f"({self.collision_geometry} geometry)")
