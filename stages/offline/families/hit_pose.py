"""Eq. 10 at t_h: theta(t_h) = theta_h, the hitting key pose, for all K DoF (the start and end
conditions of Eq. 10 are eliminated exactly: :mod:`swingopt.stages.offline.boundary`)."""

from __future__ import annotations

import numpy as np
import torch

from swingopt.stages.offline.families.base import DT, EQUALITY, BuildContext, DenseSwing, Family, FamilyEval, worst_margin
from swingopt.stages.offline.messages import FamilyMargin

HIT_POSE_TOL = 1e-6
"""Allowed |theta(t_h) - theta_h| [rad, m]."""


class HitPose(Family, name="hit_pose", kind=EQUALITY, unit="rad or m", quantity="-|theta(t_h) - theta_h|"):
    """theta(t_h) - theta_h = 0 (K rows; their Jacobian includes d/dt_h = theta'(t_h))."""


    @classmethod
    def build(cls, ctx: BuildContext) -> HitPose:
        return cls(ctx.problem, HIT_POSE_TOL)

    def residual(self, q_hit: torch.Tensor) -> torch.Tensor:
        """theta(t_h) - theta_h (K,) of theta(t_h) (K,)."""
        return q_hit - torch.as_tensor(self.problem.key_poses[1], dtype=DT)

    def rows(self, x: np.ndarray) -> FamilyEval:
        p = self.problem
        z, t_h = p.unpack(x)
        ctrl = p.elim.control_points(z)
        t = t_h.reshape(1)
        b0 = p.spline.basis(t, 0)[0]
        val = self.residual(b0 @ ctrl).numpy()
        jac = np.zeros((p.K, p.n_x))
        bn = (b0 @ p.elim.null).numpy()  # (m-6,)
        for k in range(p.K):
            jac[k, k : p.nz : p.K] = bn
        jac[:, -1] = (p.spline.basis(t, 1)[0] @ ctrl).numpy()
        return FamilyEval(self.name, val, jac, np.full(p.K, float(t_h)), list(p.km.dof_names))

    def values(self, x: np.ndarray) -> np.ndarray:
        return self.rows(x).values

    def margins(self, swing: DenseSwing) -> list[FamilyMargin]:
        err = -np.abs(self.residual(swing.q_hit).numpy())[None, :]
        return [worst_margin(self, err, list(self.problem.km.dof_names), np.array([swing.hit_time_s]))]
