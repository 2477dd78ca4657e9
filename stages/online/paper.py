"""The paper's online modification (Sec. IV): racket-arm IK for theta_h^ref (Eq. 16), then the per-joint QP (Eqs. 17-19).

Each update, at the current time t_c:

1. IK for the racket arm (:class:`~swingopt.stages.online.hit_pose.HitPoseSolver`): the sweet spot at the target,
   the face normal kept, as close as possible to the current plan's hitting pose theta_h, warm-started from the
   previous theta_h^ref moved to first order towards the new target (:meth:`HitPoseSolver.predict`), within
   ``online.ik_max_iterations`` Newton iterations (``ik_not_converged`` beyond); Delta theta_h = theta_h^ref - theta_h.
   A target theta_h already meets is ``unchanged`` (Delta theta_h = 0 exactly: the plan stays bit-identical).
2. The block QP of Eqs. 17-19 (:class:`~swingopt.stages.online.arm_qp.OnlineArmModifier`, ``online.qp_backend``:
   DAQP by default) on the arm's control points active at t_c or t_h, applied cumulatively.

A failed IK (``ik_out_of_reach``, ``ik_joint_limit``, ``ik_not_converged``) or QP (``qp_infeasible`` ...) keeps the
previous plan. The latency of both parts per update: ``python benchmarks/online_update.py``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from swingopt.stages.online.arm_qp import LocalBasis, OnlineArmModifier
from swingopt.stages.online.hit_pose import HitPoseResult, HitPoseSolver
from swingopt.stages.online.modifier import APPLIED, UNCHANGED, ModifierContext, Target, UpdateResult


class PaperModifier:
    """The paper's method; see the module docstring. Build one per case (it keeps that case's plan).

    Args:
        ctx: the plan and the config (``online.qp_backend``, ``online.qp_batching``).
    """

    name = "paper"

    def __init__(self, ctx: ModifierContext) -> None:
        plan, on = ctx.plan, ctx.conf.online
        self.plan = plan
        self.ik = HitPoseSolver(plan.chain, plan.lower, plan.upper, max_iterations=on.ik_max_iterations)
        self.arm = OnlineArmModifier(plan.spline, plan.ctrl, plan.arm_columns, plan.velocity_limits,
                                     backend=on.qp_backend, batching=on.qp_batching)
        self._basis = LocalBasis(plan.spline)
        self._guess = self.arm.arm_pose(plan.hit_time)
        self._last: tuple[HitPoseResult, np.ndarray] | None = None  # the last solved IK and its target

    @staticmethod
    def columns(plan) -> list[int]:
        """The DoF columns this method changes: the racket arm's."""
        return plan.arm_columns.tolist()

    @property
    def ctrl(self) -> np.ndarray:
        """(n_ctrl, n_dof) the current plan (read-only view)."""
        return self.arm.ctrl

    def prepare(self, update_times: Sequence[float]) -> None:
        """Build the QPs of every active set the updates meet (cvxpy: compiles them), and run the IK and a QP once on
        a copy (the first calls of the linear-algebra routines are slow), leaving the plan as it is."""
        plan = self.plan
        times = [t for t in update_times if t < plan.hit_time]
        self.arm.prepare(plan.hit_time, times)
        theta_h = self.arm.arm_pose(plan.hit_time)
        trial = self.ik.solve(theta_h, plan.hit_position + 1e-3 * plan.hit_normal, plan.hit_normal)
        if times:
            self.arm.qp.solve(self.arm.ctrl[:, plan.arm_columns], times[0], plan.hit_time, trial.delta_theta)

    def update(self, current_time: float, target: Target) -> UpdateResult:
        """IK then QP at plan time ``current_time`` [s]; see the module docstring."""
        plan = self.plan
        theta_h = self.arm.arm_pose(plan.hit_time)
        guess = self._guess if self._last is None else self.ik.predict(*self._last, target.position)
        ik = self.ik.solve(theta_h, target.position, target.normal, initial_guess=guess)
        zeros = np.zeros(len(theta_h))
        if not ik.ok:
            return UpdateResult(f"ik_{ik.status}", ik.status, ik.iterations, "not_run", zeros, ik.solve_time_s, 0.0, 0.0,
                                self.planned())
        self._guess = np.array(ik.theta)
        self._last = (ik, np.array(target.position))
        delta = np.array(ik.delta_theta)
        if not delta.any():
            return UpdateResult(UNCHANGED, ik.status, ik.iterations, "not_run", delta, ik.solve_time_s, 0.0, 0.0, self.planned())
        qp = self.arm.update(current_time, plan.hit_time, delta)
        status = APPLIED if qp.ok else f"qp_{qp.status}"
        jump = float(np.max(np.abs(qp.acceleration_jump))) if qp.ok else 0.0
        return UpdateResult(status, ik.status, ik.iterations, qp.status, delta, ik.solve_time_s, qp.total_time_s, jump,
                            self.planned())

    def planned(self):
        """The current plan's racket at t_h."""
        return self.plan.hit_state(self.arm.ctrl[:, self.plan.arm_columns], self._basis)
