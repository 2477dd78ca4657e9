"""Latency of online modification's numerical core: hitting-pose IK (Eq. 16) and trajectory QP (Eqs. 17-19).

Run from the repository root: ``python benchmarks/online_update.py [--offline PATH] [--tight] [--quick]``.

Emulates the paper's sweep (Sec. V): the target sweet-spot position moves at a constant
velocity, ``r(t_c) = r_0 + dr * t_c`` with r_0 the planned sweet spot at t_h, for
``dr = (0, 0, -0.2)``, ``(+0.05, 0, 0)`` and ``(-0.05, 0, 0)`` m/s, updated every
``dt = 0.065 s`` (and 5 ms) from t_c = 0 to 1.43 s (at most t_h - 0.1 s). Each update runs
the steps of :func:`default_steps` in order and times each call:

* ``ik``: theta_h^ref from the previous theta_h^ref (warm start), the face normal kept;
* ``qp[<backend>/<batching>]``: Delta theta_h = theta_h^ref - theta(t_h) of that step's own
  plan, then Eqs. 17-19 applied to it cumulatively (each QP step keeps its own plan).

Printed per sweep and step: calls, p50 / p99 / max wall-clock latency [us] of the whole
call, the p50 / p99 of the thread's CPU time per call [us] (wall p99 far above CPU p99:
the process was preempted by other load; both high: garbage collection or solver work),
the number of results that were not ok, and per sweep the ratio of each QP's p50 to the
first QP variant's (direct-Clarabel block by default; ``--qp`` picks the variants). A
final block checks the end of the sweep: the sweet spot of the modified plan at t_h
against the last target, the largest difference point of the arm relative to its limit
(Eq. 19), the largest reference-acceleration jump at t_c, and how much the modification
moved theta and theta' at t_f.

The swing: by default the minimum-jerk B-spline through the Table I key poses (config
``keypose.angles_deg``, root standing at the robot's initial height, t_h = 1.596 s, the
paper's); ``--offline PATH`` reads ``/offline/spline`` of an offline artefact instead
(an optimal swing runs at its velocity limits, where Eq. 19 binds). ``--tight`` sets the
arm's velocity limits to 1.02 x the plan's largest |q_i| per joint, so that Eq. 19 binds
on the minimum-jerk swing too.

To add a step (the reference update, a simulator step ...), append an object with a
``name`` and ``__call__(state) -> bool`` (ok) to the list :func:`default_steps` returns;
:class:`SweepState` carries what the steps share.
"""

from __future__ import annotations

import argparse
import gc
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import torch

if TYPE_CHECKING:
    from swingopt.robots.bspline import UniformBSpline
    from swingopt.robots.model import RobotModel

DIRECTIONS = {"-z 0.2": (0.0, 0.0, -0.2), "+x 0.05": (0.05, 0.0, 0.0), "-x 0.05": (-0.05, 0.0, 0.0)}
"""Target velocities dr [m/s] of the paper's sweep."""

PAPER_HIT_TIME_S = 1.596
LAST_UPDATE_S = 1.43
QP_VARIANTS = (("clarabel", "block"), ("clarabel", "per_joint"), ("cvxpy", "block"), ("cvxpy", "per_joint"))


# ---------------------------------------------------------------------- scenario
@dataclass(frozen=True)
class Scenario:
    """The swing and the models the sweep needs.

    Attributes:
        spline: the swing's B-spline.
        ctrl: (n_ctrl, n_dof) control points of every DoF.
        hit_time: t_h [s].
        arm_columns: columns of ``ctrl`` of the racket-arm joints.
        velocity_limits: (8,) arm |velocity| limits used by the QP [rad/s].
        lower, upper: (8,) arm joint position limits [rad].
        model: the robot kinematics.
        arm_joints: names of the racket-arm joints.
        label: what the swing is.
    """

    spline: UniformBSpline
    ctrl: np.ndarray
    hit_time: float
    arm_columns: np.ndarray
    velocity_limits: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    model: RobotModel
    arm_joints: tuple[str, ...]
    label: str


