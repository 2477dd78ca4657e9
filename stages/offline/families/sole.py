"""Eq. 11: both soles stay at their fixed poses r_L, r_R.

Exactly fixed soles over-determine the leg splines (12 equalities per grid time against 7
free coefficients per leg DoF), so the NLP holds each component of each sole's residual
(position, and rotation vector log(R R_target^T)) within a band at the grid times
(``offline.sole_band_m``, ``offline.sole_band_rad``; ``offline.band_schedule``: looser
bands first). The dense check measures the drift between the grid times: the norm of each
sole's position residual against ``offline.max_sole_drift_m`` and of its rotation vector
against ``offline.max_sole_drift_rad``. With ``offline.soles=false`` the family has no rows
and its drift is reported but does not fail the stage.
"""

from __future__ import annotations

import logging

import numpy as np
import torch

from swingopt.robots.rotations import rotation_log, skew
from swingopt.stages.offline.families.base import (
    DT,
    BuildContext,
    DenseSwing,
    Family,
    FamilyEval,
    chain_configuration,
    grid_eval,
    worst_margin,
)
from swingopt.stages.offline.messages import FamilyMargin

SIDES = ("left", "right")


class Sole(Family, name="sole", unit="m", quantity="sole drift"):
    """Band rows of Eq. 11: band - |residual| >= 0 per component and grid time (both signs as two rows).

    Attributes:
        sole_band_m, sole_band_rad: the band now [m, rad] (``offline.sole_band_*``, or one of the schedule).
        max_sole_drift_m, max_sole_drift_rad: allowed drift on the dense grid [m, rad].
    """


    @classmethod
    def build(cls, ctx: BuildContext) -> Sole:
        off = ctx.off
        return cls(ctx, off.sole_band_m, off.sole_band_rad / off.sole_band_m, off.max_sole_drift_m, off.max_sole_drift_rad, off.soles)

    def __init__(self, ctx: BuildContext, sole_band_m: float, rad_per_m: float, max_sole_drift_m: float,
                 max_sole_drift_rad: float, enforced: bool) -> None:
        super().__init__(ctx.problem, 0.0, in_nlp=enforced, hard=enforced)
        self.soles = ctx.soles
        self.frames = [ctx.soles[side].frame for side in SIDES]
        self.rad_per_m = rad_per_m
        self.max_sole_drift_m, self.max_sole_drift_rad = max_sole_drift_m, max_sole_drift_rad
        self.set_band(sole_band_m)

    def set_band(self, band_m: float) -> None:
        # the rotation band keeps the config's ratio sole_band_rad / sole_band_m (also for the configured band itself)
        self.sole_band_m, self.sole_band_rad = band_m, band_m * self.rad_per_m

    # ------------------------------------------------------------------ residuals
    def residual(self, q: torch.Tensor) -> torch.Tensor:
        """(T, 12): per side (left, right) the position residual [m] (3) and the rotation vector [rad] (3)."""
        poses = self.problem.km.link_poses(q, self.frames)
        res = []
        for side in SIDES:
            sp = self.soles[side]
            t = poses[sp.frame]
            res.append(t[:, :3, 3] - torch.as_tensor(sp.position, dtype=DT))
            res.append(rotation_log(t[:, :3, :3] @ torch.as_tensor(sp.rotation, dtype=DT).T))
        return torch.cat(res, 1)

    def residual_and_jacobian(self, z: torch.Tensor, grid: str | None) -> tuple[torch.Tensor, torch.Tensor]:
        """Residuals (T, 12) on a family's grid and their exact Jacobian (T, 12, n_x) in closed form.

        Position rows: d p / d q = J_v. Rotation rows: phi = log(R R_t^T) has
        d phi = J_l^{-1}(phi) omega, with the inverse left Jacobian of SO(3)
        J_l^{-1}(phi) = I - [phi]x / 2 + (1/th^2 - (1 + cos th) / (2 th sin th)) [phi]x^2.
        """
        km = self.problem.km
        q = self.problem.grid_state(z, grid)[0].detach()
        poses = km.link_poses(q, km.jacobian_frames(self.frames))
        vals, jq = [], []
        for side in SIDES:
            sp = self.soles[side]
            t = poses[sp.frame]
            jac = km.jacobian(q, sp.frame, poses=poses)  # (T, 6, K)
            phi = rotation_log(t[:, :3, :3] @ torch.as_tensor(sp.rotation, dtype=DT).T)
            th = phi.norm(dim=1)
            small = th < 1e-6
            ths = torch.where(small, torch.ones_like(th), th)
            coef = torch.where(small, torch.full_like(th, 1.0 / 12.0), 1 / ths**2 - (1 + torch.cos(ths)) / (2 * ths * torch.sin(ths)))
            k = skew(phi)
            jl_inv = torch.eye(3, dtype=DT) - 0.5 * k + coef[:, None, None] * (k @ k)
            vals += [t[:, :3, 3] - torch.as_tensor(sp.position, dtype=DT), phi]
            jq += [jac[:, :3], jl_inv @ jac[:, 3:]]
        return torch.cat(vals, 1), chain_configuration(self.problem, torch.cat(jq, 1), grid)  # (T, 12), (T, 12, n_x)

    # ------------------------------------------------------------------ NLP
    def _band(self) -> torch.Tensor:
        return torch.tensor(([self.sole_band_m] * 3 + [self.sole_band_rad] * 3) * 2, dtype=DT)

    def rows(self, x: np.ndarray) -> FamilyEval:
        z, _ = self.problem.unpack(x)
        with torch.no_grad():
            val, jac = self.residual_and_jacobian(z, self.name)
        band = self._band()
        axes = [f"{side} {kind} {a}" for side in SIDES for kind in ("pos", "rot") for a in "xyz"]
        return grid_eval(self, torch.cat([band - val, band + val], 1), torch.cat([-jac, jac], 1),
                         [f"{a} upper" for a in axes] + [f"{a} lower" for a in axes])

    def values(self, x: np.ndarray) -> np.ndarray:
        z, _ = self.problem.unpack(x)
        with torch.no_grad():
            r = self.residual(self.problem.grid_state(z, self.name)[0])
        band = self._band()
        return torch.cat([band - r, band + r], 1).reshape(-1).numpy()

    # ------------------------------------------------------------------ dense check
    def drifts(self, swing: DenseSwing) -> tuple[np.ndarray, np.ndarray]:
        """Position drift [m] and rotation drift [rad] of each sole, (T, 2) each (columns: left, right)."""
        r = self.residual(swing.q)
        pos = torch.stack([r[:, 6 * i : 6 * i + 3].norm(dim=1) for i in range(len(SIDES))], 1)
        rot = torch.stack([r[:, 6 * i + 3 : 6 * i + 6].norm(dim=1) for i in range(len(SIDES))], 1)
        return pos.numpy(), rot.numpy()

    def margins(self, swing: DenseSwing) -> list[FamilyMargin]:
        pos, rot = self.drifts(swing)
        t = swing.t.numpy()
        return [worst_margin(self, self.max_sole_drift_m - pos, list(SIDES), t, name="sole_position",
                             quantity=f"{self.max_sole_drift_m:g} m minus sole position drift"),
                worst_margin(self, self.max_sole_drift_rad - rot, list(SIDES), t, name="sole_rotation", unit="rad",
                             quantity=f"{self.max_sole_drift_rad:g} rad minus sole rotation drift")]

    def exchange_margin(self, swing: DenseSwing, trigger: float) -> np.ndarray | None:
        if not self.in_nlp:
            return None
        pos, rot = self.drifts(swing)
        m = np.minimum((trigger * self.max_sole_drift_m - pos) / self.max_sole_drift_m,
                       (trigger * self.max_sole_drift_rad - rot) / self.max_sole_drift_rad)
        return m.min(1)

    # ------------------------------------------------------------------ warm start
    def start(self, x: np.ndarray, log: logging.Logger) -> np.ndarray:
        """Restore the warm start onto the soles (:meth:`restore`) when Eq. 11 is on."""
        return self.restore(x) if self.in_nlp else x

    def leg_columns(self) -> np.ndarray:
        """Indices in x of the root and leg DoF coefficients."""
        p = self.problem
        dofs = [k for k, n in enumerate(p.km.dof_names) if k < 6 or n.startswith(("RLEG", "LLEG"))]
        return np.array(sorted(j * p.K + k for j in range(p.elim.n_free) for k in dofs))

    def restore(self, x, iterations: int = 8) -> np.ndarray:
        """Gauss-Newton on the sole residuals (shared grid) over the root and leg coefficients, keeping the
        equalities (theta(t_h) = theta_h): brings a warm start close to Eq. 11."""
        x = np.array(x, float)
        cols = self.leg_columns()
        for _ in range(iterations):
            z, _ = self.problem.unpack(x)
            with torch.no_grad():
                val, dval = self.residual_and_jacobian(z, None)
            r, jac = val.reshape(-1).numpy(), dval.reshape(-1, self.problem.n_x).numpy()
            hit = self.problem.equalities(x)
            a = np.vstack([jac[:, cols], 1e3 * hit.jac[:, cols]])
            b = -np.r_[r, 1e3 * hit.values]
            step, *_ = np.linalg.lstsq(a, b, rcond=None)
            x[cols] += step
            if np.max(np.abs(r)) < 1e-6:
                break
        return x

