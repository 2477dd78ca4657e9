"""Reference hitting-pose update (Terasawa et al., Sec. IV-A, Eq. 16): racket-arm IK, compiled.

When the predicted ball position changes, the racket arm's hitting pose is moved so
that the sweet spot reaches the new target while the racket face keeps its normal:

    theta_h^ref = argmin_theta  1/2 ||theta - theta_h||^2
                  s.t.  p(theta) = r_target               (3 rows, sweet-spot position)
                        n(theta) || n_target              (2 rows, face normal direction)
                        theta_min <= theta <= theta_max   (joint position limits)
    Delta theta_h = theta_h^ref - theta_h                 (Eq. 16)

over the racket-arm joints only (8 on JAXON, so 3 redundant DoF resolved by staying
close to the current hitting pose theta_h). The normal rows are ``t_i . n(theta) = 0``
for two unit vectors t_1, t_2 orthogonal to n_target, as in :mod:`swingopt.robots.ik`,
so the solution is the same KKT point as
:func:`swingopt.robots.racket_ik.solve_racket_ik` (``arm_only=True``) reaches with its
general QP-based IK, computed here without torch or a QP solver.

Method: SQP, i.e. Newton on the KKT conditions. Each step solves the equality QP
``min 1/2 x^T H x + e^T x  s.t.  J x = -r`` over the joints not held at a limit, with
``e = theta - theta_h`` and H = I + sum_k nu_k d^2 r_k the exact Hessian of the
Lagrangian (closed-form second derivatives of the revolute chain), so task and posture
converge quadratically. Globalisation: the l1 merit ``1/2 |e|^2 + rho |r|_1`` with
Armijo backtracking; when the SQP steps stop halving ``|r|_1`` (or no step length
lowers the merit), Levenberg-Marquardt steps restore the task alone. The last Newton
step (below ``step_tolerance_rad``) is taken and checked by forward kinematics alone.
Joint limits: a primal active set, the ratio test stops a step at the first limit and
holds that joint there; a held joint is released as soon as the multiplier of its
limit in the step's QP (while restoring the task: the least-squares gradient) pulls
it inside.

Statuses (:attr:`HitPoseResult.status`):

* ``"ok"``: residuals below tolerance, posture stationary, limits held;
* ``"joint_limit"``: the target is not reachable within the limits but is reachable
  when they are ignored (the same solve, limits off, converges; only tried when the
  search stalled with a limit held: a solve that ran out of iterations is ``not_converged``);
* ``"out_of_reach"``: the target is farther from the first joint than the stretched
  chain (:attr:`ArmChain.reach_m`; found without iterating), or the residual stalls
  above tolerance (the SQP steps stop halving it, then the damped task steps stop
  lowering it) and, if a limit was held, the solve without limits does not converge
  either: the arm, its base fixed, does not reach the target with that normal;
* ``"not_converged"``: ``max_iterations`` ran out while the residual still fell.

A target that ``hit_pose`` already meets (within tolerance and the limits) returns ``hit_pose`` itself
after one forward kinematics (0 iterations, Delta theta_h = 0 exactly: the posture term's optimum), so an
unchanged target leaves the plan bit-identical. A reachable target from a warm start takes 2-4 iterations; a failing one tens of
iterations, since failure is only certain after the residual stalls.

The search runs compiled (:mod:`~swingopt.stages.online.arm_kernel`, numba; one call per solve): a solve costs
0.04-0.12 ms when it succeeds and 0.15-0.5 ms when it fails after 18-50 iterations (``python benchmarks/online_ik.py``;
the numpy version of the same algorithm, replaced
2026-12-21, took 0.24-0.86 ms and 2.3-9.5 ms: its iterations were the overhead of small-array calls). The iterates
are the same: over the 1976 IK calls of a latency-benchmark sweep both versions give the same status and
iteration count for every call.

Only ``"ok"`` results should be applied; the others return the last iterate (inside
the limits) for diagnosis. No status raises.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dgesv

from swingopt.stages.online import arm_kernel
from swingopt.stages.online.arm_chain import ArmChain

__all__ = ["HIT_POSE_STATUSES", "HitPoseResult", "HitPoseSolver", "NEWTON_REGION"]

HIT_POSE_STATUSES = ("ok", "out_of_reach", "joint_limit", "not_converged")
"""Every value :attr:`HitPoseResult.status` takes."""
_STATUS = {arm_kernel.UNCHANGED: "ok", arm_kernel.BEYOND_REACH: "out_of_reach", arm_kernel.CONVERGED: "ok",
           arm_kernel.STALLED: "out_of_reach", arm_kernel.NOT_CONVERGED: "not_converged", arm_kernel.JOINT_LIMIT: "joint_limit"}
"""The status of each outcome of :func:`arm_kernel.hit_pose_search`."""

NEWTON_REGION = arm_kernel.NEWTON_REGION
"""A step that leaves every task residual below this [m, rad] is taken on any decrease of the
merit, not only a sufficient one: near a solution the full Newton step is then not cut short
by the curvature of the task (the Maratos effect)."""

# The search's other constants, in :mod:`~swingopt.stages.online.arm_kernel`: ``_STALL_MU`` 1e8 (Levenberg-Marquardt
# damping above which no step lowers ||r||: the residual is stationary); ``_MU_START`` 1e-6 and ``_MU_MIN`` 1e-12;
# ``_RESTORED`` 1e-3 (the restoration hands back to SQP steps below this residual [m, rad]); ``_BACKTRACKS`` 8 (step
# halvings along one SQP step before the restoration takes over); ``_SLOW_STEPS`` 5 (SQP steps without halving |r|_1,
# above ``_RESTORED``, before restoring the task; restoration steps over which ||r||^2 falls by less than 2 % before the
# residual counts as stationary); ``_MIN_CURVATURE`` 0.1 (smallest eigenvalue allowed for the Lagrangian's Hessian
# reduced to the task's null space).


@dataclass(frozen=True)
class HitPoseResult:
    """Outcome of one hitting-pose update.

    Attributes:
        status: one of :data:`HIT_POSE_STATUSES`; apply ``theta`` only when ``"ok"``.
        theta: (n_joints,) theta_h^ref, the new hitting pose of the arm joints [rad]
            (for other statuses: the last iterate, within the joint limits).
        delta_theta: (n_joints,) Delta theta_h = theta_h^ref - theta_h (Eq. 16) [rad].
        position_residual_m: |p(theta) - r_target| [m].
        normal_residual_rad: angle between the face normal n(theta) and n_target [rad].
        iterations: Newton iterations used (all phases).
        solve_time_s: wall time of the call [s].
        limited_joints: names of the joints held at a position limit in ``theta``.
        task_jacobian: (5, n_joints) d[position; t_1 . n; t_2 . n] / d theta at the last iterate that had one (within
            ``step_tolerance_rad`` of ``theta``), for :meth:`HitPoseSolver.predict`; None when no iteration ran.
    """

    status: str
    theta: np.ndarray
    delta_theta: np.ndarray
    position_residual_m: float
    normal_residual_rad: float
    iterations: int
    solve_time_s: float
    limited_joints: tuple[str, ...] = ()
    task_jacobian: np.ndarray | None = None

    @property
    def ok(self) -> bool:
        """True when ``theta`` meets the target within tolerance and the limits."""
        return self.status == "ok"


class HitPoseSolver:
    """Arm-only IK for the reference hitting pose (Eq. 16): numpy and the compiled search of :mod:`~swingopt.stages.online.arm_kernel`.

    Args:
        chain: the racket arm from its fixed base to the sweet spot (:class:`ArmChain`).
        lower: (n_joints,) joint position lower limits [rad] in ``chain.joint_names`` order.
        upper: (n_joints,) upper limits [rad].
        position_tolerance_m: sweet-spot position tolerance [m].
        normal_tolerance_rad: face-normal angle tolerance [rad].
        step_tolerance_rad: a Newton step whose largest joint change is below this [rad] is
            the last one: the solve stops when the task residual after it is within tolerance
            (near a solution Newton's error after a step of size s is O(s^2), so theta is then
            within about s^2 of the optimum; tighter only costs an iteration).
        max_iterations: Newton iterations per solve (the joint-limit check after a failed
            solve gets as many again).
        step_limit_rad: largest joint change of one step [rad] (trust region).
        normal_axis: which axis (0, 1, 2 for x, y, z) of the end frame is the face normal n
            (the sweet-spot frame's z axis, see :mod:`swingopt.robots.racket_ik`).

    Raises:
        ValueError: on limits of the wrong shape, ``lower > upper``, or non-positive settings.
    """

    def __init__(self, chain: ArmChain, lower: Sequence[float], upper: Sequence[float], *,
                 position_tolerance_m: float = 1e-9, normal_tolerance_rad: float = 1e-9,
                 step_tolerance_rad: float = 1e-4, max_iterations: int = 50, step_limit_rad: float = 0.3,
                 normal_axis: int = 2) -> None:
        n = chain.n_joints
        lo = np.asarray(lower, dtype=np.float64)
        hi = np.asarray(upper, dtype=np.float64)
        if lo.shape != (n,) or hi.shape != (n,):
            raise ValueError(f"lower and upper must have shape ({n},) [rad], got {lo.shape} and {hi.shape}")
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
            bad = [chain.joint_names[i] for i in np.flatnonzero(~(lo <= hi))]
            raise ValueError(f"joint limits need lower <= upper, not so for {bad}")
        for name, value in (("position_tolerance_m", position_tolerance_m), ("normal_tolerance_rad", normal_tolerance_rad),
                            ("step_tolerance_rad", step_tolerance_rad), ("step_limit_rad", step_limit_rad)):
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        if isinstance(max_iterations, bool) or not isinstance(max_iterations, (int, np.integer)) or max_iterations < 1:
            raise ValueError(f"max_iterations must be an integer >= 1, got {max_iterations!r}")
        if normal_axis not in (0, 1, 2):
            raise ValueError(f"normal_axis must be 0, 1 or 2, got {normal_axis!r}")
        self.chain = chain
        self.lower, self.upper = lo, hi
        self.position_tolerance_m = float(position_tolerance_m)
        self.normal_tolerance_rad = float(normal_tolerance_rad)
        self.step_tolerance_rad = float(step_tolerance_rad)
        self.max_iterations = int(max_iterations)
        self.step_limit_rad = float(step_limit_rad)
        self.normal_axis = int(normal_axis)
        self._index = {name: i for i, name in enumerate(chain.joint_names)}
        self._arrays = chain.kernel_arrays()
        self._reach_m = chain.reach_m

    # ------------------------------------------------------------------ public
    def solve(self, hit_pose, target_position, target_normal, initial_guess=None) -> HitPoseResult:
        """theta_h^ref for a new sweet-spot target, and Delta theta_h (Eq. 16).

        Args:
            hit_pose: (n_joints,) the current hitting pose theta_h of the arm joints [rad]:
                the posture reference (the solution stays as close to it as the task allows).
            target_position: (3,) sweet-spot target r in the world [m].
            target_normal: (3,) face-normal direction to keep (any length > 0).
            initial_guess: (n_joints,) warm start [rad], e.g. the previous theta_h^ref;
                default ``hit_pose``. Clipped into the limits.

        Returns:
            The :class:`HitPoseResult` (an unreachable target is a status, not an exception).

        Raises:
            ValueError: on wrong shapes, non-finite values or a zero normal.
        """
        t0 = time.perf_counter()
        n = self.chain.n_joints
        ref = _vector(hit_pose, n, "hit_pose")
        point = _vector(target_position, 3, "target_position")
        normal = _vector(target_normal, 3, "target_normal")
        norm = math.sqrt(float(normal @ normal))
        if norm < 1e-12:
            raise ValueError("target_normal must be a non-zero direction")
        normal = normal / norm
        start = ref if initial_guess is None else _vector(initial_guess, n, "initial_guess")
        outcome, theta, position_error, normal_angle, iterations, held, jac, has_jac = arm_kernel.hit_pose_search(
            *self._arrays, ref, start, point, normal, self.lower, self.upper, self._reach_m, self.position_tolerance_m,
            self.normal_tolerance_rad, self.step_tolerance_rad, self.max_iterations, self.step_limit_rad, self.normal_axis)
        if outcome == arm_kernel.UNCHANGED:  # theta_h meets the target: the optimum is theta_h, Delta theta_h = 0 exactly
            theta = ref.copy()
            delta = np.zeros(n)
        else:
            delta = theta - ref
        theta.setflags(write=False)
        delta.setflags(write=False)
        limited = tuple(self.chain.joint_names[i] for i in np.flatnonzero(held))
        return HitPoseResult(_STATUS[outcome], theta, delta, position_error, normal_angle, iterations,
                             time.perf_counter() - t0, limited, jac if has_jac else None)

    def predict(self, previous: HitPoseResult, previous_position, target_position) -> np.ndarray:
        """A warm start for the next target: ``previous.theta`` moved by the least-norm joint change that moves the
        sweet spot by ``target_position - previous_position`` [m] and keeps the face normal, to first order (from
        ``previous.task_jacobian``), within the limits; the joints ``previous`` held at a limit stay there. When the
        plan's hitting pose is ``previous.theta`` (after an applied update) this is the next solution to first order,
        so Newton starts a step closer (benchmarks/online_update.py: the IK's iterations).

        Args:
            previous: an ``"ok"`` result.
            previous_position: (3,) the target it met [m].
            target_position: (3,) the next target [m].

        Returns:
            (n_joints,) the warm start [rad]; ``previous.theta`` itself when it has no Jacobian.
        """
        theta = np.array(previous.theta)
        jac = previous.task_jacobian
        if jac is None:
            return theta
        move = np.zeros(5)
        move[:3] = _vector(target_position, 3, "target_position") - _vector(previous_position, 3, "previous_position")
        if previous.limited_joints:
            free = np.ones(len(theta), dtype=bool)
            free[[self._index[name] for name in previous.limited_joints]] = False
            jf = jac[:, free]
            theta[free] += jf.T @ _solve(jf @ jf.T, move)
        else:
            theta += jac.T @ _solve(jac @ jac.T, move)
        return np.clip(theta, self.lower, self.upper)

def _vector(value, size: int, name: str) -> np.ndarray:
    v = np.array(value, dtype=np.float64)
    if v.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {np.shape(value)}")
    if not np.isfinite(v).all():
        raise ValueError(f"{name} must be finite, got {v.tolist()}")
    return v


def _solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with a x = b (LAPACK gesv, a few microseconds); least squares when a is singular."""
    x, info = dgesv(a, b)[2:]
    if info != 0:
        return np.linalg.lstsq(a, b, rcond=None)[0]
    return x
