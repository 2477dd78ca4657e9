"""The balance-aware online modification (issue 9 item 5, the paper's future work of Sec. V): one upper-body QP per
update with the offline problem's own constraints, linearised from t_c to t_f.

Variables. The control points of the torso and both arms (:data:`BALANCE_GROUPS`; 19 DoF on JAXON), in the
offline problem's coordinates Z of P = P_part + N Z (Eq. 10's start and end conditions hold for every Z), restricted
to the changes that leave theta, theta' and theta'' at t_c unchanged (C^2 continuity, so that the feed-forward
torques and the planned ZMP do not jump at t_c): Delta Z_j = K(t_c) y_j with K(t_c) (n_free, f) an orthonormal basis
of the null space of [B(t_c); B'(t_c); B''(t_c)] N that moves a control point active from t_c on (f = 5 per DoF on
paper_cwc from t = 0.29 s, 8 at t_c = 0, 4 from the fifth knot interval on, 1.16 s: the null space's fifth direction there
only moves points before t_c, which no row after t_c, nor theta(t_h), depends on; left out, because it made the QP's
Hessian singular but for the regularisation, and those late updates, the slowest, 1.5-2 times slower: measured on the
robust_bernstein swing, whole-update CPU p99 10.2-13.4 -> 6.7-7.0 ms). The changes before t_c that this allows are never
sampled again. The root and the legs do not change
(:func:`balance_columns` says why).

Each update at t_c, for the target (r, n):

1. the task rows (:mod:`.balance_task`) at the current plan's theta(t_h): sweet spot at r and face normal along n,
   linearised (equalities: a Newton step per update, whose residual the next update corrects), and the normal speed
   at t_h at least :data:`SPEED_FLOOR` of the unmodified plan's (linearised too: a plan that fell below it is brought
   back);
2. the constraint rows (:mod:`.balance_rows`): the per-sample families' rows (ZMP, collision, floor, contact wrench, ...)
   linearised around the offline plan in :meth:`BalanceModifier.prepare`, their values at the current plan
   c + J (Z_k - Z_ref), and the joint limits on the Bernstein coefficients (linear); only the rows after t_c. Each row
   must end at least min(its value, :data:`HEADROOM`): a row already below it may not get worse;
3. screening: the first QP holds only the rows active at the previous update's optimum and those the task's own
   step (the optimum without any row) violates (:data:`WORKING_SET`; or every row below its :data:`SCREEN`
   threshold), of the violated ones the :data:`ROW_BATCH` most violated; every row after t_c is checked at the
   solution, the most violated of the violated ones join and the QP is solved again (at most :data:`MAX_ROUNDS`
   solves: ``qp_rows_violated`` beyond), so no screened-out row ends violated in the linearised model;
4. the QP (:mod:`.balance_qp`, DAQP by default: :data:`QP_BACKEND`):
   min sum_j w_j |S (P_j + Delta P_j - P_j^0)|^2 (the whole modification of
   the control points active from t_c on, from the offline plan P^0: the plan stays near its linearisation;
   w_j: :data:`GROUP_WEIGHTS`), plus :data:`REGULARISATION` |y|^2, inside the trust region |(R_j y_j)_i| <=
   :data:`TRUST_REGION` (R_j^T R_j the DoF's unweighted block of the objective: a box on the change of the control
   points active from t_c on, in its own orthonormal coordinates; R_j = I where all of the DoF's free points are
   active, so there the box is |y_i| <= TRUST_REGION; DAQP holds it as simple bounds, :mod:`.balance_qp`).
   When the task rows cannot be met, the QP with them as a penalty (:data:`TASK_PENALTY`) gives the closest step the
   constraints allow (``applied`` with qp_status ``partial``);
5. Delta P = N K y is added to the plan.

Re-linearisation: the per-sample rows are linearised again at the plan of an applied update, as a background job
would (0.17 s CPU here), and used from the first update :data:`RELINEARISE_LATENCY_S` later; the updates themselves
only shift, slice and solve.

Statuses: ``applied``; ``unchanged`` (the plan already meets the target: nothing is solved, the plan stays
bit-identical); ``ik_out_of_reach`` (the target is beyond the stretched torso-and-arm chain); ``qp_infeasible``
(not even the penalty QP has a step), ``qp_inaccurate``, ``qp_max_iterations``, ``qp_solver_error``,
``qp_rows_violated``. On every failure the previous plan is kept.

The linearisation (about a second) is shared by every case of a process that runs on the same plan object
(:func:`shared_model`).
"""

