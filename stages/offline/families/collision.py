"""Eq. 13: every collision pair at least epsilon_c apart (``offline.collision_margin_m``).

The pairs are robot.yaml's ``collision_pairs`` plus ``offline.extra_collision_pairs``; the distance
is ``offline.collision_geometry``'s: the URDF boxes PyBullet collides (soft minimum over a link
pair's boxes, ``offline.collision_softness_m``) or one capsule per link. The NLP, the exchange
trigger and the dense check all use distance - epsilon_c.

With ``offline.collision_scope=all`` (the default) the listed pairs are a seed: every other pair
that the validation collides (:func:`~swingopt.robots.link_pairs.candidate_pairs`, less those whose
boxes touch in a key pose, which the validation leaves out too) waits in a :class:`PairPool`. The dense
check covers the pool as well (a capsule bound skips the PyBullet queries of pairs that cannot be
within their margin), so the stage's proof holds for every pair PyBullet collides; a pooled pair found
within its margin joins the family in the exchange (:meth:`Collision.discover`). A pooled pair's
margin is epsilon_c, or its smallest distance in the three key poses where that is less (the key
poses are fixed by Eq. 10: a larger margin would be infeasible there).
"""

from __future__ import annotations

import logging

import numpy as np
import torch

from swingopt.pipeline.errors import ConfigError, InfeasibleError
from swingopt.robots.box_bound import BoxDistanceBound
from swingopt.robots.box_distance import BoxPairDistances
from swingopt.robots.collision import PairDistances
from swingopt.robots.link_pairs import candidate_pairs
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


def pair_distances(sm: SwingModel, off, pairs: list[tuple[str, str]] | None = None) -> PairDistances | BoxPairDistances:
    """The distance function of ``offline.collision_geometry`` over ``pairs`` (default :func:`collision_pairs`):
    q (T, K) -> (T, n_pairs) [m]."""
    names = collision_pairs(sm, off) if pairs is None else pairs
    if off.collision_geometry == "boxes":
        return BoxPairDistances(sm.kinematics, sm.urdf, names, softness_m=off.collision_softness_m)
    return PairDistances(sm.kinematics, sm.urdf, names)


class PairPool:
    """The pairs PyBullet collides that Eq. 13 does not hold yet (``offline.collision_scope=all``).

    Args:
        sm: the swing model.
        off: the ``offline`` config group (margin, softness).
        key_poses: (3, K) theta_0, theta_h, theta_f.
        held: the pairs already in the family.

    Attributes:
        pairs: the pooled pairs; margins_m: (P,) each pair's margin [m] (module docstring).
        touching: the candidate pairs left out because their boxes touch in a key pose.
    """

    def __init__(self, sm: SwingModel, off, key_poses: np.ndarray, held: list[tuple[str, str]]) -> None:
        known = {frozenset(p) for p in held}
        pool = [p for p in candidate_pairs(sm) if frozenset(p) not in known]
        exact = BoxPairDistances(sm.kinematics, sm.urdf, pool, softness_m=off.collision_softness_m)
        key = exact(torch.as_tensor(key_poses, dtype=torch.float64)).numpy().min(0) if pool else np.zeros(0)
        exact.close()
        keep = key > 0
        self.touching = [p for p, k in zip(pool, keep) if not k]
        self.pairs = [p for p, k in zip(pool, keep) if k]
        self.margins_m = np.minimum(off.collision_margin_m, key[keep])
        self._sm, self._softness = sm, off.collision_softness_m
        self._reach_m = off.collision_screen_m or 0.0
        self._seen: tuple[DenseSwing, float, np.ndarray] | None = None
        self._build()

    def _build(self) -> None:
        sm = self._sm
        cap = float(self.margins_m.max()) + self._reach_m + COLLISION_TOL_M if len(self.pairs) else 1.0
        self._exact = BoxPairDistances(sm.kinematics, sm.urdf, self.pairs, query_distance_m=cap, softness_m=self._softness)
        self._bound = BoxDistanceBound(sm.kinematics, sm.urdf, self.pairs, softness_m=self._softness)
        self._seen = None

    @property
    def names(self) -> list[str]:
        return [f"{a}-{b}" for a, b in self.pairs]

    def clearance(self, swing: DenseSwing, within_m: float = COLLISION_TOL_M) -> np.ndarray:
        """(T, P) distance - margin [m] on the dense grid: exact where the capsule bound's clearance is below
        ``within_m`` (at most ``offline.collision_screen_m`` + :data:`COLLISION_TOL_M`: PyBullet's query distance),
        the bound's clearance (a lower bound, at least ``within_m``) elsewhere."""
        within_m = min(within_m, self._reach_m + COLLISION_TOL_M)
        if self._seen is not None and self._seen[0] is swing and within_m <= self._seen[1]:
            return self._seen[2]  # exact wherever the bound is below the larger reach asked before
        if not self.pairs:
            return np.zeros((len(swing.t), 0))
        bound = self._bound(swing.q).numpy() - self.margins_m
        needed = bound < within_m
        out = bound.copy()
        if needed.any():
            out[needed] = (self._exact(swing.q, needed).numpy() - self.margins_m)[needed]
        self._seen = (swing, within_m, out)
        return out

    def take(self, names: list[str]) -> tuple[list[tuple[str, str]], np.ndarray]:
        """Remove the pairs ``names`` from the pool; returns them and their margins [m]."""
        wanted = set(names)
        picked = [i for i, n in enumerate(self.names) if n in wanted]
        pairs, margins = [self.pairs[i] for i in picked], self.margins_m[picked]
        rest = [i for i, n in enumerate(self.names) if n not in wanted]
        self.pairs, self.margins_m = [self.pairs[i] for i in rest], self.margins_m[rest]
        self._exact.close()
        self._build()
        return pairs, margins


