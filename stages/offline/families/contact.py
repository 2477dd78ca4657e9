"""Families beyond the paper, from the contact wrench the swing needs (robots/contact.py, robots/wrench_cone.py).

* ``torque``: fraction x peak torque - |tau_j| for every joint, tau from the backward
  Newton-Euler pass with the contact wrench split between the soles (``offline.torque_limit_fraction``);
* ``friction``: mu f_z - |f_xy| for each sole (``offline.friction_mu``);
* ``yaw_moment``: mu f_z rho - |n_z| for each sole, rho the sole's mean torsion radius (``offline.yaw_moment``);
* ``contact_wrench``: the total ground wrench inside both soles' contact wrench cone, one row per
  time: the soft minimum of the faces' margins over the robot's weight
  (:meth:`~swingopt.robots.wrench_cone.ContactWrenchCone.smooth_margin`; ``offline.contact_wrench_mu``);
  it needs no split between the soles and counts the yaw couple of the two feet.

Each is a :class:`MarginFamily`: one margin function ``(q, q', q'') -> (T, r)`` (>= 0 holds) is the
NLP rows, the exchange trigger and the dense check.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import numpy as np
import torch

from swingopt.robots import contact
from swingopt.robots.dynamics import STANDARD_GRAVITY
from swingopt.robots.wrench_cone import ContactWrenchCone
from swingopt.stages.offline.families.base import (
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

SIDES = ("left", "right")


class MarginFamily(Family):
    """Rows ``margin(q, q', q'')`` (T, r) >= 0 at every grid time, restricted to the active rows.

    Attributes:
        margin: the margin function ``(q, q', q'') -> (T, r)``.
        labels: (r,) what each row constrains.
        active_rows: the rows in the NLP (None: all); the exchange loop adds the rows the dense check finds violated.
    """

    def __init__(self, ctx: BuildContext, tolerance: float, margin: Callable, labels: list[str]) -> None:
        super().__init__(ctx.problem, tolerance)
        self.margin, self.labels = margin, list(labels)
        self.active_rows: np.ndarray | None = None

    @property
    def active(self) -> bool:
        return self.active_rows is None or len(self.active_rows) > 0

    def active_margin(self) -> tuple[Callable, list[str]]:
        """The margin function and labels restricted to :attr:`active_rows`."""
        rows = self.active_rows
        if rows is None:
            return self.margin, list(self.labels)
        idx = torch.as_tensor(np.asarray(rows, int))
        return (lambda q, qd, qdd: self.margin(q, qd, qdd)[:, idx]), [self.labels[i] for i in rows]

    def rows(self, x: np.ndarray) -> FamilyEval:
        return self._rows(x, None)

    def needed_rows(self, x: np.ndarray, needed: np.ndarray) -> FamilyEval:
        """Only the grid times with a needed row run the dynamics (and its backward pass)."""
        return self._rows(x, needed_times(needed, len(self.active_margin()[1])))

    def _rows(self, x: np.ndarray, times: np.ndarray | None) -> FamilyEval:
        fn, labels = self.active_margin()
        val, jac = per_sample_jacobian(self.problem, fn, self.problem.unpack(x)[0], (0, 1, 2), self.name, times)
        return grid_eval(self, val, jac, labels)

    def values(self, x: np.ndarray) -> np.ndarray:
        fn, _ = self.active_margin()
        with torch.no_grad():
            return fn(*self.problem.grid_state(self.problem.unpack(x)[0], self.name)).reshape(-1).numpy()

    def margins(self, swing: DenseSwing) -> list[FamilyMargin]:
        return [worst_margin(self, self.margin(swing.q, swing.qd, swing.qdd).numpy(), self.labels, swing.t.numpy())]

    def exchange_margin(self, swing: DenseSwing, trigger: float) -> np.ndarray:
        fn, _ = self.active_margin()
        return fn(swing.q, swing.qd, swing.qdd).numpy().min(1) + trigger * self.tolerance

    def missing_rows(self, swing: DenseSwing, trigger: float) -> list[int]:
        if self.active_rows is None:
            return []
        worst = self.margin(swing.q, swing.qd, swing.qdd).numpy().min(0)  # (r,)
        active = set(self.active_rows.tolist())
        return [int(i) for i in np.flatnonzero(worst < -trigger * self.tolerance) if i not in active]

    def add_rows(self, rows: list[int]) -> list[str]:
        assert self.active_rows is not None, "all rows are in the NLP already"
        self.active_rows = np.array(sorted(set(self.active_rows.tolist()) | set(rows)), int)
        return [self.labels[i] for i in rows]


class Torque(MarginFamily, name="torque", unit="N m", quantity="torque limit minus |joint torque|"):
    """|tau_j| <= fraction x peak torque (``offline.torque_limit_fraction``); rows start with the joints
    loaded at the warm start (``offline.torque_screen``)."""

    @classmethod
    def build(cls, ctx: BuildContext) -> Torque | None:
        off = ctx.off
        if off.torque_limit_fraction is None:
            return None
        effort = torch.as_tensor(ctx.model.kinematics.limits.effort, dtype=torch.float64)
        frames = {side: sp.frame for side, sp in ctx.soles.items()}

        def torque(q, qd, qdd):
            feet = contact.foot_wrenches(ctx.tree, q, qd, qdd, ctx.soles)
            tau = contact.joint_torques(ctx.tree, q, qd, qdd, feet, frames, centers=ctx.soles)
            return contact.torque_margin(tau, effort, off.torque_limit_fraction)

        return cls(ctx, off.torque_limit_fraction, off.torque_screen, torque)

    def __init__(self, ctx: BuildContext, torque_limit_fraction: float, torque_screen: float | None, margin: Callable) -> None:
        # 0.5 N m: below 0.5 % of the peak torques (100-400 N m)
        super().__init__(ctx, 0.5, margin, list(ctx.model.kinematics.joint_names))
        self.torque_limit_fraction, self.torque_screen = torque_limit_fraction, torque_screen

    def start(self, x: np.ndarray, log: logging.Logger) -> np.ndarray:
        """Start with the joints whose |tau| on the grid at ``x`` reaches ``torque_screen`` of their limit (each row
        costs a backward pass per evaluation); the exchange loop adds the others where the dense check finds them."""
        if self.torque_screen is None:
            return x
        p = self.problem
        limit = self.torque_limit_fraction * np.asarray(p.km.limits.effort, float)
        with torch.no_grad():
            margin = self.margin(*p.grid_state(p.unpack(x)[0])).numpy()  # (T, n_joints) limit - |tau|
        use = (limit - margin).max(0) / limit  # max |tau| / limit per joint
        self.active_rows = np.flatnonzero(use >= self.torque_screen)
        log.info("offline: torque rows for %d of %d joints (|tau| >= %.2f of the limit at the warm start): %s", len(self.active_rows),
                 len(self.labels), self.torque_screen, ", ".join(self.labels[i] for i in self.active_rows))
        return x


class Friction(MarginFamily, name="friction", unit="N", quantity="mu f_z minus |f_xy| of the sole"):
    """mu f_z - |f_xy| >= 0 for each sole (``offline.friction_mu``)."""


    @classmethod
    def build(cls, ctx: BuildContext) -> Friction | None:
        mu = ctx.off.friction_mu
        if mu is None:
            return None

        def friction(q, qd, qdd):
            feet = contact.foot_wrenches(ctx.tree, q, qd, qdd, ctx.soles)
            return torch.stack([contact.friction_margin(feet[s][0], mu) for s in SIDES], 1)

        return cls(ctx, 1.0, friction, list(SIDES))  # 1 N: below 0.5 % of mu f_z ~ 275 N


class YawMoment(MarginFamily, name="yaw_moment", unit="N m", quantity="mu f_z rho minus |yaw moment| of the sole"):
    """mu f_z rho - |n_z| >= 0 for each sole (``offline.yaw_moment``, at ``offline.friction_mu``)."""


    @classmethod
    def build(cls, ctx: BuildContext) -> YawMoment | None:
        mu = ctx.off.friction_mu
        if mu is None or not ctx.off.yaw_moment:
            return None
        specs = ctx.model.desc.soles
        radius = {side: contact.sole_torsion_radius(specs[side].x_range, specs[side].y_range) for side in ctx.soles}

        def yaw(q, qd, qdd):
            feet = contact.foot_wrenches(ctx.tree, q, qd, qdd, ctx.soles)
            return torch.stack([contact.yaw_margin(feet[s][0], feet[s][1], mu, radius[s]) for s in SIDES], 1)

        return cls(ctx, 0.05, yaw, list(SIDES))  # 0.05 N m: below 0.5 % of mu f_z rho ~ 14 N m


class ContactWrench(MarginFamily, name="contact_wrench", unit="M g",
                    quantity="soft-min margin of the ground wrench inside both soles' contact wrench cone, over the weight"):
    """The ground wrench inside both soles' contact wrench cone (``offline.contact_wrench_mu``), over the weight M g."""


    @classmethod
    def build(cls, ctx: BuildContext) -> ContactWrench | None:
        mu = ctx.off.contact_wrench_mu
        if mu is None:
            return None
        cone = ContactWrenchCone.of(ctx.soles, {side: ctx.model.desc.soles[side] for side in ctx.soles}, mu)
        weight = float(ctx.tree.total_mass) * STANDARD_GRAVITY

        def wrench(q, qd, qdd):  # (T, 1): the soft minimum over the cone's faces [N], over the weight M g
            return cone.smooth_margin(*contact.ground_wrench(ctx.tree, q, qd, qdd))[:, None] / weight

        return cls(ctx, 1e-3, wrench, ["cone"])
