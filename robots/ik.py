"""Whole-body inverse kinematics as a sequence of small QPs (cvxpy + Clarabel).

Each iteration linearises the frame targets at the current ``q`` and solves::

    min_dq   1/2 || sqrt(W) (q + dq - q_ref) ||^2 + 1/2 damping ||dq||^2
    s.t.     J_task(q) dq = -r_task(q)              (hard task equalities)
             lower - q <= dq <= upper - q           (joint limits, hard)
             |dq| <= step_limit                     (trust region)

until every task residual is below ``tolerance``. Joint limits are constraints of
the QP, never a clamp. Joints not in ``free`` do not move. The problem is built
once per (free set, task rows) with cvxpy Parameters (DPP) and re-solved.

Tasks (:class:`FrameTarget`):

* position of a frame origin (3 rows), residual ``p - p_target`` [m];
* full orientation (3 rows), residual ``log(R R_target^T)`` [rad];
* one axis of the frame along a direction (2 rows), residual ``t_i . a`` with
  ``t_1, t_2`` orthogonal to the target direction; used for the racket face normal.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np
import torch

from swingopt.pipeline.errors import ConfigError, SolverError
from swingopt.robots.model import RobotModel
from swingopt.robots.rotations import rotation_log

LIMIT_MARGIN = 1e-8
"""Joint-limit bounds of the QP are shrunk by this much [rad]."""


@dataclass(frozen=True)
class FrameTarget:
    """A target for one frame. Give any of position, rotation, or (axis, direction).

    Attributes:
        frame: frame (link) name.
        position: (3,) target origin in the world [m].
        rotation: (3, 3) target orientation in the world.
        axis: index (0, 1, 2) of the frame axis to align with ``direction``.
        direction: (3,) target direction of that axis in the world (normalised here).
    """

    frame: str
    position: np.ndarray | None = None
    rotation: np.ndarray | None = None
    axis: int | None = None
    direction: np.ndarray | None = None

    @property
    def rows(self) -> int:
        return 3 * (self.position is not None) + 3 * (self.rotation is not None) + 2 * (self.direction is not None)


@dataclass(frozen=True)
class TargetResidual:
    """Residual of one target at the solution: position [m] and angle [rad] (nan if not targeted)."""

    frame: str
    position_m: float
    rotation_rad: float


@dataclass(frozen=True)
class IKResult:
    """Outcome of :func:`solve_ik`.

    Attributes:
        q: (n_dof,) solution (root position [m], root rpy [rad], joints [rad]).
        converged: all residuals below tolerance.
        iterations: QP iterations used.
        residuals: per target.
        limit_violation_rad: largest joint-limit violation (0 when all limits hold).
        objective: 1/2 ||sqrt(W)(q - q_ref)||^2 at the solution.
    """

    q: np.ndarray
    converged: bool
    iterations: int
    residuals: list[TargetResidual]
    limit_violation_rad: float
    objective: float
    history: list[float] = field(default_factory=list)

    @property
    def max_position_residual(self) -> float:
        return max((r.position_m for r in self.residuals if np.isfinite(r.position_m)), default=0.0)

    @property
    def max_rotation_residual(self) -> float:
        return max((r.rotation_rad for r in self.residuals if np.isfinite(r.rotation_rad)), default=0.0)


def _basis(d: np.ndarray) -> np.ndarray:
    """Two unit vectors (2, 3) orthogonal to unit ``d`` and to each other."""
    a = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t1 = np.cross(d, a)
    t1 /= np.linalg.norm(t1)
    return np.stack([t1, np.cross(d, t1)])


def task_residuals(model: RobotModel, q: np.ndarray, targets: Sequence[FrameTarget]) -> tuple[np.ndarray, np.ndarray, list[TargetResidual]]:
    """Stacked residual r (m,), Jacobian (m, n_dof) and per-target residual norms at ``q``."""
    qt = torch.as_tensor(q, dtype=torch.float64).unsqueeze(0)
    poses = model.link_poses(qt)
    rs, js, summary = [], [], []
    for t in targets:
        pose = poses[t.frame][0].numpy()
        jac = model.jacobian(qt, t.frame, poses=poses)[0].numpy()
        pos_err = rot_err = float("nan")
        if t.position is not None:
            r = pose[:3, 3] - np.asarray(t.position, float)
            rs.append(r)
            js.append(jac[:3])
            pos_err = float(np.linalg.norm(r))
        if t.rotation is not None:
            r = rotation_log(torch.as_tensor(pose[:3, :3] @ np.asarray(t.rotation, float).T)).numpy()
            rs.append(r)
            js.append(jac[3:])
            rot_err = float(np.linalg.norm(r))
        if t.direction is not None:
            d = np.asarray(t.direction, float)
            d = d / np.linalg.norm(d)
            a = pose[:3, t.axis]
            basis = _basis(d)
            rs.append(basis @ a)
            js.append(np.cross(a, basis) @ jac[3:])
            ang = float(np.arccos(np.clip(a @ d, -1.0, 1.0)))
            rot_err = ang if np.isnan(rot_err) else max(rot_err, ang)
        summary.append(TargetResidual(t.frame, pos_err, rot_err))
    return np.concatenate(rs), np.concatenate(js, 0), summary


class _QP:
    """The per-iteration QP, built once and re-solved with new parameter values."""

    def __init__(self, n: int, m: int, sqrt_w: np.ndarray, damping: float) -> None:
        self.dq = cp.Variable(n)
        self.a = cp.Parameter((m, n))
        self.b = cp.Parameter(m)
        self.lo = cp.Parameter(n)
        self.hi = cp.Parameter(n)
        self.offset = cp.Parameter(n)
        obj = 0.5 * cp.sum_squares(cp.multiply(sqrt_w, self.dq + self.offset)) + 0.5 * damping * cp.sum_squares(self.dq)
        self.problem = cp.Problem(cp.Minimize(obj), [self.a @ self.dq == self.b, self.dq >= self.lo, self.dq <= self.hi])

    def solve(self, a, b, lo, hi, offset) -> np.ndarray:
        self.a.value, self.b.value, self.lo.value, self.hi.value, self.offset.value = a, b, lo, hi, offset
        try:
            self.problem.solve(solver=cp.CLARABEL)
        except cp.error.SolverError as exc:
            raise SolverError("CLARABEL", str(self.problem.status), f"IK QP failed: {exc}") from None
        if self.problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            raise SolverError("CLARABEL", str(self.problem.status),
                              "IK QP has no solution: the targets cannot be met within the joint limits and step bound")
        return np.asarray(self.dq.value, dtype=float)


def solve_ik(
    model: RobotModel,
    q_start: np.ndarray,
    targets: Sequence[FrameTarget],
    q_ref: np.ndarray | None = None,
    free: Sequence[str] | None = None,
    weights: np.ndarray | None = None,
    tolerance: float = 1e-10,
    max_iterations: int = 100,
    step_limit: float = 0.3,
    damping: float = 1e-6,
) -> IKResult:
    """Solve whole-body IK with hard task equalities and hard joint limits.

    Args:
        model: robot kinematics.
        q_start: (n_dof,) initial configuration; its non-free entries are kept.
        targets: frame targets (hard equalities).
        q_ref: (n_dof,) reference to stay close to (default ``q_start``).
        free: DoF names that may move (default: all).
        weights: (n_dof,) weights of the deviation from ``q_ref`` (default 1 for joints, 0 for the root).
        tolerance: residual tolerance [m] and [rad] for convergence.
        max_iterations: QP iterations before giving up.
        step_limit: trust region on each |dq| [rad or m].
        damping: Levenberg damping on dq (vanishes at convergence).

    Returns:
        The :class:`IKResult`; ``converged`` is False if the tolerance was not reached.

    Raises:
        ConfigError: unknown DoF in ``free``.
        SolverError: a QP is infeasible (targets out of reach within the limits).
    """
    q = np.array(q_start, dtype=float)
    q_ref = q.copy() if q_ref is None else np.asarray(q_ref, dtype=float)
    names = model.dof_names
    if free is None:
        free_idx = np.arange(model.n_dof)
    else:
        bad = [f for f in free if f not in names]
        if bad:
            raise ConfigError("ik.free", bad[0], names)
        free_idx = np.array(sorted(names.index(f) for f in free))
    if weights is None:
        weights = np.r_[np.zeros(6), np.ones(model.n_joints)]
    # The QP's bounds hold to the interior-point tolerance (~1e-9); shrinking them by
    # LIMIT_MARGIN makes the returned q satisfy the true limits exactly.
    lower = np.r_[np.full(6, -np.inf), model.limits.lower + LIMIT_MARGIN]
    upper = np.r_[np.full(6, np.inf), model.limits.upper - LIMIT_MARGIN]
    m = sum(t.rows for t in targets)
    qp = _QP(len(free_idx), m, np.sqrt(np.asarray(weights, float)[free_idx]), damping)
    history = []
    converged, it = False, 0
    for it in range(1, max_iterations + 1):  # noqa: B007 - it is the iteration count returned below
        r, jac, summary = task_residuals(model, q, targets)
        err = float(np.max(np.abs(r))) if len(r) else 0.0
        history.append(err)
        lo = np.maximum(lower[free_idx] - q[free_idx], -step_limit)
        hi = np.minimum(upper[free_idx] - q[free_idx], step_limit)
        dq = qp.solve(jac[:, free_idx], -r, lo, hi, q[free_idx] - q_ref[free_idx])
        q[free_idx] += dq
        if err < tolerance and np.max(np.abs(dq)) < max(tolerance, 1e-9):
            converged = True
            break
    r, _, summary = task_residuals(model, q, targets)
    viol = float(np.max(np.r_[0.0, model.limits.lower - q[6:], q[6:] - model.limits.upper]))
    converged = converged or (len(r) == 0 or float(np.max(np.abs(r))) < tolerance)
    w = np.asarray(weights, float)
    return IKResult(q, converged, it, summary, viol, float(0.5 * np.sum(w * (q - q_ref) ** 2)), history)