def minimum_jerk(spline, key_poses: np.ndarray, hit_time: float) -> np.ndarray:
    """(n_ctrl, K) control points of the minimum-jerk spline through ``key_poses`` (3, K)
    (theta_0, theta_h, theta_f), at rest (zero velocity and acceleration) at t = 0 and t_f."""
    gram = spline.jerk_gram().numpy()

    def rows(t: float, orders: Sequence[int]) -> list[np.ndarray]:
        return [spline.basis(torch.tensor([t], dtype=torch.float64), o).numpy() for o in orders]

    a = np.vstack(rows(0.0, (0, 1, 2)) + rows(hit_time, (0,)) + rows(spline.duration, (0, 1, 2)))
    zero = np.zeros_like(key_poses[0])
    b = np.vstack([key_poses[0], zero, zero, key_poses[1], key_poses[2], zero, zero])
    m = spline.n_ctrl
    kkt = np.block([[2.0 * gram, a.T], [a, np.zeros((7, 7))]])
    return np.linalg.solve(kkt, np.vstack([np.zeros((m, key_poses.shape[1])), b]))[:m]


def build_scenario(offline: str | None = None, tight: bool = False) -> Scenario:
    """The default (minimum-jerk, Table I) or an offline artefact's swing; see the module docstring."""
    from swingopt.pipeline.config import compose
    from swingopt.robots.loader import build_swing_model

    cfg = compose([])[0]
    sm = build_swing_model(cfg.robot)
    if offline is None:
        from swingopt.robots.bspline import UniformBSpline

        km = sm.kinematics
        spline = UniformBSpline(cfg.offline.n_ctrl, cfg.offline.degree, cfg.offline.duration_s)
        key = np.zeros((3, km.n_dof))
        key[:, :3] = sm.desc.root_initial_xyz
        for name, angles in cfg.keypose.angles_deg.items():
            key[:, km.index(name)] = np.radians(angles)
        ctrl = minimum_jerk(spline, key, PAPER_HIT_TIME_S)
        return scenario_from_spline(sm, km.dof_names, spline.n_ctrl, spline.degree, spline.duration, ctrl,
                                    PAPER_HIT_TIME_S, "minimum-jerk spline through Table I", tight)
    from swingopt.pipeline.artefacts import read_artefact

    sp = read_artefact(offline, expected_stage="offline").first("/offline/spline")
    return scenario_from_spline(sm, sp["dof_names"], int(sp["n_ctrl"]), int(sp["degree"]), float(sp["duration_s"]),
                                np.asarray(sp["control_points"], dtype=np.float64), float(sp["hit_time_s"]),
                                f"offline artefact {offline}", tight)


def scenario_from_spline(sm, dof_names: Sequence[str], n_ctrl: int, degree: int, duration: float, ctrl: np.ndarray,
                         hit_time: float, label: str, tight: bool = False) -> Scenario:
    """A :class:`Scenario` from a swing model and a spline's numbers (DoF order checked against the model)."""
    from swingopt.robots.bspline import UniformBSpline

    km = sm.kinematics
    if list(dof_names) != list(km.dof_names):
        raise SystemExit(f"{label}: its DoF order differs from the model's")
    spline = UniformBSpline(n_ctrl, degree, duration)
    arm = tuple(sm.desc.racket_arm)
    cols = np.array([km.index(j) for j in arm])
    joints = cols - 6
    vlim = np.asarray(km.limits.velocity, dtype=np.float64)[joints]
    label += f", t_h = {hit_time:.4f} s"
    if tight:
        q = spline.difference_matrix(1).numpy() @ ctrl[:, cols]
        vlim = 1.02 * np.abs(q).max(axis=0)
        label += ", arm velocity limits 1.02 x the plan's peak |q_i|"
    return Scenario(spline, np.asarray(ctrl, dtype=np.float64), hit_time, cols, vlim, km.limits.lower[joints],
                    km.limits.upper[joints], km, arm, label)