from __future__ import annotations

import time
import weakref
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import torch

from swingopt.robots.description import builtin_robots, load_description, resolve_robot_dir
from swingopt.stages.online.arm_qp import LocalBasis
from swingopt.stages.online.balance_qp import BACKENDS, QPData, QPSolution, inverse_root
from swingopt.stages.online.balance_rows import CandidateRows, LinearisedRows, SampleRows
from swingopt.stages.online.balance_task import HitTask, TaskRows
from swingopt.stages.online.modifier import APPLIED, UNCHANGED, ModifierContext, Target, UpdateResult
from swingopt.stages.online.plan import HitState, SwingPlan

BALANCE_GROUPS = ("torso", "right_arm", "left_arm")
"""robot.yaml groups whose joints the method changes (with the racket arm)."""
SCREEN = {"zmp": 0.02, "collision": 0.02, "floor": 0.05, "contact_wrench": 0.05, "sole": 1.0, "torque": 50.0, "friction": 100.0,
          "yaw_moment": 10.0, "joint_position": 0.1, "joint_velocity": 0.6}
"""A row whose value at the current plan is above this stays out of the QP [its family's unit]; the check after the
solve brings it back if the step violates it."""
HEADROOM = {"joint_velocity": 0.2}
"""A row must end at least min(value now, headroom): the modification may not take a velocity closer than 0.2
rad/s (5 %) to its limit [family unit]; 0 for the families not named."""
GROUP_WEIGHTS = {"torso": 4.0}
"""Weight of a group's control-point changes in the objective (1 for the groups not named): the torso moves the
whole upper body (a longer lever on the sweet spot than any arm joint, and the heaviest change of the ZMP)."""
SPEED_FLOOR = 0.97
"""The normal speed at t_h stays at least this fraction of the unmodified plan's (when that is positive)."""
CUMULATIVE = True
"""The objective measures the whole modification from the offline plan (True) or this update's change (False)."""
TRUST_REGION = 0.25
"""|(R_j y_j)_i| per update [rad] (see the module docstring)."""
REGULARISATION = 1e-6
"""Weight of ||y||^2 (the control points before t_c, free otherwise)."""
MAX_ROUNDS = 16
"""QP solves per update (the first, and those with the rows the check found violated)."""
ROW_BATCH: int | None = 60
"""At most this many violated rows join the QP per solve, the most violated first (the violation over the family's
:data:`SCREEN` scale), beside the rows active at the previous update; None: every violated row at once. DAQP's work
grows with the rows it holds times its iterations (one most-violated search over all rows per iteration): the first
QP of a large target step held 575-1431 rows and took 5-9 ms a solve, 17-21 ms an update."""
CHECK_TOLERANCE = 1e-7
"""A row counts as violated below its requirement by more than this."""
MOVABLE = 1e-9
"""A row whose reduced Jacobian is below this everywhere cannot move (e.g. theta(t_f), fixed by Eq. 10): left out."""
TASK_PENALTY = 1e2
"""When no step meets the task: the step that minimises this times sum_i (r_i / tolerance_i)^2 plus the objective,
the residuals r_i of the sweet spot and the normal scaled by the case's tolerances (``online.hit_tolerance_m``,
``online.normal_tolerance_deg``): the closest the constraints allow (qp_status ``partial``). The stiffer the penalty, the
longer DAQP's dual active set takes (its task rows become nearly hard against the rows that block them: the slowest
solves of paper_cwc's balance sweep took 500-700 iterations at 1e3 from a working set a row or two short of the
optimum's); at 1e2 the sweep's slowest update fell from 16.6 to 6.8 ms and the rates did not shrink (+x 0.22 -> 0.28,
-x 0.11 -> 0.13, +z and -z the same; 1e1 lost +z: 0.48)."""
SOFT_AFTER_PARTIAL = True
"""After an update that met its task only in part, the next starts with the penalty QP (the target moves on: its task
is out of reach as well), saving the solves that find the exact QP infeasible."""
TASK_TOLERANCE = (1e-9, 1e-9)
"""The plan meets the target when the sweet spot is this close [m] and the face normal within [rad]: ``unchanged``."""
WORKING_SET = True
"""Start each QP with the rows active at the previous update and those the task's own step violates (True), or with
every row below its :data:`SCREEN` threshold (False); the check brings back the rest either way."""
RELINEARISE_LATENCY_S: float | None = 0.25
"""A background re-linearisation of the per-sample rows at the plan of an applied update (0.2 s CPU here:
:meth:`BalanceModifier.run_background`) is used from the first update this long after it [s, swing time]; one at a
time (None: the offline plan's linearisation throughout). On paper_cwc it turned +x 0.22 m/s from a self-collision
of the left arm (LARM_LINK2-LARM_LINK5, 1.8 cm deeper than the offline linearisation predicted) into a success."""
QP_BACKEND = "daqp"
"""``daqp`` (dense dual active set, warm-started with the rows that bound the last optimum; the default),
``clarabel`` (direct, the peer the tests compare against; an infeasibility certificate for :attr:`last_blockers`) or
``cvxpy`` (compiled once per row budget); ``python benchmarks/online_balance.py --backends daqp,clarabel,cvxpy``
times them on the same updates."""


