"""Eq. 12: joint position and velocity limits, linear rows on the control and difference points.

By the convex hull property (Eq. 5) a B-spline stays between its smallest and largest
control point, and its derivative is a B-spline of the difference points (Eq. 8:
q_i = (p_{i+1} - p_i) / h). Limits on those points hold for all t, so each family is a
constant set of rows ``A x + b >= 0`` (a lower and an upper row per point). The dense
check measures the limits on the sampled swing itself.

``offline.hull`` picks the points (both are sufficient conditions that hold for all t):

* ``control_points``: the control / difference points themselves (Eq. 12 as the paper writes it);
* ``bernstein``: the Bernstein coefficients of every piece of the curve and of its derivative,
  each knot interval split into ``offline.hull_subdivisions`` parts
  (:func:`~swingopt.robots.spline_hull.bernstein_rows`). They are convex combinations of the
  control points, so they admit every swing the control points admit and more: on the
  unclamped basis the end control points lie far outside the range the curve visits near
  t = 0 and t_f (issue 10). Coefficients that Eq. 10's ends fix (theta(0), theta'(0), ...) are
  constants, not rows.
"""

from __future__ import annotations

import numpy as np

from swingopt.robots.bspline import UniformBSpline
from swingopt.robots.spline_hull import bernstein_rows
from swingopt.stages.offline.families.base import LINEAR, BuildContext, DenseSwing, Family, FamilyEval, worst_margin
from swingopt.stages.offline.messages import FamilyMargin

JOINT_LIMIT_TOL = 1e-6
"""Dense-grid tolerance of both limit families [rad, rad/s]."""

ROOT_SPEED_WITHOUT_SOLES = (0.5, 1.0)
"""Bounds on the root's control-point velocities [m/s, rad/s] when Eq. 11 is switched off (``offline.soles=false``)."""


HULLS = ("control_points", "bernstein")
"""Values of ``offline.hull``."""


def hull_points(spline: UniformBSpline, hull: str, subdivisions: int, derivative: int) -> tuple[np.ndarray, list[str]]:
    """(R, m) the points of ``offline.hull`` bounded by Eq. 12 (rows on one DoF's control points) and their labels.

    Args:
        spline: the swing's B-spline.
        hull: one of :data:`HULLS`.
        subdivisions: pieces per knot interval (``bernstein``).
        derivative: 0 (positions) or 1 (velocities).
    """
    if hull == "control_points":
        mat = spline.difference_matrix(derivative).numpy()
        return mat, [f"[{i}]" for i in range(mat.shape[0])]
    rows = bernstein_rows(spline, derivative, subdivisions)
    return rows.matrix, [f"[s{s} t={t:.3f}]" for s, t in zip(rows.interval, rows.times)]


class _LinearFamily(Family, kind=LINEAR):
    """Rows ``A x + b >= 0``: a lower and an upper row for each point of the DoFs' coefficient matrices."""


    def __init__(self, ctx: BuildContext, bounds: list[tuple[int, float, float]], points: np.ndarray, tags: list[str]) -> None:
        """``bounds``: (DoF index k, lower, upper) per DoF; ``points`` (r, m) maps a DoF's control points to the points
        bounded (:func:`hull_points`), ``tags`` (r,) their labels. Points that Eq. 10's ends fix are checked, not rows.

        Raises:
            ValueError: a point that Eq. 10 fixes lies outside its limits (a key pose outside them).
        """
        super().__init__(ctx.problem, JOINT_LIMIT_TOL)
        p = ctx.problem
        particular = p.elim.particular.numpy()
        # (r, m-6), (r, K); the particular points one column at a time (matrix-vector, as the paper presets' rows
        # were always built: a matrix-matrix product rounds differently in the last bit and IPOPT then takes another path)
        matrix = points @ p.elim.null.numpy()
        part = np.stack([points @ particular[:, k] for k in range(particular.shape[1])], axis=1)
        free = np.abs(matrix).max(1) > 1e-9 * np.maximum(np.abs(points).max(1), 1.0)
        rows, offs, labels = [], [], []
        for k, lo, hi in bounds:
            name = p.km.dof_names[k]
            fixed = part[~free, k]
            if np.any(fixed < lo - JOINT_LIMIT_TOL) or np.any(fixed > hi + JOINT_LIMIT_TOL):
                raise ValueError(f"{name}: a point fixed by Eq. 10's ends lies outside [{lo}, {hi}]")
            for i in np.flatnonzero(free):
                row = np.zeros(p.n_x)
                row[k : p.nz : p.K] = matrix[i]
                rows += [row, -row]
                offs += [part[i, k] - lo, hi - part[i, k]]
                labels += [f"{name}{tags[i]} lower", f"{name}{tags[i]} upper"]
        self.a, self.b, self.labels = np.array(rows), np.array(offs), labels

    def rows(self, x: np.ndarray) -> FamilyEval:
        return FamilyEval(self.name, self.values(x), self.a, np.full(len(self.b), np.nan), list(self.labels), linear=True)

    def values(self, x: np.ndarray) -> np.ndarray:
        return self.a @ np.asarray(x, float) + self.b


class JointPosition(_LinearFamily, name="joint_position", unit="rad", quantity="distance to the nearest position limit"):
    """lower <= p_{j,i} <= upper on every joint's control points (Eq. 12)."""


    @classmethod
    def build(cls, ctx: BuildContext) -> JointPosition:
        lim = ctx.problem.km.limits
        bounds = [(6 + j, lim.lower[j], lim.upper[j]) for j in range(ctx.problem.km.n_joints)]
        return cls(ctx, bounds, *hull_points(ctx.problem.spline, ctx.off.hull, ctx.off.hull_subdivisions, 0))

    def margins(self, swing: DenseSwing) -> list[FamilyMargin]:
        lim, qj = self.problem.km.limits, swing.q[:, 6:].numpy()
        return [worst_margin(self, np.minimum(qj - lim.lower, lim.upper - qj), self.problem.km.joint_names, swing.t.numpy())]


class JointVelocity(_LinearFamily, name="joint_velocity", unit="rad/s", quantity="planned velocity limit minus |velocity|"):
    """|q_{j,i}| <= f x velocity limit on every joint's difference points (Eq. 12; f = ``offline.velocity_limit_fraction``,
    1 in the paper: a margin below 1 leaves room for model error and delay); without Eq. 11
    (``offline.soles=false``) also the root's, bounded by :data:`ROOT_SPEED_WITHOUT_SOLES`."""

    fraction: float = 1.0
    """f of the rows (set by :meth:`build` from the config); the dense check holds the plan to it too."""


    @classmethod
    def build(cls, ctx: BuildContext) -> JointVelocity:
        p = ctx.problem
        v = ctx.off.velocity_limit_fraction * p.km.limits.velocity
        bounds = [(6 + j, -v[j], v[j]) for j in range(p.km.n_joints)]
        if not ctx.off.soles:  # nothing ties the (unactuated) root to the ground: bound its velocity instead
            bounds += [(k, -ROOT_SPEED_WITHOUT_SOLES[k // 3], ROOT_SPEED_WITHOUT_SOLES[k // 3]) for k in range(6)]
        fam = cls(ctx, bounds, *hull_points(p.spline, ctx.off.hull, ctx.off.hull_subdivisions, 1))
        fam.fraction = float(ctx.off.velocity_limit_fraction)
        return fam

    def margins(self, swing: DenseSwing) -> list[FamilyMargin]:
        vel = self.fraction * self.problem.km.limits.velocity
        return [worst_margin(self, vel - np.abs(swing.qd[:, 6:].numpy()), self.problem.km.joint_names, swing.t.numpy())]