# ---------------------------------------------------------------------- sweep
@dataclass
class SweepState:
    """What the steps of one update share (written by the runner and by earlier steps).

    Attributes:
        current_time: t_c [s] of this update.
        hit_time: t_h [s].
        target: (3,) target sweet-spot position r(t_c) [m].
        normal: (3,) face normal to keep.
        theta_ref: (8,) theta_h^ref of the last successful IK [rad] (the IK step's output).
        extras: free room for later steps.
    """

    current_time: float
    hit_time: float
    target: np.ndarray
    normal: np.ndarray
    theta_ref: np.ndarray
    extras: dict = field(default_factory=dict)


class IKStep:
    """theta_h^ref by :class:`HitPoseSolver`, warm-started from the previous theta_h^ref."""

    name = "ik"

    def __init__(self, solver) -> None:
        self.solver = solver
        self.iterations: list[int] = []

    def __call__(self, state: SweepState) -> bool:
        res = self.solver.solve(state.theta_ref, state.target, state.normal, initial_guess=state.theta_ref)
        self.iterations.append(res.iterations)
        if res.ok:
            state.theta_ref = np.array(res.theta)
        return res.ok


class QPStep:
    """Delta theta_h for this step's own plan, then Eqs. 17-19 through :class:`OnlineArmModifier`."""

    def __init__(self, modifier, label: str) -> None:
        self.modifier = modifier
        self.name = f"qp[{label}]"
        self.max_jump = 0.0

    def __call__(self, state: SweepState) -> bool:
        delta = state.theta_ref - self.modifier.arm_pose(state.hit_time)
        res = self.modifier.update(state.current_time, state.hit_time, delta)
        if res.ok:
            self.max_jump = max(self.max_jump, float(np.max(np.abs(res.acceleration_jump))))
        return res.ok


def default_steps(sc: Scenario, chain, variants: Sequence[tuple[str, str]] = QP_VARIANTS) -> list:
    """IK, then one QP step per (backend, batching) in ``variants``, each with a fresh plan."""
    from swingopt.stages.online.arm_qp import OnlineArmModifier
    from swingopt.stages.online.hit_pose import HitPoseSolver

    steps: list = [IKStep(HitPoseSolver(chain, sc.lower, sc.upper))]
    for backend, batching in variants:
        mod = OnlineArmModifier(sc.spline, sc.ctrl, sc.arm_columns, sc.velocity_limits, backend=backend,
                                batching=batching)
        steps.append(QPStep(mod, f"{backend}/{batching}"))
    return steps


@dataclass
class SweepTimes:
    """Latencies [s] and failures per step name, and the set-up time [s] of each QP step."""

    latencies: dict[str, list[float]]
    cpu: dict[str, list[float]]
    failures: dict[str, int]
    prepare_s: dict[str, float]


def run_sweep(sc: Scenario, chain, steps: list, direction: Sequence[float], dt: float,
              last_update: float) -> SweepTimes:
    """Run every step at each update t_c = 0, dt, ... <= last_update; time each call."""
    theta_h = _arm_pose(sc, sc.ctrl, sc.hit_time)
    plan = chain.forward(theta_h)
    r0, normal = plan.position.copy(), plan.rotation[:, 2].copy()
    prepare = {}
    for step in steps:
        if isinstance(step, QPStep):
            t0 = time.perf_counter()
            step.modifier.prepare(sc.hit_time)
            prepare[step.name] = time.perf_counter() - t0
    lat: dict[str, list[float]] = {s.name: [] for s in steps}
    cpu: dict[str, list[float]] = {s.name: [] for s in steps}
    fail = {s.name: 0 for s in steps}
    state = SweepState(0.0, sc.hit_time, r0, normal, theta_h.copy())
    n_updates = int(np.floor(last_update / dt + 1e-9)) + 1
    for i in range(n_updates):
        tc = i * dt
        state.current_time = tc
        state.target = r0 + np.asarray(direction) * tc
        for step in steps:
            c0 = time.thread_time()
            t0 = time.perf_counter()
            ok = step(state)
            lat[step.name].append(time.perf_counter() - t0)
            cpu[step.name].append(time.thread_time() - c0)
            fail[step.name] += 0 if ok else 1
    return SweepTimes(lat, cpu, fail, prepare)


