"""Reference hitting-pose update (Terasawa et al., Sec. IV-A, Eq. 16): racket-arm IK in numpy.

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
iterations (a few ms), since failure is only certain after the residual stalls.

Only ``"ok"`` results should be applied; the others return the last iterate (inside
the limits) for diagnosis. No status raises.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg.lapack import dgesv, dpotrf

from swingopt.stages.online.arm_chain import ArmChain, ArmKinematics

__all__ = ["HIT_POSE_STATUSES", "HitPoseResult", "HitPoseSolver", "NEWTON_REGION"]

HIT_POSE_STATUSES = ("ok", "out_of_reach", "joint_limit", "not_converged")
"""Every value :attr:`HitPoseResult.status` takes."""

NEWTON_REGION = 1e-4
"""A step that leaves every task residual below this [m, rad] is taken on any decrease of the
merit, not only a sufficient one: near a solution the full Newton step is then not cut short
by the curvature of the task (the Maratos effect)."""

_NOTHING = np.empty((0, 0))
_NOTHING.setflags(write=False)

_CACHED_KINEMATICS = 4
"""Forward kinematics kept by :meth:`HitPoseSolver._forward`."""
_STALL_MU = 1e8
"""Levenberg-Marquardt damping above which no step lowers ``||r||``: the residual is stationary."""
_MU_START, _MU_MIN = 1e-6, 1e-12
_RESTORED = 1e-3
"""The restoration (damped task steps) hands back to SQP steps below this residual [m, rad]."""
_BACKTRACKS = 8
_SLOW_STEPS = 5
"""SQP steps without halving |r|_1 (above :data:`_RESTORED`) before restoring the task; restoration
steps over which ||r||^2 falls by less than 2 % before the residual counts as stationary."""
_MIN_CURVATURE = 0.1
"""Smallest eigenvalue allowed for the Lagrangian's Hessian reduced to the task's null space."""
"""Step halvings along one SQP step before the restoration takes over."""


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


@dataclass(frozen=True)
class _Iterate:
    theta: np.ndarray
    residual: np.ndarray  # (5,) [position (m); t_1 . n, t_2 . n]
    jacobian: np.ndarray  # (5, n); empty for the final, polished iterate
    position_error: float
    normal_angle: float
    axes: np.ndarray  # (3, n) world joint axes z_i (the angular rows of the Jacobian)
    minus_normal_skew: np.ndarray  # (3, 3) [-n]x of the face normal n
    l1: float  # |r|_1
    largest: float  # max |r_i|


@dataclass(frozen=True)
class _Outcome:
    state: _Iterate
    converged: bool
    stalled: bool
    iterations: int
    held: np.ndarray  # (n,) int8: -1 at lower, +1 at upper, 0 free
    jacobian: np.ndarray | None = None  # the last task Jacobian (the polished iterate has none: its predecessor's)


@dataclass
class _Search:
    """The state of one :meth:`HitPoseSolver._newton` search: its fixed data, then what the iterations update."""

    ref: np.ndarray  # (n,) theta_h, the posture the solution stays close to [rad]
    point: np.ndarray
    normal: np.ndarray
    tangents: np.ndarray
    limits: bool
    lower: np.ndarray  # (n,) [rad]; -inf without limits
    upper: np.ndarray
    s: _Iterate  # the current iterate
    held: np.ndarray  # (n,) int8: -1 held at lower, +1 at upper, 0 free
    best_l1: float  # SQP progress on the task: |r|_1 when it last halved
    mu: float = 0.0  # > 0: Levenberg-Marquardt restoration of the task, without the posture
    nu: np.ndarray | None = None  # task multipliers of the last SQP step
    rho: float = 0.0  # weight of the task in the l1 merit function
    slow: int = 0  # SQP steps since |r|_1 last halved
    lm_phi: list[float] = field(default_factory=list)  # ||r||^2 after each restoration step
    it: int = 0


class HitPoseSolver:
    """Arm-only IK for the reference hitting pose (Eq. 16), numpy only.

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
        order = np.arange(n)
        self._pair_min = np.minimum.outer(order, order)
        self._pair_max = np.maximum.outer(order, order)
        self._kkt_regularisation = -1e-14 * np.eye(5)
        self._eye = [np.eye(k) for k in range(n + 1)]
        self._kinematics: dict[bytes, ArmKinematics] = {}  # the last few forward kinematics, by theta's bytes
        self._index = {name: i for i, name in enumerate(chain.joint_names)}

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
        norm = float(np.linalg.norm(normal))
        if norm < 1e-12:
            raise ValueError("target_normal must be a non-zero direction")
        normal = normal / norm
        start = ref if initial_guess is None else _vector(initial_guess, n, "initial_guess")
        tangents = _orthonormal_pair(normal)
        offset = point - self.chain.root_origin
        gap = math.sqrt(float(offset @ offset)) - self.chain.reach_m
        if bool(((ref >= self.lower) & (ref <= self.upper)).all()):
            here = self._evaluate(ref, point, normal, tangents, with_jacobian=False)
            if self._meets_task(here):  # theta_h itself meets the target: the optimum is theta_h, Delta theta_h = 0 exactly
                theta = ref.copy()
                theta.setflags(write=False)
                delta = np.zeros(n)
                delta.setflags(write=False)
                return HitPoseResult("ok", theta, delta, here.position_error, here.normal_angle, 0, time.perf_counter() - t0)
        if gap > self.position_tolerance_m:  # farther than the stretched chain: no iterations needed
            s = self._evaluate(np.clip(start, self.lower, self.upper), point, normal, tangents)
            theta = s.theta.copy()
            theta.setflags(write=False)
            delta = theta - ref
            delta.setflags(write=False)
            return HitPoseResult("out_of_reach", theta, delta, s.position_error, s.normal_angle, 0,
                                 time.perf_counter() - t0)

        out = self._newton(ref, np.clip(start, self.lower, self.upper), point, normal, tangents, limits=True)
        iterations = out.iterations
        if out.converged:
            status = "ok"
        else:
            status = "out_of_reach" if out.stalled else "not_converged"
            if out.stalled and np.any(out.held != 0):  # would the target be met without the limits?
                free = self._newton(ref, start, point, normal, tangents, limits=False)
                iterations += free.iterations
                if free.converged:
                    status = "joint_limit"
        s = out.state
        theta = s.theta.copy()
        theta.setflags(write=False)
        delta = theta - ref
        delta.setflags(write=False)
        limited = tuple(self.chain.joint_names[i] for i in np.flatnonzero(out.held))
        jac = out.jacobian if out.jacobian is not None else s.jacobian
        return HitPoseResult(status, theta, delta, s.position_error, s.normal_angle, iterations,
                             time.perf_counter() - t0, limited, jac if jac.size else None)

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

    # ------------------------------------------------------------------ internals
    def _forward(self, theta: np.ndarray, with_jacobian: bool) -> ArmKinematics:
        """The chain's forward kinematics, from a small cache: an update's first check (does theta_h meet the target?)
        is at the last update's polished solution, whose kinematics its last step computed (a pure function of theta;
        the chain is immutable)."""
        key = theta.tobytes()
        kin = self._kinematics.get(key)
        if kin is None or (with_jacobian and kin.jacobian is None):
            kin = self.chain.forward(theta, with_jacobian=with_jacobian)
            if len(self._kinematics) >= _CACHED_KINEMATICS:
                del self._kinematics[next(iter(self._kinematics))]
            self._kinematics[key] = kin
        return kin

    def _evaluate(self, theta: np.ndarray, point: np.ndarray, normal: np.ndarray, tangents: np.ndarray,
                  with_jacobian: bool = True) -> _Iterate:
        kin = self._forward(theta, with_jacobian)
        a = kin.rotation[:, self.normal_axis]
        r = np.concatenate((kin.position - point, tangents @ a))
        if with_jacobian and kin.jacobian is not None:
            jw = kin.jacobian[3:]
            x, y, z = a.tolist()
            # d(t . n)/dtheta_i = t . (z_i x n) = (t @ [-n]x) z_i
            minus_skew = np.array([[0.0, z, -y], [-z, 0.0, x], [y, -x, 0.0]])
            jac = np.concatenate((kin.jacobian[:3], (tangents @ minus_skew) @ jw))
        else:  # the final, polished iterate: only its residual is read
            jw = jac = minus_skew = _NOTHING
        r0, r1, r2, r3, r4 = values = r.tolist()
        angle = math.atan2(math.hypot(r3, r4), float(a @ normal))
        magnitudes = [abs(v) for v in values]
        return _Iterate(theta, r, jac, math.sqrt(r0 * r0 + r1 * r1 + r2 * r2), angle, jw, minus_skew,
                        sum(magnitudes), max(magnitudes))

    def _curvature(self, s: _Iterate, nu: np.ndarray, tangents: np.ndarray) -> np.ndarray:
        """sum_k nu_k d^2 r_k / dtheta^2, (n, n): the constraint part of the Lagrangian's Hessian.

        For a revolute chain d^2 p / dtheta_k dtheta_l = z_k x J_v,l and d^2 n / dtheta_k dtheta_l
        = z_k x (z_l x n) for k <= l (symmetric), so with w = sum_i nu_{3+i} t_i the contraction
        is G[k, l] = z_k . (J_v,l x nu_p + (z_l x n) x w), read on its upper triangle.
        """
        w = tangents.T @ nu[3:]
        normal_rate = -(s.axes.T @ s.minus_normal_skew)  # rows z_l x n = z_l @ [n]x
        # rows m_l x v = m_l @ [v]x
        y = s.jacobian[:3].T @ _skew(nu[:3]) + normal_rate @ _skew(w)
        g = s.axes.T @ y.T
        return g[self._pair_min, self._pair_max]

    def _meets_task(self, s: _Iterate) -> bool:
        return s.position_error <= self.position_tolerance_m and s.normal_angle <= self.normal_tolerance_rad

    def _newton(self, ref: np.ndarray, start: np.ndarray, point: np.ndarray, normal: np.ndarray,
                tangents: np.ndarray, limits: bool) -> _Outcome:
        """The SQP iterations from ``start`` (see the module docstring): SQP steps while ``mu == 0``, else restoration."""
        n = len(ref)
        inf = np.full(n, np.inf)
        lower, upper = (self.lower, self.upper) if limits else (-inf, inf)
        held = np.zeros(n, dtype=np.int8)  # -1 held at lower, +1 at upper
        if limits:  # a warm start sitting on a limit holds it until its multiplier releases it
            held[start <= lower] = -1
            held[start >= upper] = 1
        s = self._evaluate(start, point, normal, tangents)
        st = _Search(ref, point, normal, tangents, limits, lower, upper, s, held, best_l1=s.l1)
        while st.it < self.max_iterations:
            st.it += 1
            done = self._sqp_iteration(st) if st.mu == 0.0 else self._restoration_iteration(st)
            if done is not None:
                return done
        return _Outcome(st.s, False, _least_squares_stationary(st.s, st.held), st.it, st.held)

    def _sqp_iteration(self, st: _Search) -> _Outcome | None:
        """One SQP step with the posture, l1-merit backtracking; the outcome when it ends the search, else None."""
        s, held = st.s, st.held
        e = s.theta - st.ref
        while True:  # the step's QP over the joints not held; release limits that pull
            step, nu_new, grad = self._kkt_step(s, e, held, st.nu, st.tangents)
            release = _wrong_limit(held, grad) if st.limits else -1
            if release < 0:
                break
            held[release] = 0
        st.nu = nu_new
        big = float(np.abs(step).max())
        if big <= self.step_tolerance_rad:  # posture stationary, limits hold: polish and stop
            polished = s.theta + step
            if bool(((polished >= st.lower) & (polished <= st.upper)).all()):
                final = self._evaluate(polished, st.point, st.normal, st.tangents, with_jacobian=False)
                if self._meets_task(final):  # the last Newton step, checked without its Jacobian
                    return _Outcome(final, True, False, st.it, held, s.jacobian)
            if self._meets_task(s):
                return _Outcome(s, True, False, st.it, held)
        # l1 merit f + rho |r|_1 and its derivative along the step (J x = -r)
        st.rho = max(st.rho, 1.5 * float(np.abs(st.nu).max()) + 1e-6)
        accepted, alpha, alpha_max, block = self._backtrack(st, e, step, big)
        if accepted is None:  # no progress along the SQP step: restore the task first
            st.mu, st.nu = _MU_START, None
            return None
        if block >= 0 and alpha == alpha_max:
            held[block] = 1 if step[block] > 0 else -1
            st.nu = None
        st.s = accepted
        if accepted.l1 < 0.5 * st.best_l1:
            st.best_l1, st.slow = accepted.l1, 0
        else:
            st.slow += 1
            if st.slow >= _SLOW_STEPS and accepted.largest > _RESTORED:
                # the merit trades task for posture: the target may be out of reach; restore
                st.mu, st.nu, st.slow, st.lm_phi = _MU_START, None, 0, []
        return None

    def _backtrack(self, st: _Search, e: np.ndarray, step: np.ndarray,
                   big: float) -> tuple[_Iterate | None, float, float, int]:
        """Armijo backtracking on the l1 merit along ``step``: (accepted iterate or None, alpha, alpha_max, block)."""
        s = st.s
        merit = 0.5 * float(e @ e) + st.rho * s.l1
        slope = float(e @ step) - st.rho * s.l1
        alpha_max, block = self._ratio(s.theta, step, big, st.lower, st.upper)
        alpha = alpha_max
        for _ in range(_BACKTRACKS):
            trial = self._evaluate(self._move(s.theta, step, alpha, block if alpha == alpha_max else -1,
                                              st.lower, st.upper), st.point, st.normal, st.tangents)
            et = trial.theta - st.ref
            merit_trial = 0.5 * float(et @ et) + st.rho * trial.l1
            if merit_trial <= merit + 1e-4 * alpha * slope or (
                    merit_trial <= merit and trial.largest < NEWTON_REGION):
                return trial, alpha, alpha_max, block
            alpha *= 0.5
            block = -1
        return None, alpha, alpha_max, block

    def _restoration_iteration(self, st: _Search) -> _Outcome | None:
        """One Levenberg-Marquardt step on the task alone; the outcome when it ends the search, else None."""
        s, held = st.s, st.held
        release = _wrong_limit(held, s.jacobian.T @ s.residual) if st.limits else -1
        if release >= 0:  # the task's least-squares descent leaves this limit
            held[release] = 0
        free = held == 0
        jf = s.jacobian[:, free]
        step = np.zeros(len(st.ref))
        step[free] = -jf.T @ _solve(jf @ jf.T + st.mu * np.eye(5), s.residual)
        big = float(np.abs(step).max())
        alpha, block = self._ratio(s.theta, step, big, st.lower, st.upper)
        trial = self._evaluate(self._move(s.theta, step, alpha, block, st.lower, st.upper), st.point, st.normal,
                               st.tangents)
        phi_new = float(trial.residual @ trial.residual)
        if phi_new < float(s.residual @ s.residual) or alpha == 0.0:
            if block >= 0:
                held[block] = 1 if step[block] > 0 else -1
            st.s = trial
            st.lm_phi.append(phi_new)
            if trial.largest < _RESTORED:
                st.mu, st.best_l1, st.slow = 0.0, trial.l1, 0  # back to SQP steps with the posture
            else:
                st.mu = max(st.mu * 0.1, _MU_MIN)
                stalled = len(st.lm_phi) > _SLOW_STEPS and phi_new > 0.98 * st.lm_phi[-1 - _SLOW_STEPS]
                if stalled or _least_squares_stationary(trial, held, 1e-6):
                    return _Outcome(trial, False, True, st.it, held)
        else:
            st.mu *= 10.0
            if st.mu > _STALL_MU:
                return _Outcome(s, False, True, st.it, held)
        return None

    def _ratio(self, theta: np.ndarray, step: np.ndarray, big: float, lower: np.ndarray,
               upper: np.ndarray) -> tuple[float, int]:
        """Step length in (0, 1] within the trust region and the first limit on the way (or -1)."""
        alpha = min(1.0, self.step_limit_rad / big) if big > 0 else 1.0
        block = -1
        new = theta + alpha * step
        if bool(((new > upper) | (new < lower)).any()):
            room = np.full(len(theta), np.inf)
            up, down = step > 0, step < 0
            room[up] = (upper[up] - theta[up]) / step[up]
            room[down] = (lower[down] - theta[down]) / step[down]
            block = int(np.argmin(room))
            alpha = min(alpha, max(0.0, float(room[block])))
        return alpha, block

    @staticmethod
    def _move(theta: np.ndarray, step: np.ndarray, alpha: float, block: int, lower: np.ndarray,
              upper: np.ndarray) -> np.ndarray:
        if block < 0:
            return theta + alpha * step
        new = np.clip(theta + alpha * step, lower, upper)
        new[block] = upper[block] if step[block] > 0 else lower[block]
        return new

    def _kkt_step(self, s: _Iterate, e: np.ndarray, held: np.ndarray, nu: np.ndarray | None,
                  tangents: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """SQP step (n,) (zero on held joints), the new task multipliers (5,), and the gradient
        (n,) of the step QP's Lagrangian on the held joints (None when none is held): its sign
        says whether a held joint's limit still pushes back.

        Solves ``[[H, J^T], [J, 0]] [x; nu+] = [-e; -r]`` on the free joints with the
        Lagrangian's Hessian ``H = I + sum nu_k d^2 r_k`` (Newton on the KKT conditions:
        quadratic convergence of posture and task alike; nu estimated from the posture
        gradient when the last step had none), shifted by a multiple of I where its part in
        the task's null space is not positive definite (far from a solution).
        """
        n = len(e)
        free = held == 0
        all_free = bool(free.all())
        jf = s.jacobian if all_free else s.jacobian[:, free]
        ef = e if all_free else e[free]
        nf = jf.shape[1]
        kkt = np.zeros((nf + 5, nf + 5))
        if nu is None:  # first-order multiplier estimate: e_F + J_F^T nu = 0 in the least-squares sense
            nu = -_solve(jf @ jf.T, jf @ ef) if ef.any() else np.zeros(5)
        curv_full = None
        if nu.any():
            curv_full = curv = self._curvature(s, nu, tangents)
            if not all_free:
                curv = curv[np.ix_(free, free)]
            kkt[:nf, :nf] = curv
            c = curv.ravel()
            hess = kkt[:nf, :nf]
            hess += self._eye[nf]
            # ||C||_F < 0.99 makes I + C positive definite; otherwise ask Cholesky, and failing that
            # make the Hessian reduced to the task's null space positive definite (shift by its
            # smallest eigenvalue): SQP needs only that part
            if float(c @ c) >= 0.98 and dpotrf(hess)[1] != 0 and nf > 5:
                z = np.linalg.qr(jf.T, mode="complete")[0][:, 5:]
                smallest = float(np.linalg.eigvalsh(z.T @ hess @ z)[0])
                if smallest < _MIN_CURVATURE:
                    hess += (_MIN_CURVATURE - smallest) * np.eye(nf)
        else:
            kkt[:nf, :nf] = self._eye[nf]
        kkt[:nf, nf:] = jf.T
        kkt[nf:, :nf] = jf
        kkt[nf:, nf:] = self._kkt_regularisation
        sol = _solve(kkt, np.concatenate((-ef, -s.residual)))
        if all_free:
            return sol[:n], sol[n:], None
        step = np.zeros(n)
        step[free] = sol[:nf]
        nu_new = sol[nf:]
        grad = e + s.jacobian.T @ nu_new  # (H x)_i + e_i + J_i^T nu+ on the held joints (x_i = 0)
        if curv_full is not None:
            grad = grad + curv_full @ step
        return step, nu_new, grad


def _wrong_limit(held: np.ndarray, grad: np.ndarray | None) -> int:
    """The held joint whose limit multiplier has the wrong sign (most so), or -1.

    ``grad`` is the gradient of the objective being minimised (with the task's multipliers):
    a joint held at its lower limit stays while ``grad >= 0`` (moving up would not help),
    one at its upper limit while ``grad <= 0``.
    """
    if grad is None or not held.any():
        return -1
    wrong = np.where(held < 0, -grad, np.where(held > 0, grad, 0.0))
    i = int(np.argmax(wrong))
    return i if wrong[i] > 1e-12 else -1


def _least_squares_stationary(s: _Iterate, held: np.ndarray, relative: float = 1e-3) -> bool:
    """True when the residual is (nearly) orthogonal to what the free joints can change:
    ``|J_F^T r| <= relative |J_F| |r|``."""
    jf = s.jacobian[:, held == 0]
    g = np.linalg.norm(jf.T @ s.residual)
    scale = np.linalg.norm(jf) * np.linalg.norm(s.residual)
    return bool(scale > 0 and g <= relative * scale)


def _vector(value, size: int, name: str) -> np.ndarray:
    v = np.array(value, dtype=np.float64)
    if v.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {np.shape(value)}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be finite, got {v.tolist()}")
    return v


def _solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with a x = b (LAPACK gesv, a few microseconds); least squares when a is singular."""
    x, info = dgesv(a, b)[2:]
    if info != 0:
        return np.linalg.lstsq(a, b, rcond=None)[0]
    return x


def _skew(v: np.ndarray) -> np.ndarray:
    """[v]x (3, 3), with [v]x u = v x u."""
    x, y, z = v.tolist()
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _orthonormal_pair(d: np.ndarray) -> np.ndarray:
    """Two unit vectors (2, 3) orthogonal to unit ``d`` and to each other (as :mod:`swingopt.robots.ik`)."""
    a = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t1 = _cross(d, a)
    t1 /= np.linalg.norm(t1)
    return np.stack([t1, _cross(d, t1)])