class Collision(Family, name="collision", unit="m", quantity="pair distance (boxes or capsules) minus epsilon_c"):
    """Rows d_ij(theta(t)) - epsilon_c >= 0 per pair and grid time, with the distance's closed-form Jacobian.

    Attributes:
        pairs: the distance function of the pairs in the NLP.
        margins_m: (n_pairs,) each pair's epsilon_c [m] (a joined pool pair may have less: module docstring).
        pool: the pairs waiting outside the NLP (``offline.collision_scope=all``), or None.

    With ``offline.collision_screen_start: false`` its rows are screened (``offline.collision_screen_m``) in the
    exchange re-solves from a converged point only: a solve from the start swing moves the arms by decimetres past
    rows screened out at its start (measured on paper_cwc: screened from the start, the main solve put the left
    forearm 8.7 cm into the racket arm, and the rounds after the restart from the start swing went through the
    screened pairs between their grid times, two of them at their 300 iterations: 355 s in all; unscreened there,
    210 s, no restart, 4 rounds). On the paper preset the unscreened start solve ran into its 300 iterations
    instead: there the screen stays (docs/offline.md, "Row screening").
    """

    @classmethod
    def build(cls, ctx: BuildContext) -> Collision | None:
        off = ctx.off
        if not off.collision:
            return None
        pairs = pair_distances(ctx.model, off)
        pool = PairPool(ctx.model, off, ctx.problem.key_poses, list(pairs.pairs)) if off.collision_scope == "all" else None
        return cls(ctx, pairs, off.collision_margin_m, off.collision_geometry, pool)

    def __init__(self, ctx: BuildContext, pairs: PairDistances | BoxPairDistances, collision_margin_m: float,
                 collision_geometry: str, pool: PairPool | None = None) -> None:
        super().__init__(ctx.problem, COLLISION_TOL_M)
        self.pairs, self.collision_margin_m, self.collision_geometry = pairs, collision_margin_m, collision_geometry
        self.margins_m = np.full(len(pairs.names), collision_margin_m)
        self.sources = ["listed"] * len(pairs.names)
        self.pool, self._off, self._model = pool, ctx.off, ctx.model
        self.screen = ctx.off.collision_screen_m
        self.screen_from_start = bool(ctx.off.collision_screen_start)
        self._pair_dofs: list[np.ndarray] | None = None
        self._held_bound: BoxDistanceBound | None = None
        self._held_seen: tuple[DenseSwing, tuple, np.ndarray] | None = None

    def clearance(self, distances: torch.Tensor) -> torch.Tensor:
        """The family's formula: distance - epsilon_c (per pair: :attr:`margins_m`)."""
        return distances - torch.as_tensor(self.margins_m, dtype=distances.dtype)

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

    def _held_dense(self, swing: DenseSwing) -> np.ndarray:
        """(T, n_pairs) clearance [m] of the NLP's pairs on the dense grid.

        With box geometry the capsule bound (:class:`~swingopt.robots.box_bound.BoxDistanceBound`) picks the PyBullet
        queries: exact wherever the bound's clearance is below ``offline.collision_screen_m`` + the tolerance, and then
        wherever it is below the smallest exact clearance found (so the worst entry is always exact); elsewhere the
        bound's clearance, a lower bound that is larger than both. Every decision on these values (the exchange
        trigger, the tolerance, the worst margin and where it is) is therefore the same as on the exact distances.
        Cached per swing and pair set (the exchange round's check and the final verification share a swing)."""
        key = tuple(self.pairs.names)
        if self._held_seen is not None and self._held_seen[0] is swing and self._held_seen[1] == key:
            return self._held_seen[2]
        if not isinstance(self.pairs, BoxPairDistances) or not self.pairs.names:
            held = self.clearance(self.pairs(swing.q)).numpy()
        else:
            if self._held_bound is None or self._held_bound.pairs != list(self.pairs.pairs):
                self._held_bound = BoxDistanceBound(self._model.kinematics, self._model.urdf, list(self.pairs.pairs),
                                                    softness_m=self._off.collision_softness_m)
            held = self._held_bound(swing.q).numpy() - self.margins_m
            near = held < (self.screen or 0.0) + COLLISION_TOL_M
            if near.any():
                held[near] = self.clearance(self.pairs(swing.q, near)).numpy()[near]
            worst = float(held[near].min()) if near.any() else np.inf
            rest = ~near & (held < worst)  # bounded entries that may lie below the worst exact one: none is left after these
            if rest.any():
                held[rest] = self.clearance(self.pairs(swing.q, rest)).numpy()[rest]
        self._held_seen = (swing, key, held)
        return held

    def _dense(self, swing: DenseSwing) -> tuple[np.ndarray, list[str]]:
        """(T, n_pairs + n_pooled) clearance [m] on the dense grid, and the pair labels: the NLP's pairs, then the pool's."""
        held = self._held_dense(swing)
        if self.pool is None:
            return held, list(self.pairs.names)
        # exact wherever a pooled pair may be worse than the tolerance or than the NLP's worst pair: the reported worst
        # margin and its pair are then exact too, not a bound
        within = max(COLLISION_TOL_M, float(held.min()) if held.size else COLLISION_TOL_M)
        return np.concatenate([held, self.pool.clearance(swing, within)], 1), list(self.pairs.names) + self.pool.names

    def margins(self, swing: DenseSwing) -> list[FamilyMargin]:
        """The worst clearance over the NLP's pairs and the pool's (the proof covers every pair PyBullet collides)."""
        values, labels = self._dense(swing)
        return [worst_margin(self, values, labels, swing.t.numpy())]

    def exchange_margin(self, swing: DenseSwing, trigger: float) -> np.ndarray:
        return self._dense(swing)[0].min(1) + trigger * self.tolerance

    def start(self, x: np.ndarray, log: logging.Logger) -> np.ndarray:
        """Pool pairs that the start swing brings within ``offline.collision_screen_m`` of their margin (on the dense
        grid) join before the first solve: a warm start (a solved neighbour) says which pairs the solve will move
        near, and a pair joined only after a solve went through it can leave the re-solve far from any optimum."""
        if self.pool is not None and self.pool.pairs:
            reach = self.screen or 0.0
            swing = self.problem.dense_swing(x, self._off.verify_rate_hz)
            worst = self.pool.clearance(swing, reach).min(0)
            joined = self._join(worst < reach, worst, "start")
            if joined:
                log.info("offline: collision: %d pairs beyond the listed ones within %.0f cm of their margin at the start join "
                         "Eq. 13: %s", len(joined), 100 * reach, ", ".join(joined))
        return x

    def discover(self, swing: DenseSwing, trigger: float) -> list[str]:
        """Pool pairs whose dense clearance uses more than ``trigger`` x the tolerance join the NLP; returns their labels."""
        if self.pool is None or not self.pool.pairs:
            return []
        worst = self.pool.clearance(swing).min(0)
        found = worst < -trigger * self.tolerance
        self.crossed = bool(np.any((worst + self.pool.margins_m)[found] < 0.0))  # a joining pair's links overlap
        return self._join(found, worst, "exchange")

    def joined(self) -> list[tuple[str, str]]:
        """(pair label, source) of the pairs the pool added (the state a fresh problem needs: :meth:`rejoin`)."""
        return [(n, src) for n, src in zip(self.pairs.names, self.sources) if src != "listed"]

    def rejoin(self, joined: list[tuple[str, str]]) -> None:
        """Add the pool pairs ``joined`` (:meth:`joined` of another problem of the same swing) to this family."""
        for source in dict.fromkeys(src for _, src in joined):
            names = {n for n, src in joined if src == source}
            if self.pool is not None:
                self._join(np.array([n in names for n in self.pool.names]), None, source)

    def _join(self, found: np.ndarray, worst: np.ndarray | None, source: str) -> list[str]:
        """Move the pool pairs with ``found`` (n_pool,) bool into the NLP (``source``: start or exchange); returns their
        labels with their margins and, where given, ``worst`` (n_pool,) clearances [m]."""
        if self.pool is None or not found.any():
            return []
        clearance = {} if worst is None else dict(zip(self.pool.names, worst))
        joined, margins = self.pool.take([n for n, f in zip(self.pool.names, found) if f])
        names = list(self.pairs.pairs) + joined
        if isinstance(self.pairs, BoxPairDistances):
            self.pairs.close()
        self.pairs = pair_distances(self._model, self._off, names)
        self.margins_m = np.concatenate([self.margins_m, margins])
        self.sources += [source] * len(joined)
        self._pair_dofs = None
        shown = {n: f", clearance {c * 100:+.1f} cm" for n, c in clearance.items()}
        return [f"{a}-{b} (margin {m * 100:.1f} cm{shown.get(f'{a}-{b}', '')})" for (a, b), m in zip(joined, margins)]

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
        k, j = np.unravel_index(int(np.argmin(d - self.margins_m)), d.shape)
        if d[k, j] < self.margins_m[j]:
            raise InfeasibleError("collision", "offline.collision_margin_m", self.collision_margin_m, f"<= {d[k, j]:.4f} m",
                                  f"the {['initial', 'hitting', 'final'][k]} key pose already has {self.pairs.names[j]} at {d[k, j]:.4f} m "
                                  f"({self.collision_geometry} geometry)")