def _groups(plan: SwingPlan) -> dict[str, tuple[str, ...]]:
    """robot.yaml groups of the packaged robot whose racket arm and DoF are the plan's."""
    names = set(plan.message.dof_names)
    for robot in builtin_robots():
        desc = load_description(resolve_robot_dir(robot), validate_urdf=False)
        if tuple(desc.racket_arm) == tuple(plan.arm_joints) and all(set(g) <= names for g in desc.groups.values()):
            return dict(desc.groups)
    return {}


def balance_columns(plan: SwingPlan) -> list[int]:
    """The DoF columns the method changes: the racket arm and the joints of :data:`BALANCE_GROUPS`.

    Not the root and the legs: Eq. 11 ties them together. Measured on paper_cwc at the offline plan: of the 144
    free coefficients of the root and the legs, 45 directions keep the linearised sole rows (12 per grid time, 20 Hz)
    within 0.1 mm per unit step, but a step along them of 0.02 rad on the control points moves the soles by 10-16 mm
    between the grid times (a 200 Hz check; the offline limit is 0.5 mm). Holding the feet would take the sole rows on
    a dense grid (24 rows per time, every one of them active), far more than the rest of the QP; with the root and
    the legs fixed the soles stay exactly where the offline plan puts them, and the torso and the left arm move the
    centre of mass instead.
    """
    names = list(plan.message.dof_names)
    joints = list(plan.arm_joints)
    groups = _groups(plan)
    for g in BALANCE_GROUPS:
        joints += [j for j in groups.get(g, ()) if j not in joints]
    return sorted(names.index(j) for j in joints)


@dataclass(frozen=True, eq=False)
class SharedModel:
    """What every case on one plan shares: the linearised rows, the task chain, the unmodified speed at t_h."""

    rows: LinearisedRows
    task: HitTask
    speed0: float


_SHARED: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def shared_model(ctx: ModifierContext, columns: list[int]) -> SharedModel:
    """The :class:`SharedModel` of ``ctx.plan`` (built on first use in this process, then reused)."""
    key = (tuple(columns), id(ctx.sm))
    per_plan = _SHARED.setdefault(ctx.plan, {})
    if key not in per_plan:
        plan, sm = ctx.plan, ctx.sm
        groups = _groups(plan)
        chain = tuple(j for j in (*groups.get("torso", ()), *plan.arm_joints))
        rows = LinearisedRows(plan, sm, ctx.soles, ctx.conf.offline, columns)
        task = HitTask(plan, sm, chain)
        theta, theta_dot = _chain_state(plan, np.asarray(plan.ctrl), task.columns, LocalBasis(plan.spline))
        speed0 = task.rows(theta, theta_dot, plan.hit_position, plan.hit_normal).speed
        per_plan[key] = SharedModel(rows, task, speed0)
    return per_plan[key]


def _chain_state(plan: SwingPlan, ctrl: np.ndarray, columns: np.ndarray, basis: LocalBasis) -> tuple[np.ndarray, np.ndarray]:
    """theta(t_h), theta'(t_h) of ``columns`` of the plan ``ctrl``."""
    s = basis.interval(plan.hit_time, "hit_time")
    pts = ctrl[s:s + plan.spline.degree + 1][:, columns]
    return basis.values(plan.hit_time, s, 0) @ pts, basis.values(plan.hit_time, s, 1) @ pts


