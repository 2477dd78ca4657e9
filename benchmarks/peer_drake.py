"""Peer benchmark (issue 10): the offline NLP's kinematic subset in pydrake's KinematicTrajectoryOptimization beside swingopt's.

The problem (issue 10): ``offline.zmp=false offline.collision=false``, t_h fixed at 1.596 s, the soles within
1e-4, swingopt's own assembled URDF (``build_swing_model(conf.robot)``, or keypose.mcap's attachment) and key poses
(``solve_key_poses``, or keypose.mcap). Both sides run in ONE process, one after the other, timed the same way
(wall and process CPU time: one thread each, so the CPU time is the figure that other load on the machine disturbs least).

* swingopt: ``build_problem`` + the stage's ``solve`` (warm start, sole restoration, IPOPT, exchange re-solves) with
  t_h pinned by ``offline.hit_time_bounds_s = 1.596 +- 1e-9`` (IPOPT relaxes bounds by 1e-8 relative: the t_h row
  prints what the solve had). ``--hull`` lists the runs, each ``HULL[:TOL]``: the Eq. 12 rows (:data:`HULLS`,
  :func:`eq12_functionals`; ``plain``: the stage's as they are; ``bernstein``: the fix, robots/spline_hull.py,
  substituted for the joint rows of the two limit families here, stages/offline unchanged) and optionally that
  run's ``offline.optimality_tolerance``.
* Drake: 33 joints (BODY welded: every task-space quantity in the right-sole frame, equivalent to that sole fixed),
  14 control points, degree 5 (order 6), clamped uniform knots, duration 2.6 s; theta(0), theta(t_f) and zero velocity
  and acceleration at both ends, theta(t_h) = theta_h; the left sole within +-1e-4 m and +-1e-4 rad (rotation-vector
  components) of its pose in the right-sole frame at 60 times (:class:`LeftSoleBand`; ``--drake-orientation angle``:
  Drake's PositionConstraint + OrientationConstraint instead); ``AddPositionBounds`` / ``AddVelocityBounds`` (hull of
  the CLAMPED basis); cost -w n.v(t_h) + (1 - w) int |q'''(t)|^2 dt (the speed from Drake's MultibodyPlant<AutoDiffXd>,
  the jerk an exact quadratic cost). SNOPT (``--ipopt``: also Drake's IPOPT), tolerances 1e-6. Start: swingopt's own
  minimum-jerk, sole-restored warm start (its 33 joint curves, rewritten exactly in the clamped basis).

Objectives: each side's own differs (swingopt: world-frame speed, jerk of the 39 DoF, root included; Drake: speed in
the right-sole frame, jerk of the 33 joints), so every optimum is also scored by ONE evaluator (:func:`score`): all
rewritten in swingopt's unclamped basis (the same spline space; fit error printed), the speed n.v of the sweet spot
relative to the right sole (swingopt's torch kinematics), the jerk of the 33 joints, E = -w speed + (1 - w) jerk;
the 1 kHz left-sole drift relative to the right sole and the joint limits at 1 kHz. Every optimum then gets
swingopt's own objective and 1 kHz verification (Drake's with its root fitted into swingopt's basis from the right
sole) and Drake's cost and constraint check.

    OMP_NUM_THREADS=1 python benchmarks/peer_drake.py                                # swingopt plain + bernstein, Drake SNOPT
    OMP_NUM_THREADS=1 python benchmarks/peer_drake.py --hull plain,bernstein:1e-4 --repeat 3
    OMP_NUM_THREADS=1 python benchmarks/peer_drake.py --hull plain,drop_ends,clamped,bernstein,bernstein2,sampled --from-drake bernstein
    OMP_NUM_THREADS=1 python benchmarks/peer_drake.py --hull clamped,bernstein --no-drake offline.sole_band_rad=1e-4
    OMP_NUM_THREADS=1 python benchmarks/peer_drake.py --keypose runs/x/keypose.mcap --ipopt
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import time
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from typing import Any

import numpy as np
import scipy.interpolate
import torch
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import OrientationConstraint, PositionConstraint
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.planning import KinematicTrajectoryOptimization
from pydrake.solvers import IpoptSolver, SnoptSolver, SolverOptions

from swingopt.pipeline.artefacts import read_artefact
from swingopt.pipeline.config import compose
from swingopt.pipeline.registry import Registry
from swingopt.robots.assembly import SWEET_SPOT_FRAME
from swingopt.robots.bspline import UniformBSpline
from swingopt.robots.loader import SwingModel, build_swing_model
from swingopt.robots.rotations import matrix_to_rpy, rotation_log
from swingopt.robots.spline_hull import bernstein_rows
from swingopt.robots.support import SolePose
from swingopt.stages.keypose.messages import POSE_TOPIC, SUPPORT_TOPIC, KeyPose, SupportPolygon
from swingopt.stages.keypose.stage import solve_key_poses
from swingopt.stages.offline.families.limits import JointPosition, JointVelocity
from swingopt.stages.offline.problem import build_problem
from swingopt.stages.offline.speed_bound import speed_bound
from swingopt.stages.offline.stage import solve as solve_offline
from swingopt.stages.offline.verify import verify

log = logging.getLogger("swingopt")
DT = torch.float64
HIT_TIME = 1.596
"""t_h of the peer problem [s] (the paper's)."""
SOLE_BAND = 1e-4
"""Drake: the left sole's position box half-width [m] and rotation angle bound [rad] in the right-sole frame."""
N_SOLE_TIMES = 60
KINEMATIC_SUBSET = ["offline.zmp=false", "offline.collision=false", f"offline.hit_time_init_s={HIT_TIME}",
                    f"offline.hit_time_bounds_s=[{HIT_TIME - 1e-9},{HIT_TIME + 1e-9}]"]


# --------------------------------------------------------------------------------------------- inputs
@dataclass
class Inputs:
    """What both sides are built from."""

    conf: Any  # the composed, validated root config
    sm: SwingModel
    key_q: np.ndarray  # (3, 39)
    soles: dict[str, SolePose]
    source: str


def importable_registry() -> Registry:
    """The installed stages and hooks whose declarations import. Other engineers add and move stages while these
    benchmarks run; one that does not import yet (its entry point ahead of its code) is left out with a warning."""
    found: dict[str, list] = {"swingopt.stages": [], "swingopt.hooks": []}
    for group, out in found.items():
        for ep in entry_points(group=group):
            try:
                out.append(ep.load())
            except (ImportError, AttributeError) as exc:
                log.warning("registry: %s %s left out (%s)", group, ep.name, exc)
    return Registry.of(found["swingopt.stages"], found["swingopt.hooks"])


def compose_config(overrides: list[str]) -> Any:
    """The validated root config of conf/ with ``overrides`` (:func:`importable_registry`)."""
    conf, _ = compose(overrides, importable_registry())
    return conf


def load_inputs(overrides: list[str], keypose_path: str | None) -> Inputs:
    """The composed config, the assembled model and the key poses (from keypose.mcap when given)."""
    conf = compose_config(KINEMATIC_SUBSET + overrides)
    if keypose_path:
        art = read_artefact(keypose_path, "keypose")
        sm = build_swing_model(conf.robot, urdf=art.attachment("robot.urdf").decode())
        key_q = np.array([m.q for _, m in art.read(POSE_TOPIC, KeyPose)])
        sup = art.read_first(SUPPORT_TOPIC, SupportPolygon)
        feet = {"left": sup.left_sole, "right": sup.right_sole}
        soles = {s: SolePose(s, sm.desc.soles[s].frame, np.array(feet[s].xyz), feet[s].yaw_rad) for s in feet}
        return Inputs(conf, sm, key_q, soles, keypose_path)
    sm = build_swing_model(conf.robot)
    _, soles, solved = solve_key_poses(conf.keypose, sm)
    return Inputs(conf, sm, np.array([s.q for s in solved]), soles, "build_swing_model + solve_key_poses")


# --------------------------------------------------------------------------------------------- swingopt side
HULLS = ("plain", "drop_ends", "clamped", "bernstein", "bernstein2", "sampled")
"""Eq. 12 rows of the swingopt runs (one DoF's functionals of its control points, per derivative, see :func:`eq12_functionals`)."""


def eq12_functionals(spline: UniformBSpline, kind: str, derivative: int) -> tuple[np.ndarray, list[str]]:
    """(R, m) functionals whose values must lie within the limits, and their labels.

    * ``plain``: the control / difference points of the unclamped basis (Eq. 12 as stages/offline has it);
    * ``drop_ends``: the same without the first two and last two points (issue 10's experiment: NO guarantee);
    * ``clamped``: the control / derivative control points of the clamped basis over the same spline space
      (Drake's AddPositionBounds / AddVelocityBounds);
    * ``bernstein``, ``bernstein2``: the Bernstein coefficients of every piece (robots/spline_hull.py), 1 or 2
      sub-intervals per knot interval (the fix);
    * ``sampled``: the curve itself at 100 Hz (NO guarantee between samples: a reference for how much any
      sufficient condition costs).
    """
    if kind in ("plain", "drop_ends"):
        mat = spline.difference_matrix(derivative).numpy()
        idx = np.arange(mat.shape[0])
        if kind == "drop_ends":
            idx = idx[2:-2]
        return mat[idx], [f"[{i}]" for i in idx]
    if kind == "clamped":
        u, c = basis_change(spline)
        to_clamped = np.linalg.lstsq(c, u, rcond=None)[0]  # (m, m): P_clamped = T P_unclamped
        knots = clamped_knots(spline.n_ctrl, spline.degree, spline.duration)
        if derivative == 0:
            return to_clamped, [f"[c{i}]" for i in range(spline.n_ctrl)]
        units = np.eye(spline.n_ctrl)
        diff = np.stack([scipy.interpolate.BSpline(knots, e, spline.degree).derivative(1).c[: spline.n_ctrl - 1] for e in units], 1)
        return diff @ to_clamped, [f"[c'{i}]" for i in range(spline.n_ctrl - 1)]
    if kind.startswith("bernstein"):
        br = bernstein_rows(spline, derivative, 2 if kind == "bernstein2" else 1)
        return br.matrix, [f"[s{i} t={t:.3f}]" for i, t in zip(br.interval, br.times)]
    if kind == "sampled":
        t = spline.sample_times(100.0)
        return spline.basis(t, derivative).numpy(), [f"[t={v:.2f}]" for v in t.numpy()]
    raise ValueError(f"unknown hull {kind!r}, one of {HULLS}")


def set_eq12_rows(prob, kind: str) -> int:
    """Substitute the Eq. 12 rows of ``kind`` (:func:`eq12_functionals`) for the joint rows of ``prob``'s
    ``joint_position`` and ``joint_velocity`` families (their ``A x + b >= 0``, a lower and an upper row per
    functional). Rows that the boundary elimination makes constant are dropped (they hold: theta(0), theta(t_f)
    are the key poses, at rest); the root's rows (``soles=false``) are kept. Returns the number of linear rows."""
    joints = set(prob.km.joint_names)
    null, part = prob.elim.null.numpy(), prob.elim.particular.numpy()
    lim = prob.km.limits
    vel = getattr(prob.family_of(JointVelocity), "fraction", 1.0) * lim.velocity  # offline.velocity_limit_fraction
    total = 0
    for cls, deriv, lower, upper in ((JointPosition, 0, lim.lower, lim.upper), (JointVelocity, 1, -vel, vel)):
        fam = prob.family_of(cls)
        keep = [i for i, lab in enumerate(fam.labels) if lab.split("[")[0] not in joints]
        rows, offs, labels = [fam.a[i] for i in keep], [fam.b[i] for i in keep], [fam.labels[i] for i in keep]
        func, tags = eq12_functionals(prob.spline, kind, deriv)
        for j, name in enumerate(prob.km.joint_names):
            k = 6 + j
            mat, off = func @ null, func @ part[:, k]
            for i in range(len(off)):
                if np.abs(mat[i]).max() < 1e-9 * np.abs(func[i]).max():
                    assert lower[j] - 1e-9 <= off[i] <= upper[j] + 1e-9, f"{name}: a key pose is outside its limits"
                    continue
                row = np.zeros(prob.n_x)
                row[k : prob.nz : prob.K] = mat[i]
                rows += [row, -row]
                offs += [off[i] - lower[j], upper[j] - off[i]]
                labels += [f"{name}{tags[i]} lower", f"{name}{tags[i]} upper"]
        fam.a, fam.b, fam.labels = np.array(rows), np.array(offs), labels
        total += len(offs)
    return total


@dataclass
class Outcome:
    """One solve: joint control points in swingopt's basis, its own objective, timing and status."""

    name: str
    p_joints: np.ndarray  # (m, 33) in swingopt's unclamped basis
    hit_time: float
    own_objective: float
    own_objective_note: str
    wall_s: float
    status: str
    cpu_s: float = float("nan")  # process CPU time of the solve [s] (one thread: robust to other load on the machine)
    x_swingopt: np.ndarray | None = None  # x of swingopt's problem (Drake: root fitted)
    extra: dict = field(default_factory=dict)


def swingopt_problem(inp: Inputs, hull: str):
    """swingopt's kinematic-subset problem with the Eq. 12 rows of ``hull`` (:data:`HULLS`; ``plain``: as built)."""
    prob = build_problem(inp.sm, inp.key_q, inp.soles, inp.conf.offline)
    if hull != "plain":
        set_eq12_rows(prob, hull)
    return prob


def run_swingopt(inp: Inputs, spec: str, x0: np.ndarray | None = None, name: str | None = None) -> Outcome:
    """``solve_offline`` on the kinematic subset (t_h pinned). ``spec``: a hull of :data:`HULLS`, optionally
    ``:TOL`` for that run's ``offline.optimality_tolerance``; ``x0`` replaces the minimum-jerk warm start."""
    hull, _, tol = spec.partition(":")
    off = dataclasses.replace(inp.conf.offline, optimality_tolerance=float(tol)) if tol else inp.conf.offline
    prob = swingopt_problem(inp, hull)
    if x0 is not None:
        use_start(prob, x0)
    n_lin = sum(len(f.b) for f in (prob.family_of(JointPosition), prob.family_of(JointVelocity)))
    t0, c0 = time.perf_counter(), time.process_time()
    solution = solve_offline(prob, off, log)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    x, results = solution.x, solution.results
    _, t_h = prob.unpack(x)
    status = "; ".join(f"{r.solver}: {r.status}" for r in results)
    evals = sum(r.n_jac for r in results)
    split = f"evaluations {sum(r.fun_time_s + r.jac_time_s for r in results):.1f} s of {sum(r.wall_time_s for r in results):.1f} s"
    return Outcome(name or f"swingopt {spec}", prob.control_points(x).numpy()[:, 6:], float(t_h), prob.objective_value(x),
                   "-w v + (1-w) jerk(39 DoF)", wall, f"{status}; {len(results)} solve(s), {evals} evals ({split}), {n_lin} linear rows",
                   cpu, np.asarray(x, float), {"problem": prob})


def use_start(prob, x0: np.ndarray) -> None:
    """Make the stage's solve start from ``x0``: ``SwingProblem.start`` takes ``warm_start`` (then each family's start:
    the soles restored)."""
    start = np.array(x0, float)

    def warm_start(_hit_time: float) -> np.ndarray:
        return start.copy()

    prob.warm_start = warm_start


# --------------------------------------------------------------------------------------------- Drake side
def drake_plant(urdf: str, root_link: str) -> MultibodyPlant:
    """The assembled URDF in a MultibodyPlant (no SceneGraph: geometry is skipped) with ``root_link`` welded."""
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModelsFromString(urdf, "urdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(root_link))
    plant.Finalize()
    return plant


class HitSpeedCost:
    """-w n.v of the sweet spot at t_h, relative to and expressed in the right-sole frame, on the control points
    active at s_h = t_h / T (Drake's MultibodyPlant<AutoDiffXd>: derivatives in (q, v), chained through the basis)."""

    def __init__(self, plant: MultibodyPlant, b0: np.ndarray, b1: np.ndarray, weight: float, right_sole: str) -> None:
        self.plant = plant.ToAutoDiffXd()
        self.ctx = self.plant.CreateDefaultContext()
        self.b0, self.b1 = b0, b1  # the basis and its time derivative at t_h (active columns)
        self.weight = weight
        self.ss, self.rs = self.plant.GetFrameByName(SWEET_SPOT_FRAME), self.plant.GetFrameByName(right_sole)
        self.n = plant.num_positions()

    def speed_and_gradient(self, xv: np.ndarray) -> tuple[float, np.ndarray]:
        """n.v (m/s) and its gradient w.r.t. the bound variables (n_joints * n_active,), row-major (joint, point)."""
        c = xv.reshape(self.n, -1)
        q, v = c @ self.b0, c @ self.b1
        eye = np.eye(2 * self.n)
        q_ad = InitializeAutoDiff(q.reshape(-1, 1), eye[: self.n])
        v_ad = InitializeAutoDiff(v.reshape(-1, 1), eye[self.n :])
        self.plant.SetPositions(self.ctx, q_ad.reshape(-1))
        self.plant.SetVelocities(self.ctx, v_ad.reshape(-1))
        vel = self.ss.CalcSpatialVelocity(self.ctx, self.rs, self.rs).translational()
        normal = self.ss.CalcPose(self.ctx, self.rs).rotation().matrix()[:, 2]
        speed = normal @ vel
        g = ExtractGradient(np.array([speed])).reshape(-1)  # (2 n,)
        grad = np.outer(g[: self.n], self.b0) + np.outer(g[self.n :], self.b1)
        return float(ExtractValue(np.array([speed])).item()), grad.reshape(-1)

    def __call__(self, x):
        if x.dtype == object:
            xv, dx = ExtractValue(x).reshape(-1), ExtractGradient(x)
            s, g = self.speed_and_gradient(xv)
            return InitializeAutoDiff(np.array([-self.weight * s]), ((-self.weight * g) @ dx).reshape(1, -1))[0, 0]
        return -self.weight * self.speed_and_gradient(np.asarray(x, float))[0]


class LeftSoleBand:
    """The left sole's pose in the right-sole frame minus its target at every sole time, as ONE constraint on all control
    points (n_times * 6 rows, sparsity pattern set): per time the position [m] and the vee of the skew part of
    E = R_target^T R [rad] (= sin(angle) axis).

    Values and the exact Jacobian from Drake's MultibodyPlant<double>: d p = J_v dq and
    d vee(E) = 0.5 (tr(E) I - E) R_target^T J_w dq (J: the left sole's spatial-velocity Jacobian in the right-sole frame),
    chained through the clamped basis (q(t_k) = P b_k, P (n, m) the control points)."""

    def __init__(self, plant: MultibodyPlant, basis: np.ndarray, target: RigidTransform, right_sole: str, left_sole: str) -> None:
        self.plant, self.ctx = plant, plant.CreateDefaultContext()
        self.basis, self.n = basis, plant.num_positions()  # basis (n_times, m)
        self.p_t, self.r_t = target.translation(), target.rotation().matrix()
        self.rs, self.ls = plant.GetFrameByName(right_sole), plant.GetFrameByName(left_sole)
        self.active = [np.flatnonzero(row > 0) for row in basis]

    def pattern(self) -> list[tuple[int, int]]:
        """(row, variable) of the structural non-zeros; variables ordered like ``control_points().reshape(-1)``."""
        m = self.basis.shape[1]
        return [(6 * k + r, j * m + i) for k, act in enumerate(self.active) for r in range(6) for j in range(self.n) for i in act]

    def value_and_gradient(self, xv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c = xv.reshape(self.n, -1)
        vals, jac = np.zeros(6 * len(self.basis)), np.zeros((6 * len(self.basis), xv.size))
        for k, b in enumerate(self.basis):
            self.plant.SetPositions(self.ctx, c @ b)
            pose = self.ls.CalcPose(self.ctx, self.rs)
            e = self.r_t.T @ pose.rotation().matrix()
            vee = 0.5 * np.array([e[2, 1] - e[1, 2], e[0, 2] - e[2, 0], e[1, 0] - e[0, 1]])
            vals[6 * k : 6 * k + 6] = np.r_[pose.translation() - self.p_t, vee]
            j6 = self.plant.CalcJacobianSpatialVelocity(self.ctx, JacobianWrtVariable.kQDot, self.ls, np.zeros(3), self.rs, self.rs)
            g = np.r_[j6[3:], 0.5 * (np.trace(e) * np.eye(3) - e) @ self.r_t.T @ j6[:3]]  # (6, n)
            jac[6 * k : 6 * k + 6] = (g[:, :, None] * b[None, None, :]).reshape(6, -1)
        return vals, jac

    def __call__(self, x):
        if x.dtype == object:
            xv, dx = ExtractValue(x).reshape(-1), ExtractGradient(x)
            v, g = self.value_and_gradient(xv)
            if not (dx.shape[0] == dx.shape[1] and np.array_equal(dx, np.eye(dx.shape[0]))):
                g = g @ dx
            return InitializeAutoDiff(v, g).reshape(-1)
        return self.value_and_gradient(np.asarray(x, float))[0]


def clamped_knots(n_ctrl: int, degree: int, duration: float) -> np.ndarray:
    """Drake's kClampedUniform knots (order degree + 1) scaled to [0, duration]."""
    inner = np.linspace(0.0, 1.0, n_ctrl - degree + 1)
    return duration * np.r_[np.zeros(degree), inner, np.ones(degree)]


def basis_change(spline: UniformBSpline) -> tuple[np.ndarray, np.ndarray]:
    """(U, C): swingopt's unclamped and the clamped basis at Gauss points of every interval, (N, m) each;
    P_unclamped = lstsq(U, C P_clamped) (the same spline space on [0, t_f])."""
    x, _ = np.polynomial.legendre.leggauss(spline.degree + 1)
    t = ((np.arange(spline.n_intervals)[:, None] + (x[None] + 1) / 2) * spline.spacing).reshape(-1)
    u = spline.basis(torch.as_tensor(t, dtype=DT)).numpy()
    c = scipy.interpolate.BSpline.design_matrix(t, clamped_knots(spline.n_ctrl, spline.degree, spline.duration), spline.degree).toarray()
    return u, c


def jerk_gram_clamped(spline: UniformBSpline) -> np.ndarray:
    """Gram matrix G (m, m) of the clamped basis' third time derivative: int |q'''|^2 dt = sum_j P_j G P_j (exact quadrature)."""
    knots = clamped_knots(spline.n_ctrl, spline.degree, spline.duration)
    x, w = np.polynomial.legendre.leggauss(spline.degree)
    h = spline.spacing
    t = ((np.arange(spline.n_intervals)[:, None] + (x[None] + 1) / 2) * h).reshape(-1)
    wt = np.tile(w * h / 2, spline.n_intervals)
    b3 = np.stack([scipy.interpolate.BSpline(knots, e, spline.degree).derivative(3)(t) for e in np.eye(spline.n_ctrl)], 1)
    return b3.T @ (wt[:, None] * b3)


@dataclass
class DrakeProblem:
    kto: KinematicTrajectoryOptimization
    plant: MultibodyPlant
    context: object
    order: np.ndarray  # swingopt joint j -> Drake position index
    constraints: list


def drake_problem(inp: Inputs, spline: UniformBSpline, p0_joints: np.ndarray, orientation: str = "box") -> DrakeProblem:
    """The KinematicTrajectoryOptimization of issue 10, started from ``p0_joints`` (m, 33) in swingopt's basis.

    ``orientation``: ``box`` (default): the left sole's position and rotation-vector components (vee of the
    skew part of R_target^T R) within +-1e-4 in the right-sole frame (:class:`LeftSoleResidual`); ``angle``: Drake's
    PositionConstraint + OrientationConstraint (angle <= 1e-4 rad: its gradient vanishes at zero angle, SNOPT stalls)."""
    sm, off = inp.sm, inp.conf.offline
    plant = drake_plant(sm.urdf, sm.desc.root_link)
    ctx = plant.CreateDefaultContext()
    km = sm.kinematics
    order = np.array([plant.GetJointByName(name).position_start() for name in km.joint_names])
    perm = np.argsort(order)  # Drake position index -> swingopt joint
    n, m, tf = len(order), off.n_ctrl, off.duration_s
    kto = KinematicTrajectoryOptimization(n, m, off.degree + 1, tf)
    prog = kto.get_mutable_prog()
    kto.AddDurationConstraint(tf, tf)
    key = inp.key_q[:, 6:][:, perm]  # (3, n) in Drake order
    zero = np.zeros(n)
    for s, pose in ((0.0, key[0]), (1.0, key[2])):
        kto.AddPathPositionConstraint(pose, pose, s)
        kto.AddPathVelocityConstraint(zero, zero, s)
        kto.AddPathAccelerationConstraint(zero, zero, s)
    s_h = HIT_TIME / tf
    kto.AddPathPositionConstraint(key[1], key[1], s_h)
    lim = km.limits
    kto.AddPositionBounds(lim.lower[perm], lim.upper[perm])
    kto.AddVelocityBounds(-lim.velocity[perm], lim.velocity[perm])
    rs, ls = inp.soles["right"], inp.soles["left"]
    x_rl = RigidTransform(RotationMatrix(rs.rotation), rs.position).inverse() @ RigidTransform(RotationMatrix(ls.rotation), ls.position)
    knots = clamped_knots(m, off.degree, tf)
    cp = kto.control_points()
    cons = []
    times = np.linspace(0.0, 1.0, N_SOLE_TIMES)
    if orientation == "angle":  # Drake's own constraints: a box on the position, the rotation angle <= bound
        f_rs, f_ls = plant.GetFrameByName(rs.frame), plant.GetFrameByName(ls.frame)
        for s in times:
            pc = PositionConstraint(plant, f_rs, x_rl.translation() - SOLE_BAND, x_rl.translation() + SOLE_BAND, f_ls, np.zeros(3), ctx)
            oc = OrientationConstraint(plant, f_rs, x_rl.rotation(), f_ls, RotationMatrix(), SOLE_BAND, ctx)
            cons += [kto.AddPathPositionConstraint(pc, s), kto.AddPathPositionConstraint(oc, s)]
    else:
        basis = scipy.interpolate.BSpline.design_matrix(times * tf, knots, off.degree).toarray()
        band = LeftSoleBand(plant, basis, x_rl, rs.frame, ls.frame)
        rows = 6 * N_SOLE_TIMES
        cons.append(prog.AddConstraint(band, np.full(rows, -SOLE_BAND), np.full(rows, SOLE_BAND), cp.reshape(-1), "left_sole"))
        cons[-1].evaluator().SetGradientSparsityPattern(band.pattern())
    # cost: the speed at t_h on the active control points, and the exact jerk integral per joint
    active = np.flatnonzero(np.abs(scipy.interpolate.BSpline.design_matrix([HIT_TIME], knots, off.degree).toarray()[0]) > 0)
    b0 = scipy.interpolate.BSpline.design_matrix([HIT_TIME], knots, off.degree).toarray()[0, active]
    b1 = np.array([scipy.interpolate.BSpline(knots, e, off.degree).derivative(1)(HIT_TIME) for e in np.eye(m)])[active]  # d/dt
    prog.AddCost(HitSpeedCost(plant, b0, b1, off.weight, rs.frame), cp[:, active].reshape(-1))
    gram = jerk_gram_clamped(UniformBSpline(m, off.degree, tf))
    for j in range(n):
        prog.AddQuadraticCost(2.0 * (1.0 - off.weight) * gram, np.zeros(m), cp[j], is_convex=True)
    u, c = basis_change(UniformBSpline(m, off.degree, tf))
    p0_clamped = np.linalg.lstsq(c, u @ p0_joints, rcond=None)[0]  # (m, 33) swingopt order
    prog.SetInitialGuess(cp, p0_clamped[:, perm].T)
    prog.SetInitialGuess(kto.duration(), tf)
    return DrakeProblem(kto, plant, ctx, order, cons)


def run_drake(inp: Inputs, spline: UniformBSpline, p0_joints: np.ndarray, solver: str, orientation: str = "box") -> Outcome:
    """Build and solve the Drake problem; the optimum rewritten in swingopt's basis (fit error in ``extra``)."""
    t0 = time.perf_counter()
    dp = drake_problem(inp, spline, p0_joints, orientation)
    build = time.perf_counter() - t0
    opts = SolverOptions()
    slv: SnoptSolver | IpoptSolver
    if solver == "snopt":
        slv = SnoptSolver()
        n_vars = dp.kto.prog().num_vars()
        for k, v in {"Major feasibility tolerance": 1e-6, "Major optimality tolerance": 1e-6, "Major iterations limit": 1000,
                     "Iterations limit": 1000000, "Superbasics limit": n_vars + 1}.items():
            opts.SetOption(slv.solver_id(), k, v)
    else:
        slv = IpoptSolver()
        for k, v in {"tol": 1e-6, "constr_viol_tol": 1e-6, "print_level": 0}.items():
            opts.SetOption(slv.solver_id(), k, v)
    t1, c1 = time.perf_counter(), time.process_time()
    res = slv.Solve(dp.kto.prog(), None, opts)
    wall, cpu = time.perf_counter() - t1, time.process_time() - c1
    pc = res.GetSolution(dp.kto.control_points())  # (33 Drake order, m)
    u, c = basis_change(spline)
    p_clamped = pc.T[:, dp.order]  # (m, 33) swingopt order
    p_joints, *_ = np.linalg.lstsq(u, c @ p_clamped, rcond=None)
    fit = float(np.abs(u @ p_joints - c @ p_clamped).max())
    details = res.get_solver_details()
    status = f"{res.get_solution_result()} (info {getattr(details, 'info', getattr(details, 'status', '?'))})"
    return Outcome(f"Drake {solver}", p_joints, HIT_TIME, float(res.get_optimal_cost()), "-w v + (1-w) jerk(33 joints)", wall,
                   f"{status}; build {build:.1f} s", cpu, None, {"fit_error_rad": fit, "drake": dp, "result": res, "p_clamped": p_clamped})


# --------------------------------------------------------------------------------------------- one evaluator
def score(inp: Inputs, spline: UniformBSpline, p_joints: np.ndarray, hit_time: float, rate_hz: float = 1000.0) -> dict:
    """Scores of a joint trajectory (m, 33) in swingopt's basis, independent of the root and of the solver:
    speed n.v of the sweet spot relative to the right sole at t_h [m/s], jerk of the 33 joints, E, the 1 kHz left-sole
    drift relative to the right sole [m, rad], and the 1 kHz joint-limit margins (min over joints and time)."""
    km, w = inp.sm.kinematics, inp.conf.offline.weight
    rs, ls = inp.soles["right"], inp.soles["left"]
    p = torch.as_tensor(p_joints, dtype=DT)
    t = spline.sample_times(rate_hz)
    q = torch.cat([torch.zeros(len(t), 6, dtype=DT), spline.evaluate(p, t)], 1)
    qd = spline.evaluate(p, t, 1).numpy()
    th = torch.tensor([hit_time], dtype=DT)
    qh = torch.cat([torch.zeros(1, 6, dtype=DT), spline.evaluate(p, th)], 1)
    vh = torch.cat([torch.zeros(1, 6, dtype=DT), spline.evaluate(p, th, 1)], 1)
    with torch.no_grad():
        frames = km.jacobian_frames([SWEET_SPOT_FRAME, rs.frame])
        poses = km.link_poses(qh, frames)
        j_ss, j_rs = km.jacobian(qh, SWEET_SPOT_FRAME, poses=poses)[0], km.jacobian(qh, rs.frame, poses=poses)[0]
        v_ss, tw_rs = j_ss[:3] @ vh[0], j_rs @ vh[0]
        lever = poses[SWEET_SPOT_FRAME][0, :3, 3] - poses[rs.frame][0, :3, 3]
        v_rel = v_ss - tw_rs[:3] - torch.linalg.cross(tw_rs[3:], lever)
        speed = float(poses[SWEET_SPOT_FRAME][0, :3, 2] @ v_rel)
        dense = km.link_poses(q, [rs.frame, ls.frame])
        rel = torch.linalg.inv(dense[rs.frame]) @ dense[ls.frame]
    target = np.linalg.inv(_pose(rs)) @ _pose(ls)
    drift_p = float(np.linalg.norm(rel[:, :3, 3].numpy() - target[:3, 3], axis=1).max())
    drift_r = float(rotation_log(rel[:, :3, :3] @ torch.as_tensor(target[:3, :3]).T).norm(dim=1).max())
    jerk = float(torch.einsum("ik,ij,jk->", p, spline.jerk_gram(), p))
    qj = q[:, 6:].numpy()
    lim = km.limits
    hit_err = float(np.abs(qh[0, 6:].numpy() - inp.key_q[1, 6:]).max())
    return {"speed": speed, "jerk": jerk, "E": -w * speed + (1 - w) * jerk, "drift_rel_m": drift_p, "drift_rel_rad": drift_r,
            "pos_margin": float(np.minimum(qj - lim.lower, lim.upper - qj).min()), "vel_ratio": float((np.abs(qd) / lim.velocity).max()),
            "hit_err": hit_err}


def _pose(sp: SolePose) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = sp.rotation, sp.position
    return out


def root_from_right_sole(inp: Inputs, prob, p_joints: np.ndarray, hit_time: float) -> np.ndarray:
    """x of swingopt's problem for a joint trajectory: the root (BODY) placed so that the right sole stays at its pose,
    sampled at 1 kHz and fitted into swingopt's basis under the boundary conditions (least squares on Z)."""
    km, rs = inp.sm.kinematics, inp.soles["right"]
    t = prob.spline.sample_times(1000.0)
    q = torch.cat([torch.zeros(len(t), 6, dtype=DT), prob.spline.evaluate(torch.as_tensor(p_joints, dtype=DT), t)], 1)
    with torch.no_grad():
        body_rs = km.link_poses(q, [rs.frame])[rs.frame].numpy()
    world_body = _pose(rs)[None] @ np.linalg.inv(body_rs)
    root = np.c_[world_body[:, :3, 3], matrix_to_rpy(world_body[:, :3, :3])]  # (T, 6)
    b = prob.spline.basis(t).numpy()
    null, part = prob.elim.null.numpy(), prob.elim.particular.numpy()
    p = part.copy()
    p[:, 6:] = p_joints
    for k in range(6):
        z, *_ = np.linalg.lstsq(b @ null, root[:, k] - b @ part[:, k], rcond=None)
        p[:, k] = part[:, k] + null @ z
    return prob.pack(torch.as_tensor(p), hit_time)


# --------------------------------------------------------------------------------------------- report
def hull_excess(prob, x: np.ndarray) -> tuple[float, str]:
    """Largest violation of ``prob``'s linear rows at x (its Eq. 12 rows: >= 0 is satisfied) and where."""
    fams = prob.linear(x)
    v = np.concatenate([f.values for f in fams])
    where = [f"{f.name} {lab}" for f in fams for lab in f.labels]
    i = int(np.argmin(v))
    return float(-v[i]), where[i]


def print_table(inp: Inputs, spline: UniformBSpline, outs: list[Outcome], ref_prob) -> None:
    """The side-by-side table: each solve's own objective, the one evaluator's scores, time, drift, margins."""
    rows = {o.name: score(inp, spline, o.p_joints, o.hit_time) for o in outs}
    base = outs[-1].wall_s  # the last column (Drake SNOPT when it ran) is the time reference
    print("\n=== side by side (one evaluator: swingopt kinematics, joints only, right-sole frame; 1 kHz checks) ===")
    width = max(22, *(len(o.name) + 2 for o in outs))
    print(f"{'':38s}" + "".join(f"{o.name:>{width}s}" for o in outs))
    lines = [
        ("own objective", lambda o, s: f"{o.own_objective:+.4f}"),
        ("  (normalisation)", lambda o, s: o.own_objective_note[-18:]),
        ("E = -w v_rel + (1-w) jerk(33 joints)", lambda o, s: f"{s['E']:+.4f}"),
        ("speed at t_h rel. right sole [m/s]", lambda o, s: f"{s['speed']:.3f}"),
        ("jerk integral, 33 joints", lambda o, s: f"{s['jerk']:.0f}"),
        ("t_h [s]", lambda o, s: f"{o.hit_time:.9f}"),
        ("solve wall time [s]", lambda o, s: f"{o.wall_s:.1f}"),
        (f"  wall / {outs[-1].name}", lambda o, s: f"{o.wall_s / base:.2f}"),
        ("solve CPU time [s]", lambda o, s: f"{o.cpu_s:.1f}"),
        (f"  CPU / {outs[-1].name}", lambda o, s: f"{o.cpu_s / outs[-1].cpu_s:.2f}"),
        ("left sole rel. right, 1 kHz [mm]", lambda o, s: f"{1e3 * s['drift_rel_m']:.3f}"),
        ("  rotation [mrad]", lambda o, s: f"{1e3 * s['drift_rel_rad']:.3f}"),
        ("min joint position margin [rad]", lambda o, s: f"{s['pos_margin']:.2e}"),
        ("max |qdot| / limit", lambda o, s: f"{s['vel_ratio']:.4f}"),
        ("max |theta(t_h) - theta_h| [rad]", lambda o, s: f"{s['hit_err']:.1e}"),
    ]
    for label, fn in lines:
        print(f"{label:38s}" + "".join(f"{fn(o, rows[o.name]):>{width}s}" for o in outs))
    for o in outs:
        reps = o.extra.get("walls", [])
        times = f"; wall / CPU times {', '.join(f'{w:.1f}/{c:.1f}' for w, c in zip(reps, o.extra['cpus']))} s" if len(reps) > 1 else ""
        print(f"  {o.name}: {o.status}{times}")
    print("\n=== swingopt's own view of every optimum (root fitted for Drake's; today's plain rows of Eq. 12) ===")
    for o in outs:
        x = o.x_swingopt if o.x_swingopt is not None else root_from_right_sole(inp, ref_prob, o.p_joints, o.hit_time)
        o.x_swingopt = x
        margins = {m.name: m for m in verify(ref_prob.families, ref_prob.dense_swing(x, inp.conf.offline.verify_rate_hz))}
        excess, where = hull_excess(ref_prob, x)
        drift = 1e3 * (inp.conf.offline.max_sole_drift_m - margins["sole_position"].worst_margin)
        print(f"{o.name:22s} swingopt objective {ref_prob.objective_value(x):+.4f}  world sole drift {drift:.3f} mm"
              f"  joint pos/vel 1 kHz margin {margins['joint_position'].worst_margin:.2e} / {margins['joint_velocity'].worst_margin:.2e}"
              f"  plain Eq. 12 rows violated by {excess:.3g} ({where})")
    drake = [o for o in outs if o.name.startswith("Drake")]
    if drake:
        dp = drake[0].extra["drake"]
        prog = dp.kto.prog()
        u, c = basis_change(spline)
        print(f"\n=== Drake's own view (cost and constraints of {drake[0].name}'s program; "
              f"fit error of Drake's optimum {drake[0].extra['fit_error_rad']:.1e} rad) ===")
        for o in outs:
            pc, *_ = np.linalg.lstsq(c, u @ o.p_joints, rcond=None)
            vals = np.zeros(prog.num_vars())
            prog.SetDecisionVariableValueInVector(dp.kto.control_points(), pc[:, np.argsort(dp.order)].T, vals)
            prog.SetDecisionVariableValueInVector(np.array([dp.kto.duration()]), np.array([inp.conf.offline.duration_s]), vals)
            cost = sum(float(prog.EvalBinding(b, vals)[0]) for b in prog.GetAllCosts())
            viol = max(_violation(prog, b, vals) for b in prog.GetAllConstraints())
            print(f"{o.name:22s} Drake cost {cost:+.4f}  worst Drake constraint violation {viol:.2e}")


def merge_repeats(before: list[Outcome], now: list[Outcome]) -> list[Outcome]:
    """The outcomes of this repetition with the median wall / CPU time over all repetitions so far."""
    if not before:
        for o in now:
            o.extra["walls"], o.extra["cpus"] = [o.wall_s], [o.cpu_s]
        return now
    for old, o in zip(before, now):
        if abs(old.own_objective - o.own_objective) > 1e-9 * max(1.0, abs(o.own_objective)):
            print(f"  note: {o.name} reached {o.own_objective:+.6f} in this repetition, {old.own_objective:+.6f} before")
        o.extra["walls"], o.extra["cpus"] = old.extra["walls"] + [o.wall_s], old.extra["cpus"] + [o.cpu_s]
        o.wall_s, o.cpu_s = float(np.median(o.extra["walls"])), float(np.median(o.extra["cpus"]))
    return now


def _violation(prog, binding, vals) -> float:
    v = prog.EvalBinding(binding, vals)
    c = binding.evaluator()
    return float(max(0.0, np.max(c.lower_bound() - v, initial=0.0), np.max(v - c.upper_bound(), initial=0.0)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--hull", default="plain,bernstein", help=f"swingopt runs (minimum-jerk start), comma list of {', '.join(HULLS)}")
    ap.add_argument("--from-drake", default="", help="swingopt runs started from Drake SNOPT's optimum (root fitted): comma list of hulls")
    ap.add_argument("--from-plain", default="", help="swingopt runs started from the first swingopt run's optimum: comma list of hulls")
    ap.add_argument("--ipopt", action="store_true", help="also Drake's IPOPT (about 100 s)")
    ap.add_argument("--no-drake", action="store_true")
    ap.add_argument("--drake-orientation", default="box", choices=["box", "angle"], help="the left sole's rotation rows (drake_problem)")
    ap.add_argument("--keypose", default=None, help="keypose.mcap to read the URDF, key poses and soles from")
    ap.add_argument("--repeat", type=int, default=1, help="run every solve this often (interleaved); times: the median")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("overrides", nargs="*", help="extra config overrides (e.g. offline.sole_band_rad=1e-4)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(message)s")
    inp = load_inputs(args.overrides, args.keypose)
    off = inp.conf.offline
    print(f"inputs: {inp.source}; kinematic subset: zmp={off.zmp} collision={off.collision} t_h={HIT_TIME} band {off.sole_band_m:g} m / "
          f"{off.sole_band_rad:g} rad at {off.grid_rate_hz:g} Hz; solver {off.solver}, refine {off.refine_solver}; "
          f"torch threads {torch.get_num_threads()}")
    ref = swingopt_problem(inp, "plain")
    start = ref.start(HIT_TIME, log)
    bound = speed_bound(inp.sm, inp.key_q[1], [sp.frame for sp in inp.soles.values()])
    print(f"kinematic speed bound at theta_h (LP: soles still, |qdot_j| <= v_j): {bound.speed:.3f} m/s")
    outs, drakes = [], []
    for rep in range(args.repeat):
        sw, dr = [], []
        for spec in [h for h in args.hull.split(",") if h]:
            print(f"[{rep + 1}/{args.repeat}] running swingopt ({spec}) ...", flush=True)
            sw.append(run_swingopt(inp, spec))
            print(f"  {sw[-1].wall_s:.1f} s wall, {sw[-1].cpu_s:.1f} s CPU, own objective {sw[-1].own_objective:+.4f}", flush=True)
        for solver in [] if args.no_drake else ["snopt"] + (["ipopt"] if args.ipopt else []):
            print(f"[{rep + 1}/{args.repeat}] running Drake {solver} ...", flush=True)
            dr.append(run_drake(inp, ref.spline, ref.control_points(start).numpy()[:, 6:], solver, args.drake_orientation))
            print(f"  {dr[-1].wall_s:.1f} s wall, {dr[-1].cpu_s:.1f} s CPU, own objective {dr[-1].own_objective:+.4f}", flush=True)
        for spec in [h for h in args.from_drake.split(",") if h and dr]:
            print(f"[{rep + 1}/{args.repeat}] running swingopt ({spec}) from Drake's optimum ...", flush=True)
            x0 = root_from_right_sole(inp, ref, dr[0].p_joints, HIT_TIME)
            sw.append(run_swingopt(inp, spec, x0=x0, name=f"swingopt {spec} <- Drake"))
            print(f"  {sw[-1].wall_s:.1f} s, own objective {sw[-1].own_objective:+.4f}", flush=True)
        for spec in [h for h in args.from_plain.split(",") if h and sw]:
            print(f"[{rep + 1}/{args.repeat}] running swingopt ({spec}) from {sw[0].name}'s optimum ...", flush=True)
            sw.append(run_swingopt(inp, spec, x0=sw[0].x_swingopt, name=f"swingopt {spec} <- {sw[0].name.split()[-1]}"))
            print(f"  {sw[-1].wall_s:.1f} s, own objective {sw[-1].own_objective:+.4f}", flush=True)
        outs, drakes = merge_repeats(outs, sw), merge_repeats(drakes, dr)
    print_table(inp, ref.spline, outs + drakes, ref)


if __name__ == "__main__":
    main()
