"""Contact wrench cone (CWC) of flat soles on the floor, and the friction a ground wrench needs.

Eq. 11 of the paper fixes both soles, and Eq. 15 keeps the ZMP inside their support
polygon. Neither asks whether friction can hold the soles: the horizontal force and,
above all, the yaw moment of a fast swing can exceed what the floor gives (the paper's
robot slipped). With point contacts at the sole corners p_k, each inside a friction
pyramid, the total ground wrench w = (f, n) the floor can apply is the cone

    w = sum_k sum_e lambda_ke (g_e, (p_k - o) x g_e),   lambda >= 0,

g_e = (+-mu/sqrt 2, +-mu/sqrt 2, 1) being the edges of the square pyramid inscribed in the
friction cone of coefficient mu (Caron, Pham, Nakamura, "Stability of surface contacts for
humanoid robots", ICRA 2015). Both soles together: the cone of the union of their corners,
so a couple of opposite horizontal forces on the two feet counts towards the yaw moment.
Its face form ``A w_hat <= 0`` (w_hat = (f, n / L)) is computed once per stance with Qhull:
every generator has f_z = 1, so the cone's faces are the facets of the 5-D convex hull of
the generators' other coordinates.

:func:`required_friction` is the controller-independent certificate the validator reports:
the smallest mu at which a planned wrench lies in the cone (bisection on a small LP).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

from swingopt.robots.description import SoleSpec
from swingopt.robots.support import SolePose

SIDES = ("left", "right")
LENGTH_SCALE_M = 0.1
"""L: moments enter the face rows as n / L, so a face margin is in newtons [m]."""
SOFTNESS_N = 10.0
"""s of :meth:`ContactWrenchCone.smooth_margin` [N]."""


def _corners(soles: dict[str, SolePose], specs: dict[str, SoleSpec]) -> np.ndarray:
    """Sole corners (8, 3) in the world [m] (flat soles: z = the sole centre's height)."""
    pts = []
    for side in SIDES:
        xy = soles[side].corners_xy(specs[side])
        pts.append(np.c_[xy, np.full(len(xy), soles[side].position[2])])
    return np.concatenate(pts)


def _generators(corners: np.ndarray, origin: np.ndarray, mu: float) -> np.ndarray:
    """Generators (4 k, 6) of the cone: per corner the inscribed pyramid's edges (f, (p - o) x f)."""
    s = mu / np.sqrt(2.0)
    edges = np.array([[s, s, 1.0], [-s, s, 1.0], [-s, -s, 1.0], [s, -s, 1.0]])
    gens = []
    for p in corners:
        for e in edges:
            gens.append(np.r_[e, np.cross(p - origin, e)])
    return np.array(gens)


@dataclass(frozen=True)
class ContactWrenchCone:
    """Face form of the two soles' contact wrench cone.

    Attributes:
        faces: (n_faces, 6) unit rows a; a wrench (f [N], n about ``origin`` [N m]) is inside when
            a . (f, n / L) <= 0 for every row (L = :data:`LENGTH_SCALE_M`).
        origin: (3,) moment reference point [m]: midway between the sole centres.
        mu: friction coefficient of the pyramids' circumscribing cone.
    """

    faces: np.ndarray
    origin: np.ndarray
    mu: float

    @classmethod
    def of(cls, soles: dict[str, SolePose], specs: dict[str, SoleSpec], mu: float) -> ContactWrenchCone:
        """The cone of both soles' corners with friction coefficient ``mu`` (> 0)."""
        if not mu > 0:
            raise ValueError(f"friction coefficient {mu}: must be > 0")
        corners = _corners(soles, specs)
        origin = 0.5 * (soles["left"].position + soles["right"].position)
        gens = _generators(corners, origin, mu)
        scaled = np.c_[gens[:, :3], gens[:, 3:] / LENGTH_SCALE_M]
        pts = scaled[:, [0, 1, 3, 4, 5]]  # f_z = 1 for every generator
        hull = ConvexHull(pts)
        rows = []
        for eq in hull.equations:  # a . y + b <= 0 inside, y = (f_x, f_y, n_x, n_y, n_z) / f_z
            a, b = eq[:5], eq[5]
            row = np.array([a[0], a[1], b, a[2], a[3], a[4]])
            rows.append(row / np.linalg.norm(row))
        faces = np.unique(np.round(np.array(rows), 10), axis=0)
        return cls(faces=faces, origin=origin, mu=float(mu))

    def margins(self, f: torch.Tensor, n: torch.Tensor) -> torch.Tensor:
        """Margins (T, n_faces) [N] of ground wrenches: >= 0 inside the cone.

        Args:
            f: (T, 3) total ground force [N].
            n: (T, 3) total ground moment about the world origin [N m].
        """
        o = torch.as_tensor(self.origin, dtype=f.dtype)
        n_o = n - torch.linalg.cross(o.expand_as(f), f, dim=-1)
        w = torch.cat([f, n_o / LENGTH_SCALE_M], -1)
        return -(w @ torch.as_tensor(self.faces, dtype=f.dtype).T)

    def smooth_margin(self, f: torch.Tensor, n: torch.Tensor, softness_n: float = SOFTNESS_N) -> torch.Tensor:
        """A smooth lower bound (T,) [N] of the smallest face margin: -s log sum_i exp(-m_i / s).

        One row per time instead of one per face (about a hundred), and differentiable where
        the closest face changes. It lies below min_i m_i by at most s log(n_faces) (about
        46 N for s = 10 N and 102 faces; a few newtons where one face is closest), so a plan that keeps it >= 0 is inside the cone.

        Args:
            f: (T, 3) ground force [N]; n: (T, 3) moment about the world origin [N m].
            softness_n: s [N].
        """
        return -softness_n * torch.logsumexp(-self.margins(f, n) / softness_n, dim=-1)

    def contains(self, f: np.ndarray, n: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        """(T,) whether each wrench lies inside the cone (margins >= -tol [N])."""
        m = self.margins(torch.as_tensor(np.atleast_2d(f), dtype=torch.float64), torch.as_tensor(np.atleast_2d(n), dtype=torch.float64))
        return (m >= -tol).all(-1).numpy()


def friction_needed(f: np.ndarray, n: np.ndarray, soles: dict[str, SolePose], specs: dict[str, SoleSpec],
                    mus: np.ndarray | None = None) -> np.ndarray:
    """:func:`required_friction` on a grid of coefficients, vectorised over the samples (face form).

    The cones are nested (mu < mu' gives a smaller cone), so the answer for each sample is
    the first grid value whose cone holds its wrench; ``inf`` where none does.

    Args:
        f, n: (T, 3) ground force [N] and moment about the world origin [N m].
        mus: increasing coefficients to try (default 0.01 .. 3.0 in steps of 0.01).

    Returns:
        (T,) the least grid mu for each sample.
    """
    mus = np.round(np.arange(1, 301) * 0.01, 2) if mus is None else np.asarray(mus, float)
    ft, nt = torch.as_tensor(np.atleast_2d(f), dtype=torch.float64), torch.as_tensor(np.atleast_2d(n), dtype=torch.float64)
    out = np.full(len(ft), np.inf)
    todo = np.ones(len(ft), bool)
    for mu in mus:
        inside = ContactWrenchCone.of(soles, specs, float(mu)).margins(ft, nt).min(1).values.numpy() >= -1e-9
        hit = todo & inside
        out[hit] = mu
        todo &= ~hit
        if not todo.any():
            break
    return out


def _feasible(corners: np.ndarray, origin: np.ndarray, mu: float, w: np.ndarray) -> bool:
    """Whether w = (f, n about origin) is a non-negative combination of the cone's generators (LP)."""
    gens = _generators(corners, origin, mu)
    res = linprog(np.zeros(len(gens)), A_eq=gens.T, b_eq=w, bounds=(0, None), method="highs")
    return res.status == 0


def required_friction(f: np.ndarray, n: np.ndarray, soles: dict[str, SolePose], specs: dict[str, SoleSpec],
                      mu_max: float = 5.0, tol: float = 1e-3) -> np.ndarray:
    """Smallest friction coefficient at which each ground wrench can be applied by the soles.

    The certificate does not depend on any controller: a plan whose wrench needs mu above the
    floor's must slip or tip whatever tracks it. Wrenches outside the cone for every mu
    (f_z <= 0, or the ZMP outside the support polygon) give ``inf``.

    Args:
        f: (T, 3) ground force [N]; n: (T, 3) ground moment about the world origin [N m].
        soles, specs: the fixed sole poses and rectangles.
        mu_max: the largest mu tried (above it: ``inf``); tol: bisection tolerance on mu.

    Returns:
        (T,) the least mu (of the inscribed-pyramid model) for each sample.
    """
    corners = _corners(soles, specs)
    origin = 0.5 * (soles["left"].position + soles["right"].position)
    f, n = np.atleast_2d(f), np.atleast_2d(n)
    out = np.full(len(f), np.inf)
    for i in range(len(f)):
        w = np.r_[f[i], n[i] - np.cross(origin, f[i])]
        if f[i, 2] <= 0 or not _feasible(corners, origin, mu_max, w):
            continue
        lo, hi = 0.0, mu_max
        while hi - lo > tol:
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if _feasible(corners, origin, mid, w) else (mid, hi)
        out[i] = hi
    return out


@dataclass(frozen=True)
class WrenchDistribution:
    """Ground wrenches split between the soles by :func:`distribute_wrench`.

    Attributes:
        force: {side: (T, 3)} sole force [N].
        moment: {side: (T, 3)} sole moment about the sole centre [N m].
        residual: (T,) |G lambda - w| of the fit [N] (0 where the wrench is inside the cone).
    """

    force: dict[str, np.ndarray]
    moment: dict[str, np.ndarray]
    residual: np.ndarray


def distribute_wrench(f: np.ndarray, n: np.ndarray, soles: dict[str, SolePose], specs: dict[str, SoleSpec], mu: float,
                      fit_weight: float = 1e4) -> WrenchDistribution:
    """Split ground wrenches between the soles through corner forces inside friction pyramids (a QP per sample).

    The split of a double-support wrench is statically indeterminate; this one is the
    least-squares set of corner forces (cvxpy, Clarabel)::

        min_lambda  fit_weight |G lambda - w|^2 + |lambda|^2,   lambda >= 0,

    G the cone's generators (f, (p_k - o) x f) at ``mu``. It spreads the load over both soles, takes a yaw
    moment as a couple of opposite horizontal forces on the feet as well as by each sole's torsion, and
    keeps every corner force inside its pyramid, which the CoP split of
    :func:`swingopt.robots.contact.foot_wrenches` does not. Outside the cone the fit is the closest
    wrench the soles can apply (``residual`` > 0).

    Args:
        f: (T, 3) ground force [N]; n: (T, 3) moment about the world origin [N m].
        soles, specs: sole poses and rectangles; mu: friction coefficient of the pyramids.
        fit_weight: weight of the wrench fit against the force norm [1].
    """
    import cvxpy as cp  # heavy (~0.3 s): only the feed-forward split needs it, not the offline cone's users

    corners = _corners(soles, specs)
    origin = 0.5 * (soles["left"].position + soles["right"].position)
    gens = _generators(corners, origin, mu)  # (32, 6): 4 per corner, corners 0-3 left, 4-7 right
    scale = np.r_[np.ones(3), np.full(3, 1 / LENGTH_SCALE_M)]
    g = gens.T * scale[:, None]
    lam = cp.Variable(len(gens), nonneg=True)
    w = cp.Parameter(6)
    prob = cp.Problem(cp.Minimize(fit_weight * cp.sum_squares(g @ lam - w) + cp.sum_squares(lam)))
    f, n = np.atleast_2d(f), np.atleast_2d(n)
    n_o = n - np.cross(origin, f)
    lams = np.zeros((len(f), len(gens)))
    for i in range(len(f)):
        w.value = np.r_[f[i], n_o[i]] * scale
        prob.solve(solver=cp.CLARABEL)
        if lam.value is None:
            raise RuntimeError(f"wrench distribution QP failed at sample {i}: {prob.status}")
        lams[i] = np.maximum(lam.value, 0.0)
    force, moment = {}, {}
    per_side = len(gens) // 2
    for s_i, side in enumerate(SIDES):
        sl = slice(s_i * per_side, (s_i + 1) * per_side)
        fk = lams[:, sl, None] * gens[None, sl, :3]  # (T, 16, 3)
        arm = np.repeat(corners[s_i * 4:(s_i + 1) * 4], 4, axis=0) - soles[side].position  # (16, 3)
        force[side] = fk.sum(1)
        moment[side] = np.cross(arm[None], fk).sum(1)
    total = np.c_[force["left"] + force["right"],
                  sum(moment[s] + np.cross(soles[s].position - origin, force[s]) for s in SIDES)]
    residual = np.linalg.norm((total - np.c_[f, n_o]) * scale, axis=1)
    return WrenchDistribution(force, moment, residual)