def _arm_pose(sc: Scenario, ctrl: np.ndarray, t: float) -> np.ndarray:
    b = sc.spline.basis(torch.tensor([t], dtype=torch.float64), 0).numpy()[0]
    return b @ ctrl[:, sc.arm_columns]


def end_checks(sc: Scenario, chain, steps: list, direction: Sequence[float], last_update: float, dt: float) -> list[str]:
    """Lines on the modified plans at the end of a sweep (see the module docstring)."""
    lines = []
    theta0 = _arm_pose(sc, sc.ctrl, sc.hit_time)
    r0 = chain.forward(theta0).position
    n_updates = int(np.floor(last_update / dt + 1e-9)) + 1
    last_target = r0 + np.asarray(direction) * (n_updates - 1) * dt
    d1 = sc.spline.difference_matrix(1).numpy()
    tf = torch.tensor([sc.spline.duration], dtype=torch.float64)
    for step in steps:
        if not isinstance(step, QPStep):
            continue
        ctrl = np.array(step.modifier.ctrl)
        hit = chain.forward(_arm_pose(sc, ctrl, sc.hit_time)).position
        ratio = float(np.max(np.abs(d1 @ ctrl[:, sc.arm_columns]) / sc.velocity_limits))
        end = [float(np.max(np.abs(sc.spline.evaluate(torch.as_tensor(c[:, sc.arm_columns]), tf, o).numpy())))
               for c in (ctrl - sc.ctrl,) for o in (0, 1)]
        lines.append(f"  {step.name:22s} |p(t_h) - r_last| {np.linalg.norm(hit - last_target):.2e} m   "
                     f"max|q_i|/limit {ratio:.6f}   max accel jump {step.max_jump:7.3f} rad/s^2   "
                     f"at t_f: |d theta| {end[0]:.4f} rad, |d theta'| {end[1]:.4f} rad/s   "
                     f"applied {step.modifier.updates_applied}, rejected {step.modifier.updates_rejected}")
    return lines


