"""Eq. 12: joint position and velocity limits, linear rows on the control and difference points.

By the convex hull property (Eq. 5) a B-spline stays between its smallest and largest
control point, and its derivative is a B-spline of the difference points (Eq. 8:
q_i = (p_{i+1} - p_i) / h). Limits on those points hold for all t, so each family is a
constant set of rows ``A x + b >= 0`` (a lower and an upper row per point). The dense
check measures the limits on the sampled swing itself.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from swingopt.stages.offline.families.base import LINEAR, BuildContext, DenseSwing, Family, FamilyEval, worst_margin
from swingopt.stages.offline.messages import FamilyMargin

JOINT_LIMIT_TOL = 1e-6
"""Dense-grid tolerance of both limit families [rad, rad/s]."""

ROOT_SPEED_WITHOUT_SOLES = (0.5, 1.0)
"""Bounds on the root's control-point velocities [m/s, rad/s] when Eq. 11 is switched off (``offline.soles=false``)."""


class _LinearFamily(Family, kind=LINEAR):
    """Rows ``A x + b >= 0``: a lower and an upper row for each point of the DoFs' coefficient matrices."""


    def __init__(self, ctx: BuildContext, bounds: list[tuple[int, float, float]], matrix: np.ndarray,
                 particular: Callable[[int], np.ndarray]) -> None:
        """``bounds``: (DoF index k, lower, upper) per DoF; ``matrix`` (r, m-6) maps a DoF's free coefficients to its
        points, ``particular(k)`` (r,) are DoF k's points of the particular solution."""
        super().__init__(ctx.problem, JOINT_LIMIT_TOL)
        p = ctx.problem
        rows, offs, labels = [], [], []
        for k, lo, hi in bounds:
            name, part = p.km.dof_names[k], particular(k)
            for i in range(matrix.shape[0]):
                row = np.zeros(p.n_x)
                row[k : p.nz : p.K] = matrix[i]
                rows += [row, -row]
                offs += [part[i] - lo, hi - part[i]]
                labels += [f"{name}[{i}] lower", f"{name}[{i}] upper"]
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
        part = ctx.problem.elim.particular.numpy()
        return cls(ctx, bounds, ctx.problem.elim.null.numpy(), lambda k: part[:, k])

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
        d1, part = p.spline.difference_matrix(1).numpy(), p.elim.particular.numpy()
        fam = cls(ctx, bounds, d1 @ p.elim.null.numpy(), lambda k: d1 @ part[:, k])
        fam.fraction = float(ctx.off.velocity_limit_fraction)
        return fam

    def margins(self, swing: DenseSwing) -> list[FamilyMargin]:
        vel = self.fraction * self.problem.km.limits.velocity
        return [worst_margin(self, vel - np.abs(swing.qd[:, 6:].numpy()), self.problem.km.joint_names, swing.t.numpy())]