@dataclass(frozen=True, eq=False)
class UpdateBasis:
    """What one update time needs, prepared before the swing.

    Attributes:
        current_time: t_c [s, plan time].
        kernel: (n_free, f) K(t_c).
        to_ctrl: (n_ctrl, f) N K: Delta P of one DoF.
        hessian: (n_cols f, n_cols f) the objective, block-diagonal: weight_j (N K)^T S (N K) + regularisation, S the
            control points active from t_c on.
        hessian_inverse: its inverse (block by block).
        root_blocks: (n_cols, f, f) R_j^-1 of each DoF's block R_j^T R_j of the Hessian (:attr:`QPData.root_blocks`).
        trust_radius: (n_cols f,) the trust region's half width on each (R y)_i of the Hessian's R: TRUST_REGION
            sqrt(w_j) (the box on the unweighted block's coordinates).
        hit: (2, f) the rows of Delta theta(t_h), Delta theta'(t_h) of one DoF.
        pull: (n_cols f, n_cols n_free) the objective's linear term per unit of vec(Z - Z_0): weight_j (N K)^T S N.
        rows: the candidate rows.
        screen, headroom: (R',) the candidates' screening threshold and headroom (:data:`SCREEN`, :data:`HEADROOM`).
    """

    current_time: float
    kernel: np.ndarray
    to_ctrl: np.ndarray
    hessian: np.ndarray
    hessian_inverse: np.ndarray
    root_blocks: np.ndarray
    trust_radius: np.ndarray
    hit: np.ndarray
    pull: np.ndarray
    rows: CandidateRows
    screen: np.ndarray
    headroom: np.ndarray


@dataclass(frozen=True)
class StepOutcome:
    """The QP part of one update: its last solution, y (None: no step), whether y meets the task exactly, and the
    change of every candidate row under y (the check's, reused when the step is applied)."""

    solution: QPSolution
    y: np.ndarray | None
    exact: bool
    change: np.ndarray | None = None