def _fmt_row(name: str, times: list[float], cpu: list[float], failures: int) -> str:
    us = np.asarray(times) * 1e6
    p50, p99 = np.percentile(us, [50, 99])
    c50, c99 = np.percentile(np.asarray(cpu) * 1e6, [50, 99])
    return f"  {name:22s} {len(us):6d} {p50:9.0f} {p99:9.0f} {us.max():9.0f} {c50:9.0f} {c99:9.0f} {failures:6d}"


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--offline", help="offline artefact (offline.mcap) whose /offline/spline to modify")
    p.add_argument("--tight", action="store_true", help="arm velocity limits 1.02 x the plan's peak |q_i|")
    p.add_argument("--quick", action="store_true", help="only the -z sweep at dt = 0.065 s")
    p.add_argument("--fine-directions", default="-z 0.2",
                   help="comma-separated directions also run at dt = 5 ms (default '-z 0.2'; 'all' or 'none')")
    p.add_argument("--qp", default=",".join(f"{b}/{m}" for b, m in QP_VARIANTS),
                   help="comma-separated QP variants backend/batching to run (default: all four)")
    p.add_argument("--no-gc", action="store_true",
                   help="collect, freeze and disable Python's garbage collector before the sweeps (its pauses, "
                        "mostly from cvxpy's garbage, are the p99 outliers)")
    p.add_argument("--repeats", type=int, default=3, help="runs of each dt = 65 ms sweep, pooled (default 3)")
    p.add_argument("--last-update", type=float, default=LAST_UPDATE_S, help="last t_c [s] (capped at t_h - 0.1 s)")
    args = p.parse_args(argv)

    from swingopt.robots.assembly import SWEET_SPOT_FRAME
    from swingopt.stages.online.arm_chain import ArmChain

    torch.set_num_threads(1)
    sc = build_scenario(args.offline, args.tight)
    q_hit = sc.spline.evaluate(torch.as_tensor(sc.ctrl), torch.tensor([sc.hit_time], dtype=torch.float64)).numpy()[0]
    chain = ArmChain.from_model(sc.model, q_hit, sc.arm_joints, SWEET_SPOT_FRAME)
    last = min(args.last_update, sc.hit_time - 0.1)
    print(f"swing: {sc.label}")
    print(f"arm velocity limits [rad/s]: {np.array2string(sc.velocity_limits, precision=3)}; "
          f"updates t_c = 0 .. {last:.3f} s; python {sys.version.split()[0]}, numpy {np.__version__}")

    sweeps: list[tuple[str, float]] = [(d, 0.065) for d in DIRECTIONS]
    fine = list(DIRECTIONS) if args.fine_directions == "all" else [] if args.fine_directions == "none" else \
        [d.strip() for d in args.fine_directions.split(",") if d.strip()]
    unknown = [d for d in fine if d not in DIRECTIONS]
    if unknown:
        p.error(f"unknown direction {unknown[0]!r}; choose from {list(DIRECTIONS)}")
    sweeps += [(d, 0.005) for d in fine]
    variants = [tuple(v.strip().split("/")) for v in args.qp.split(",") if v.strip()]
    bad = [v for v in variants if v not in QP_VARIANTS]
    if bad or not variants:
        p.error(f"--qp: unknown variant {'/'.join(bad[0]) if bad else '(none)'}; choose from "
                + ", ".join(f"{b}/{m}" for b, m in QP_VARIANTS))
    if args.quick:
        sweeps = [("-z 0.2", 0.065)]
    if args.no_gc:
        gc.collect()
        gc.freeze()
        gc.disable()
    print(f"garbage collector: {'disabled' if args.no_gc else 'enabled'}")
    for direction, dt in sweeps:
        runs = []
        for _ in range(max(1, args.repeats) if dt > 0.01 else 1):
            steps = default_steps(sc, chain, variants)
            runs.append((steps, run_sweep(sc, chain, steps, DIRECTIONS[direction], dt, last)))
        steps, first = runs[0]
        pooled: dict[str, dict[str, list[float]]] = {
            key: {name: sum((getattr(r, key)[name] for _, r in runs), []) for name in first.latencies}
            for key in ("latencies", "cpu")}
        failures = {name: sum(r.failures[name] for _, r in runs) for name in first.failures}
        print(f"\nsweep dr = {direction} m/s, dt = {dt * 1e3:g} ms, {len(runs)} run(s) "
              f"(QP set-up before a sweep: " + ", ".join(f"{k} {v * 1e3:.0f} ms" for k, v in first.prepare_s.items())
              + ")")
        print(f"  {'step':22s} {'calls':>6s} {'p50 us':>9s} {'p99 us':>9s} {'max us':>9s} {'cpu p50':>9s} {'cpu p99':>9s} {'not ok':>6s}")
        for step in steps:
            print(_fmt_row(step.name, pooled["latencies"][step.name], pooled["cpu"][step.name], failures[step.name]))
        qps = [s for s in steps if isinstance(s, QPStep)]
        ref = qps[0].name
        base = np.median(pooled["latencies"][ref])
        ratios = ", ".join(f"{s.name} {np.median(pooled['latencies'][s.name]) / base:.2f}" for s in qps[1:])
        if ratios:
            print(f"  p50 relative to {ref}: {ratios}")
        ik = steps[0]
        print(f"  ik iterations: median {np.median(ik.iterations):.0f}, max {max(ik.iterations)}")
        print("\n".join(end_checks(sc, chain, steps, DIRECTIONS[direction], last, dt)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
