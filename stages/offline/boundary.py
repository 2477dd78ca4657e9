"""Eq. 10's start and end conditions, eliminated: P = P_part + N Z.

theta(0) = theta_0, theta'(0) = theta''(0) = 0, theta(t_f) = theta_f and
theta'(t_f) = theta''(t_f) = 0 are six linear conditions C p = d on each DoF's
control points p (m,). Every P that meets them is ``P_part + N @ Z`` with N (m, m-6)
an orthonormal basis of null(C) and Z (m-6, K) free, so the optimiser works on Z
and these 6 K equalities hold exactly, at every iterate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from swingopt.robots.bspline import UniformBSpline


@dataclass(frozen=True)
class BoundaryElimination:
    """Null-space parameterisation of the boundary conditions.

    Attributes:
        particular: (m, K) control points meeting the conditions (minimum norm).
        null: (m, m - 6) orthonormal basis of the conditions' null space.
    """

    particular: torch.Tensor
    null: torch.Tensor

    @property
    def n_free(self) -> int:
        """Free coefficients per DoF."""
        return self.null.shape[1]

    def control_points(self, z: torch.Tensor) -> torch.Tensor:
        """P (m, K) from Z (m - 6, K)."""
        return self.particular + self.null @ z

    def coordinates(self, p: torch.Tensor) -> torch.Tensor:
        """Z (m - 6, K) of control points P (m, K) that meet the conditions (least squares)."""
        return self.null.T @ (p - self.particular)


def eliminate_boundary(spline: UniformBSpline, start: np.ndarray, end: np.ndarray) -> BoundaryElimination:
    """Build the elimination for start pose ``start`` (K,) and end pose ``end`` (K,), at rest at both ends."""
    t = torch.tensor([0.0, spline.duration], dtype=torch.float64)
    rows = torch.cat([spline.basis(t[:1], 0), spline.basis(t[:1], 1), spline.basis(t[:1], 2),
                      spline.basis(t[1:], 0), spline.basis(t[1:], 1), spline.basis(t[1:], 2)])  # (6, m)
    k = len(start)
    rhs = torch.zeros(6, k, dtype=torch.float64)
    rhs[0] = torch.as_tensor(start, dtype=torch.float64)
    rhs[3] = torch.as_tensor(end, dtype=torch.float64)
    particular = torch.linalg.pinv(rows) @ rhs
    _, s, vh = torch.linalg.svd(rows)
    null = vh[6:].T.contiguous()
    return BoundaryElimination(particular, null)
