"""Latency of the balance-aware online modification (stages/online/balance.py) beside the paper's method, per update.

Run from the repository root: ``python benchmarks/online_balance.py --offline PATH [--period 0.065] [--backends daqp,clarabel,cvxpy]``.

Emulates the updates of the Delta r cases (the target r(t_c) = r_0 + Delta r t_c, an update every Delta t from t = 0 to
t_end = t_h - ``online.stop_before_hit_s``, the hook's order) on the plan of an offline artefact, without PyBullet:
each update calls the method's ``update`` and times it (wall clock and the thread's CPU time: wall far above CPU
means the process was preempted by other load). Printed per method (and QP backend of the balance method): calls,
p50 / p99 / max of the whole update, of its first part (the paper's IK, the balance method's task rows) and of its
QP part [ms]; for the balance method also the QP solves per update, the updates that met the target only in part
(qp_status ``partial``) and the background re-linearisations (not part of an update's time); and per case the
planned sweet spot's distance from r(t_end) and the planned normal speed at t_h.

The feasible rates are measured in PyBullet by the online stage's sweep (the command is printed at the end).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import torch
from threadpoolctl import threadpool_limits

import swingopt.stages.online.balance as balance
from swingopt.pipeline.artefacts import read_artefact
from swingopt.pipeline.config import compose
from swingopt.robots.loader import build_swing_model
from swingopt.stages.keypose.messages import SupportPolygon
from swingopt.stages.offline.messages import SPLINE_TOPIC, SUPPORT_TOPIC, BSplineMessage
from swingopt.stages.online.modifier import ModifierContext, Target, make_modifier
from swingopt.stages.online.plan import load_plan
from swingopt.stages.online.schedule import make_schedule
from swingopt.stages.validate.reference import sole_poses

CASES = {"+x": (0.22, 0.0), "-x": (-0.19, 0.0), "+z": (0.0, 0.3), "-z": (0.0, -0.3), "+x half": (0.11, 0.0), "-z half": (0.0, -0.15)}
"""Delta r [x, z] [m/s] of the emulated cases."""


@dataclass
class Timings:
    """Per-update times [s] of one method over every case."""

    whole: list[float] = field(default_factory=list)
    cpu: list[float] = field(default_factory=list)
    first: list[float] = field(default_factory=list)
    qp: list[float] = field(default_factory=list)
    solves: list[int] = field(default_factory=list)
    partial: int = 0
    flagged: int = 0
    background: list[float] = field(default_factory=list)


def run_case(ctx: ModifierContext, method: str, rate: tuple[float, float], times: list[float], out: Timings) -> tuple[float, float]:
    """The updates of one case; returns the planned sweet spot's distance from r(t_end) [m] and the planned speed [m/s]."""
    plan = ctx.plan
    mod = make_modifier(method, ctx)
    if hasattr(mod, "defer_background"):
        mod.defer_background = True  # the background job runs after the update's timing
    mod.prepare([t * plan.time_scale for t in times])
    velocity = np.array([rate[0], 0.0, rate[1]])
    res = None
    for t in times:
        goal = plan.hit_position + velocity * t
        w0, c0 = time.perf_counter(), time.thread_time()
        res = mod.update(t * plan.time_scale, Target(goal, plan.hit_normal))
        out.cpu.append(time.thread_time() - c0)
        out.whole.append(time.perf_counter() - w0)
        out.first.append(res.ik_time_s)
        out.qp.append(res.qp_time_s)
        out.flagged += res.flagged
        out.partial += res.qp_status == "partial"
        out.solves.append(getattr(mod, "last_rounds", 1 if res.qp_status != "not_run" else 0))
        if hasattr(mod, "run_background"):
            mod.run_background()
    out.background += list(getattr(mod, "background_times_s", []))
    assert res is not None
    return float(np.linalg.norm(res.planned.position - (plan.hit_position + velocity * times[-1]))), float(res.planned.speed)


def _row(name: str, values: Sequence[float]) -> str:
    v = 1e3 * np.asarray(values)
    if not len(v):
        return f"  {name:28s} {0:7d}"
    p50, p99 = np.percentile(v, [50, 99])
    return f"  {name:28s} {len(v):7d} {p50:9.3f} {p99:9.3f} {v.max():9.3f}"


def report(label: str, t: Timings) -> None:
    """The latency table of one method (and backend)."""
    print(f"\n{label}")
    print(f"  {'part':28s} {'calls':>7s} {'p50 ms':>9s} {'p99 ms':>9s} {'max ms':>9s}")
    for name, values in (("whole update (wall)", t.whole), ("whole update (CPU)", t.cpu), ("IK / task rows (wall)", t.first),
                         ("QP part (wall)", t.qp), ("background re-linearisation", t.background)):
        print(_row(name, values))
    solves, p99 = np.asarray(t.solves), float(np.percentile(t.whole, 99))
    print(f"  QP solves per update: mean {solves.mean():.2f}, max {solves.max()}; partial updates {t.partial}; flagged {t.flagged}; "
          f"whole-update p99 {1e3 * p99:.2f} ms ({'meets' if p99 <= 5e-3 else 'misses'} 5 ms)")


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--offline", required=True, help="offline.mcap (offline=paper_cwc: the swing that executes in PyBullet)")
    p.add_argument("--period", type=float, default=0.065, help="Delta t [s]")
    p.add_argument("--backends", default="daqp,clarabel", help="the balance method's QP backends to time")
    p.add_argument("--cases", default=",".join(CASES), help="comma-separated case names of CASES")
    p.add_argument("overrides", nargs="*", help="config overrides (offline=paper_cwc is added)")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    threadpool_limits(1)  # numpy's BLAS as well (what the pipeline does for config torch_threads: pipeline/cli.py)
    conf, _ = compose(["offline=paper_cwc", *args.overrides])
    art = read_artefact(args.offline, expected_stage="offline")
    sm = build_swing_model(conf.robot, urdf=art.attachments["robot.urdf"].decode())
    plan = load_plan(sm, art.read_first(SPLINE_TOPIC, BSplineMessage), conf.validate.time_scale)
    ctx = ModifierContext(plan, sm, conf, sole_poses(art.read_first(SUPPORT_TOPIC, SupportPolygon), sm))
    times = make_schedule(plan.hit_time_s, conf.online.stop_before_hit_s, args.period, conf.validate.time_step_s).times_s
    cases = [c.strip() for c in args.cases.split(",") if c.strip()]
    print(f"plan t_h = {plan.hit_time_s:.4f} s, {len(times)} updates every {args.period} s to t_end = {times[-1]:.4f} s, "
          f"cases {', '.join(f'{c} {CASES[c]}' for c in cases)}")
    runs = [("paper", "paper", None)] + [(f"balance [{b}]", "balance", b) for b in args.backends.split(",") if b]
    for label, method, backend in runs:
        if backend is not None:
            balance.QP_BACKEND = backend
        t = Timings()
        outcome = {c: run_case(ctx, method, CASES[c], times, t) for c in cases}
        report(label, t)
        print("  planned at the end: " + "; ".join(f"{c}: {100 * e:.1f} cm from r(t_end), {v:.2f} m/s" for c, (e, v) in outcome.items()))
    print("\nfeasible rates in PyBullet (both methods, one sweep): swingopt 'stages=[online]' offline=paper_cwc "
          f"inputs.offline={args.offline} 'online.methods=[paper,balance]' online.sweep.enabled=true online.sweep.map=false")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