class BalanceModifier:
    """The balance-aware method; see the module docstring. Build one per case (it keeps that case's plan).

    Args:
        ctx: the plan, the swing model, the config (``offline.*``: the families' settings; ``online.hit_tolerance_m``
            and ``online.normal_tolerance_deg``: the scale of the task penalty) and the soles.

    Attributes:
        last_rounds: QP solves of the last update.
        last_blockers: the rows with the largest multipliers of Clarabel's infeasibility certificate of the last
            infeasible QP (label, weight), computed when read (a diagnosis, off the update's path).
        background_times_s: wall times of the background re-linearisations [s].
        defer_background: False (default): :meth:`update` runs the background job itself before it returns (the hook
            of the online stage then times it with the update); True: the caller runs :meth:`run_background` after
            timing the update.
    """

    name = "balance"

    def __init__(self, ctx: ModifierContext) -> None:
        self.plan = ctx.plan
        self._columns = balance_columns(ctx.plan)
        self.model = shared_model(ctx, self._columns)
        self._ctrl = np.array(ctx.plan.ctrl)
        self._d = np.zeros(self.model.rows.n_vars)  # vec(Z - Z_0) over (column, free)
        self._basis = LocalBasis(ctx.plan.spline)
        self._prepared: dict[float, UpdateBasis] = {}
        self._chain_pos = np.array([self._columns.index(int(c)) for c in self.model.task.columns])
        groups, names = _groups(ctx.plan), list(ctx.plan.message.dof_names)
        weight = {names.index(j): w for g, w in GROUP_WEIGHTS.items() for j in groups.get(g, ())}
        self._weights = np.array([weight.get(c, 1.0) for c in self._columns])
        on = ctx.conf.online
        self._task_scale = np.r_[np.full(3, 1.0 / on.hit_tolerance_m), np.full(2, 1.0 / np.radians(on.normal_tolerance_deg))]
        self.qp = BACKENDS[QP_BACKEND]()
        self.last_rounds = 0
        self._infeasible: tuple[QPData, UpdateBasis, np.ndarray] | None = None  # the last infeasible QP and its rows
        self._last_qp: tuple[QPData, np.ndarray] | None = None
        self._last_active = np.zeros(self.model.rows.n_ids, bool)  # by row id: active at the last optimum
        self._samples = self.model.rows.samples  # the per-sample rows' linearisation in use
        self._sample_values: tuple[SampleRows, np.ndarray] | None = None  # its rows' values at the current plan (kept
        # current after each update's t_c: an update adds its step's change there, no update looks back before it)
        self._pending: tuple[float, SampleRows] | None = None  # a linearisation at a recent plan and when it is ready
        self._request: float | None = None  # an update asked for a linearisation at its plan
        self.background_times_s: list[float] = []
        self.defer_background = False
        self._soft_first = False  # the last update could only meet its task in part: start with the penalty QP

    @staticmethod
    def columns(plan: SwingPlan) -> list[int]:
        """The DoF columns this method changes (:func:`balance_columns`)."""
        return balance_columns(plan)

    @property
    def ctrl(self) -> np.ndarray:
        """(n_ctrl, n_dof) the current plan (read-only view)."""
        view = self._ctrl.view()
        view.setflags(write=False)
        return view

    @property
    def coordinates(self) -> np.ndarray:
        """vec(Z - Z_0) of the current plan over (changed DoF, free coefficient) (a copy)."""
        return self._d.copy()

    # ------------------------------------------------------------------ before the swing
    def basis_at(self, current_time: float) -> UpdateBasis:
        """The :class:`UpdateBasis` of t_c (built on first use; :meth:`prepare` builds those of the schedule)."""
        key = float(current_time)
        if key not in self._prepared:
            self._prepared[key] = self._build_basis(key)
        return self._prepared[key]

    def _build_basis(self, tc: float) -> UpdateBasis:
        lr, sp = self.model.rows, self.plan.spline
        t = torch.tensor([tc], dtype=torch.float64)
        cont = np.vstack([sp.basis(t, o).numpy() @ lr.null for o in range(3)])  # theta, theta', theta'' at t_c
        _, sv, vh = np.linalg.svd(cont)
        kernel = vh[int(np.sum(sv > 1e-10 * max(1.0, float(sv.max(initial=0.0))))):].T
        sc = self._basis.interval(tc, "current_time")
        _, sv, vh = np.linalg.svd((lr.null @ kernel)[sc:], full_matrices=False)  # of those, the ones that move a point from t_c on
        moving = int(np.sum(sv > 1e-10 * max(1.0, float(sv.max(initial=0.0)))))
        if moving < kernel.shape[1]:  # (otherwise K stays as it is: the trust region is a box in its coordinates)
            kernel = kernel @ vh[:moving].T
        to_ctrl = lr.null @ kernel
        block = to_ctrl[sc:].T @ to_ctrl[sc:] + REGULARISATION * np.eye(kernel.shape[1])  # S: the points active from t_c on
        pull = np.kron(np.diag(self._weights), to_ctrl[sc:].T @ lr.null[sc:])
        th = torch.tensor([self.plan.hit_time], dtype=torch.float64)
        hit = np.vstack([sp.basis(th, o).numpy() @ to_ctrl for o in range(2)])
        rows = CandidateRows(lr, tc, kernel)
        screen = np.array([SCREEN.get(str(f), 0.0) for f in rows.family])
        headroom = np.array([HEADROOM.get(str(f), 0.0) for f in rows.family])
        root_inv = inverse_root(block)
        return UpdateBasis(tc, kernel, to_ctrl, np.kron(np.diag(self._weights), block), np.kron(np.diag(1.0 / self._weights),
                           np.linalg.inv(block)), root_inv[None] / np.sqrt(self._weights)[:, None, None],
                           TRUST_REGION * np.repeat(np.sqrt(self._weights), kernel.shape[1]), hit, pull, rows, screen, headroom)

    def prepare(self, update_times: Sequence[float]) -> None:
        """The update bases of every update time before t_h, and one solve on a copy (first calls are slow)."""
        times = [float(t) for t in update_times if t < self.plan.hit_time]
        for t in times:
            self.basis_at(t).rows.reduced(self._samples)
        if times:
            saved = (self._ctrl.copy(), self._d.copy(), self._last_active)
            self._update(times[len(times) // 2], Target(self.plan.hit_position + 1e-3 * self.plan.hit_normal, self.plan.hit_normal))
            self._ctrl, self._d, self._last_active = saved
            self._sample_values = None

    # ------------------------------------------------------------------ update
    def update(self, current_time: float, target: Target) -> UpdateResult:
        """One QP at plan time ``current_time`` [s]; see the module docstring. Then, unless :attr:`defer_background`,
        the background job (:meth:`run_background`): its time is in neither of the result's times."""
        if self._pending is not None and current_time >= self._pending[0]:
            self._samples, self._pending = self._pending[1], None
        result = self._update(current_time, target)
        if RELINEARISE_LATENCY_S is not None and result.applied and self._pending is None:
            self._request = current_time
        if not self.defer_background:
            self.run_background()
        return result

    def run_background(self) -> None:
        """The background job: the per-sample rows linearised at the current plan, if an update asked for it (used from
        :data:`RELINEARISE_LATENCY_S` after that update on); its wall time goes to :attr:`background_times_s`."""
        if self._request is None:
            return
        t0 = time.perf_counter()
        ready, samples = self._request + RELINEARISE_LATENCY_S * self.plan.time_scale, self.model.rows.linearise(self._ctrl)
        for tc, ub in self._prepared.items():
            if tc >= ready:  # the update times that will use it: their rows in the reduced coordinates
                ub.rows.reduced(samples)
        self._pending, self._request = (ready, samples), None
        self.background_times_s.append(time.perf_counter() - t0)

    def _update(self, current_time: float, target: Target) -> UpdateResult:
        t0 = time.perf_counter()
        theta, theta_dot = _chain_state(self.plan, self._ctrl, self.model.task.columns, self._basis)
        task = self.model.task.rows(theta, theta_dot, target.position, target.normal)
        zeros = np.zeros(len(self.plan.arm_columns))
        ik_time = time.perf_counter() - t0
        self.last_rounds = 0
        if task.position_error_m <= TASK_TOLERANCE[0] and task.normal_angle_rad <= TASK_TOLERANCE[1]:
            return UpdateResult(UNCHANGED, "ok", 0, "not_run", zeros, ik_time, 0.0, 0.0, self.planned())
        if task.reach_gap_m > 0.0:
            return UpdateResult("ik_out_of_reach", "out_of_reach", 0, "not_run", zeros, ik_time, 0.0, 0.0, self.planned())
        t1 = time.perf_counter()
        ub = self.basis_at(current_time)
        out = self._solve(ub, task)
        if out.y is None:
            status = out.solution.status
            return UpdateResult(f"qp_{status}", "ok", 1, status, zeros, ik_time, time.perf_counter() - t1, 0.0, self.planned())
        assert out.change is not None  # _rounds returns a step with its rows' change
        delta_theta_h, jump = self._apply(ub, out.y, out.change)
        return UpdateResult(APPLIED, "ok", 1, out.solution.status if out.exact else "partial", delta_theta_h, ik_time,
                            time.perf_counter() - t1, jump, self.planned())

    def _apply(self, ub: UpdateBasis, y: np.ndarray, change: np.ndarray) -> tuple[np.ndarray, float]:
        """Add Delta P = N K y to the plan (``change``: the candidate rows' change under y); returns the racket arm's
        Delta theta(t_h) and |Delta theta''(t_c)|."""
        ys = y.reshape(len(self._columns), -1)
        delta_p = ub.to_ctrl @ ys.T  # (n_ctrl, n_cols)
        self._ctrl[:, self._columns] += delta_p
        self._d += (ub.kernel @ ys.T).T.reshape(-1)
        if self._sample_values is not None and self._sample_values[0] is self._samples:
            self._sample_values[1][ub.rows.first:] += change[:ub.rows.n_samples]
        arm = [self._columns.index(int(c)) for c in self.plan.arm_columns]
        h = self._basis.interval(self.plan.hit_time, "hit_time")
        c = self._basis.interval(ub.current_time, "current_time")
        n = self.plan.spline.degree + 1
        delta_theta_h = self._basis.values(self.plan.hit_time, h, 0) @ delta_p[h:h + n, arm]
        jump = float(np.abs(self._basis.values(ub.current_time, c, 2) @ delta_p[c:c + n]).max())
        return delta_theta_h, jump

    def _solve(self, ub: UpdateBasis, task: TaskRows) -> StepOutcome:
        """Screen, solve, check, bring violated rows back (see the module docstring); with the task as a penalty when
        it cannot be met."""
        if self._sample_values is None or self._sample_values[0] is not self._samples:
            self._sample_values = (self._samples, self._samples.predict(self._d))
        value = ub.rows.values(self._d, self._samples, self._sample_values[1])
        need = np.minimum(value, ub.headroom) - value  # each row: a y >= need
        eq, eq_rhs, speed_row, speed_rhs = self._task_rows(ub, task)
        exact = QPData(ub.hessian, ub.pull @ self._d if CUMULATIVE else np.zeros(len(ub.hessian)), eq, eq_rhs, speed_row, speed_rhs,
                       ub.trust_radius, root_blocks=ub.root_blocks)
        active = self._first_rows(ub, value, need, exact)
        sol = QPSolution("infeasible", "not run: the last update met its task only in part", None, 0, 0.0)
        if not self._soft_first:
            tried = active.copy()  # the exact rounds add the rows their iterates violate: the soft QP starts with them
            sol, y, change = self._rounds(ub, need, tried, exact)
            if sol.status != "infeasible":
                self._soft_first = False
                return StepOutcome(sol, y, True, change)
            if self._last_qp is not None:
                self._infeasible = (self._last_qp[0], ub, self._last_qp[1])
            active = tried
        soft = replace(exact, penalty=TASK_PENALTY * self._task_scale ** 2)
        sol_soft, y_soft, change_soft = self._rounds(ub, need, active, soft)
        self._soft_first = y_soft is not None and SOFT_AFTER_PARTIAL
        return StepOutcome(sol_soft, y_soft, False, change_soft) if y_soft is not None else StepOutcome(sol, None, False)

    def _first_rows(self, ub: UpdateBasis, value: np.ndarray, need: np.ndarray, qp: QPData) -> np.ndarray:
        """The rows the first QP holds: those below their :data:`SCREEN` threshold, or (:data:`WORKING_SET`) those
        active at the previous update's optimum and those the task's own step (the optimum with no row) violates."""
        if not WORKING_SET:
            return value <= ub.screen
        h_e, h_c = ub.hessian_inverse @ qp.eq_matrix.T, ub.hessian_inverse @ qp.linear  # qp.hessian is ub.hessian
        lam = np.linalg.solve(qp.eq_matrix @ h_e, qp.eq_rhs + qp.eq_matrix @ h_c)
        y = h_e @ lam - h_c
        change = ub.rows.change(y, self._samples)
        return _most_violated(need - change, ub.screen, change < need - CHECK_TOLERANCE) | self._last_active[ub.rows.ids]

    def _rounds(self, ub: UpdateBasis, need: np.ndarray, active: np.ndarray,
                base: QPData) -> tuple[QPSolution, np.ndarray | None, np.ndarray | None]:
        """Solve ``base`` with the active rows, add the rows the solution violates, again (at most :data:`MAX_ROUNDS`);
        returns the last solution, its y and the candidate rows' change under y (None, None when there is no step)."""
        sol = QPSolution("solver_error", "not run", None, 0, 0.0)
        hint = self._last_active[ub.rows.ids]  # the rows likely to bind: a warm start for an active-set backend
        box: np.ndarray | None = None  # the trust-region bounds that bound the last round's optimum
        for _ in range(MAX_ROUNDS):
            self.last_rounds += 1
            sel = np.flatnonzero(active)
            a = ub.rows.matrix(sel, self._samples)
            movable = np.flatnonzero(np.abs(a).max(1) > MOVABLE) if a.shape[0] else np.zeros(0, int)
            rows = sel[movable]
            qp = replace(base, ineq_matrix=np.vstack([a[movable], base.ineq_matrix]), ineq_rhs=np.concatenate((need[rows], base.ineq_rhs)),
                         ineq_hint=np.concatenate((hint[rows], np.zeros(len(base.ineq_rhs), bool))), box_hint=box)
            sol = self.qp.solve(qp)
            self._last_qp = (qp, rows)
            if sol.status != "optimal" or sol.y is None:
                return sol, None, None
            change = ub.rows.change(sol.y, self._samples)
            violated = (change < need - CHECK_TOLERANCE) & ~active
            if not violated.any():
                self._remember(sol, ub, rows, len(qp.eq_rhs))
                return sol, sol.y, change
            active |= _most_violated(need - change, ub.screen, violated)
            hint = np.zeros_like(hint)
            hint[rows[self._binding(sol, len(rows), len(qp.eq_rhs))]] = True
            if sol.dual is not None:
                box = _box_signs(sol.dual, qp.n)
        return QPSolution("rows_violated", sol.solver_status, None, sol.iterations, sol.solve_time_s), None, None

    def _remember(self, sol: QPSolution, ub: UpdateBasis, rows: np.ndarray, n_eq: int) -> None:
        """Keep the ids of the rows active at this optimum (positive multipliers) for the next update's first QP."""
        if sol.dual is None:
            return
        self._last_active = np.zeros_like(self._last_active)
        self._last_active[ub.rows.ids[rows[self._binding(sol, len(rows), n_eq)]]] = True

    @staticmethod
    def _binding(sol: QPSolution, n_rows: int, n_eq: int) -> np.ndarray:
        """(n_rows,) bool: the screened rows with a positive multiplier at ``sol`` (all False without multipliers)."""
        if sol.dual is None:
            return np.zeros(n_rows, bool)
        z = sol.dual[n_eq:n_eq + n_rows]
        return z > 1e-8 * max(1.0, float(np.abs(z).max(initial=0.0)))

    @property
    def last_blockers(self) -> list[tuple[str, float]]:
        """See the class docstring: the 12 rows with the largest multipliers of the certificate."""
        if self._infeasible is None:
            return []
        qp, ub, rows = self._infeasible
        sol = BACKENDS["clarabel"]().solve(qp)
        if sol.dual is None:
            return []
        names = ["task: sweet spot x", "task: sweet spot y", "task: sweet spot z", "task: normal t1", "task: normal t2"]
        names += ub.rows.labels(rows) + ["speed at t_h"] * int(self.model.speed0 > 0.0)
        w = np.abs(sol.dual[:len(names)])
        return [(names[i], float(w[i])) for i in np.argsort(-w)[:12]]

    def _task_rows(self, ub: UpdateBasis, task: TaskRows) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """E y = e (the sweet spot and the normal) and the speed row g y >= g_0 in the reduced coordinates (none when
        the unmodified plan's racket does not move forward at t_h). g_0 = floor - speed, also where the plan is below
        the floor: the row's first-order model errs on the large partial steps (measured on paper_cwc, +x 0.22 m/s:
        14.03 -> 13.94 m/s over five partial updates with a row that only kept the speed from falling further), so
        the step brings the speed back up."""
        n_cols, f = len(self._columns), ub.kernel.shape[1]
        eq = np.zeros((5, n_cols, f))
        speed = np.zeros((n_cols, f))
        for i, c in enumerate(self._chain_pos):
            eq[:, c] = task.jacobian[:, i:i + 1] * ub.hit[0][None]
            speed[c] = task.speed_position[i] * ub.hit[0] + task.speed_velocity[i] * ub.hit[1]
        floor = SPEED_FLOOR * self.model.speed0
        keep = slice(0, 1 if self.model.speed0 > 0.0 else 0)
        return eq.reshape(5, -1), -task.residual, speed.reshape(1, -1)[keep], np.array([floor - task.speed])[keep]

    def planned(self) -> HitState:
        """The current plan's racket at t_h."""
        theta, theta_dot = _chain_state(self.plan, self._ctrl, self.model.task.columns, self._basis)
        return self.model.task.hit_state(theta, theta_dot)


def _box_signs(dual: np.ndarray, n: int) -> np.ndarray:
    """(n,) +1 / -1 where (R y)_i binds at its upper / lower trust-region bound, 0 elsewhere, from a
    :attr:`~.balance_qp.QPSolution.dual` (its last 2n entries: the rows R y <= radius, then -R y <= radius)."""
    upper, lower = dual[len(dual) - 2 * n:len(dual) - n], dual[len(dual) - n:]
    return np.sign(upper - lower).astype(int) * (np.maximum(upper, lower) > 1e-12)


def _most_violated(deficit: np.ndarray, scale: np.ndarray, violated: np.ndarray) -> np.ndarray:
    """(R',) bool: of the ``violated`` rows, the :data:`ROW_BATCH` whose ``deficit`` (requirement minus value) is
    largest over their family's ``scale`` (1 where it is 0); all of them when there are no more."""
    idx = np.flatnonzero(violated)
    if ROW_BATCH is None or len(idx) <= ROW_BATCH:
        return violated
    weight = deficit[idx] / np.where(scale[idx] > 0.0, scale[idx], 1.0)
    out = np.zeros_like(violated)
    out[idx[np.argpartition(-weight, ROW_BATCH)[:ROW_BATCH]]] = True
    return out
