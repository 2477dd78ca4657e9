"""Per-update latency of the online stage over a whole sweep: IK, QP and the tracker's reference update, per method.

Run from the repository root::

    python benchmarks/online_update.py --offline runs/cwc/offline.mcap [--cases runs/online/online.mcap] [--limit N]
        [--reference exact,first_order] [--period 0.065,0.005] [--no-gc] [overrides ...]

(``overrides`` are config overrides as on the ``swingopt`` command line, e.g. ``online.stop_before_hit_s=0.05``.)

For every case of a measured sweep (``--cases``: an online.mcap's bisection probes and map cells; default: each
direction's largest rate of the configured sweep), the online loop
runs exactly as inside the PyBullet run (:class:`~swingopt.stages.online.hook.OnlineHook` on a
:class:`~swingopt.stages.validate.live.LiveReference` of the plan, the method's ``prepare`` before the swing), without
the physics steps: the updates' work does not depend on them. Each update is timed (wall and thread CPU time) in its
parts: the method's IK and QP, and the reference update (``exact``: the validate builder's window; ``first_order``:
the first-order window from a recent exact build, whose background builds are timed apart). Printed per method,
reference update and Delta t: calls, p50 / p99 / max [ms] of IK, QP, IK + QP, the reference update and the whole
update (wall), and the thread CPU time of the method's whole call (IK + QP and the plan's read-back: the arm's
hitting pose, the IK's warm start, the planned racket state at t_h) and of the whole update (wall p99 far above CPU p99: preempted by
other load; on a shared machine the CPU figures are the ones to judge). Targets (issue 9):
IK + QP p99 <= 1 ms, whole update p99 <= 5 ms (the 200 Hz run real-time).

A last block checks the first-order reference against the exact rebuild at the end of the -z case: the largest
feed-forward torque, ZMP and sweet-spot differences over the rest of the swing.
"""

from __future__ import annotations

import argparse
import gc
import sys
import time
from collections.abc import Sequence
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import torch
from threadpoolctl import threadpool_limits

from swingopt.pipeline.artefacts import read_artefact
from swingopt.pipeline.config import compose
from swingopt.stages.online.case import CaseSpec, CaseWorld, changed_columns, load_world
from swingopt.stages.online.hook import OnlineHook, UpdateRecord
from swingopt.stages.online.linear import ExactReference, FirstOrderReference, RecentredReference, sensitivities
from swingopt.stages.online.messages import SWEEP_TOPIC, OnlineSweep
from swingopt.stages.online.modifier import ModifierContext, make_modifier
from swingopt.stages.online.schedule import TargetPath
from swingopt.stages.online.sweep import UNIT, steps
from swingopt.stages.validate.live import LiveReference

METHOD_CPU: list[float] = []
"""The thread CPU time of each emulated update's method call (IK + QP + the plan's read-back) [s], collected by :func:`emulate`."""


def sweep_cases(world: CaseWorld, artefact: str | None, limit: int | None) -> list[CaseSpec]:
    """The cases to emulate: those of the sweep in ``artefact`` (an online.mcap: its bisection probes, then its map
    cells), or each direction's largest rate of the configured sweep; of the configured methods, at most ``limit`` of each."""
    out: list[CaseSpec] = []
    if artefact is not None:
        for _, sw in read_artefact(artefact, expected_stage="online").read(SWEEP_TOPIC, OnlineSweep):
            cases = [c for b in sw.bisections for c in b.probes] + list(sw.map_cases)
            out += [CaseSpec(c.method, (c.delta_r_m_s[0], c.delta_r_m_s[1]), c.kind, c.direction) for c in cases]
    else:
        sw = world.conf.online.sweep
        top = steps(sw.max_rate_m_s, sw.resolution_m_s) * sw.resolution_m_s
        out = [CaseSpec(m, (UNIT[d][0] * top, UNIT[d][1] * top), "bisection", d) for m in world.conf.online.methods for d in sw.directions]
    per_method = [[c for c in out if c.method == m] for m in world.conf.online.methods]  # the configured methods' cases
    return [c for cases in per_method for c in (cases[:limit] if limit else cases)]


def emulate(world: CaseWorld, spec: CaseSpec, reference) -> tuple[list[UpdateRecord], LiveReference]:
    """The case's online loop on the plan's live reference, one hook call per control step (no physics)."""
    plan = world.plan
    modifier = make_modifier(spec.method, ModifierContext(plan, world.sm, world.conf, world.soles))
    method_cpu: list[float] = []
    untimed = modifier.update

    def timed(current_time, target):
        c0 = time.thread_time()
        res = untimed(current_time, target)
        method_cpu.append(time.thread_time() - c0)
        return res

    modifier.update = timed  # type: ignore[method-assign]  # the method's own CPU time (IK + QP), apart from the reference
    n = len(world.physics.reference.t)
    hook = OnlineHook(plan, modifier, TargetPath(plan.hit_position.copy(), spec.delta_r), world.schedule, reference, n)
    live = LiveReference(world.physics.reference)
    for k in range(n):
        live.open_from = live.step = k
        hook(SimpleNamespace(swing=True, k=k), live)
    METHOD_CPU.extend(method_cpu)
    return hook.records, live


def recentred(world: CaseWorld, fast: FirstOrderReference) -> RecentredReference:
    """A fresh per-case first-order reference update (its background exact builds)."""
    latency = int(round(world.conf.online.exact_latency_s / world.physics.time_step_s))
    return RecentredReference(fast, ExactReference(world.plan, world.physics.builder), latency, int(1.5 * latency))


def _row(name: str, values: Sequence[float]) -> str:
    v = 1e3 * np.asarray(values)
    p50, p99 = np.percentile(v, [50, 99])
    return f"  {name:24s} {len(v):7d} {p50:9.3f} {p99:9.3f} {v.max():9.3f}"


def report(label: str, records: list[UpdateRecord], background: list[float], method_cpu: list[float]) -> None:
    """The latency table of one (method, reference update, Delta t)."""
    parts = {"IK": [r.result.ik_time_s for r in records], "QP": [r.result.qp_time_s for r in records],
             "IK + QP": [r.result.ik_time_s + r.result.qp_time_s for r in records], "method call (CPU)": method_cpu,
             "IK + QP (applied only)": [r.result.ik_time_s + r.result.qp_time_s for r in records if r.result.applied],
             "reference update": [r.reference_time_s for r in records], "whole update": [r.total_time_s for r in records],
             "whole update (CPU)": [r.cpu_time_s for r in records]}
    print(f"\n{label}")
    print(f"  {'part':24s} {'calls':>7s} {'p50 ms':>9s} {'p99 ms':>9s} {'max ms':>9s}")
    for name, values in parts.items():
        print(_row(name, values))
    if background:
        print(_row("background exact build", background) + "   (first_order: used exact_latency_s after its start)")
    flagged = sum(r.result.flagged for r in records)
    for kind, ik_key, whole_key in (("wall", "IK + QP", "whole update"), ("CPU", "method call (CPU)", "whole update (CPU)")):
        ik_qp = 1e3 * np.percentile(parts[ik_key], 99)
        whole = 1e3 * np.percentile(parts[whole_key], 99)
        what = "IK + QP" if kind == "wall" else "method call"
        print(f"  {kind}: {what} p99 {ik_qp:.3f} ms ({'meets' if ik_qp <= 1.0 else 'misses'} 1 ms), "
              f"whole update p99 {whole:.3f} ms ({'meets' if whole <= 5.0 else 'misses'} 5 ms)")
    print(f"  flagged updates {flagged}")


def accuracy(world: CaseWorld, fast: FirstOrderReference, spec: CaseSpec) -> None:
    """What the robot would track with the first-order update against the exact rebuild of each update's plan over the
    samples that update put in (the executed reference window by window), for one case."""
    records, live = emulate(world, spec, recentred(world, fast))
    exact = ExactReference(world.plan, world.physics.builder)
    n = len(world.physics.reference.t)
    worst: dict[str, float] = {"tau_ff [N m]": 0.0, "zmp [m]": 0.0, "com [m]": 0.0, "sweet_spot [m]": 0.0, "q [rad]": 0.0}
    for i, r in enumerate(records):
        stop = records[i + 1].sample if i + 1 < len(records) else n
        if not r.reference_samples:
            continue
        ctrl = np.array(world.plan.ctrl)
        ctrl[:, world.plan.arm_columns] = r.arm_ctrl
        ex, got = exact.window(ctrl, r.sample, stop), live.reference.window(r.sample, stop)
        for key, name in (("tau_ff [N m]", "tau_ff"), ("zmp [m]", "zmp"), ("com [m]", "com"), ("sweet_spot [m]", "sweet_spot"),
                          ("q [rad]", "q")):
            worst[key] = max(worst[key], float(np.abs(getattr(got, name) - getattr(ex, name)).max()))
    print(f"\nfirst_order against the exact rebuild of each update's plan, dr = {spec.delta_r} m/s (largest over the executed "
          "samples): " + ", ".join(f"{k} {v:.3g}" for k, v in worst.items()))


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--offline", required=True, help="offline.mcap (offline=paper_cwc: the swing that executes in PyBullet)")
    p.add_argument("--reference", default="exact,first_order", help="reference updates to time (exact, first_order)")
    p.add_argument("--period", default="0.065,0.005", help="comma-separated Delta t [s] (default 0.065,0.005)")
    p.add_argument("--cases", help="online.mcap whose sweep's cases (bisection probes, map cells) to emulate "
                                   "(default: each direction's largest rate of the configured sweep)")
    p.add_argument("--limit", type=int, default=None, help="at most this many cases of each method per reference update and Delta t")
    p.add_argument("--no-gc", action="store_true", help="freeze and disable Python's garbage collector before the sweeps")
    p.add_argument("overrides", nargs="*", help="config overrides (offline=paper_cwc is added)")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    threadpool_limits(1)  # numpy's BLAS as well (what the pipeline does for config torch_threads: pipeline/cli.py)
    modes = [m.strip() for m in args.reference.split(",") if m.strip()]
    sens = None
    for period in (float(x) for x in args.period.split(",")):
        conf = compose(["offline=paper_cwc", f"online.update_period_s={period}", *args.overrides])[0]
        world = load_world(replace(conf, online=replace(conf.online, reference_update="exact")), args.offline)
        if "first_order" in modes and sens is None:
            t0 = time.perf_counter()
            sens = sensitivities(world.plan, world.physics.builder, changed_columns(world.conf, world.plan))
            print(f"first-order sensitivities: {time.perf_counter() - t0:.1f} s (once per job)")
        cases = sweep_cases(world, args.cases, args.limit)
        print(f"\nswing t_h = {world.plan.hit_time_s:.4f} s, t_end = {world.schedule.last_update_s:.4f} s, Delta t = {period * 1e3:g} ms, "
              f"{len(cases)} cases x {len(world.schedule.samples)} updates; python {sys.version.split()[0]}")
        if args.no_gc:
            gc.collect()
            gc.freeze()
            gc.disable()
        for mode in modes:
            fast = None if mode == "exact" else FirstOrderReference(world.plan, world.physics.reference, sens, world.sm.kinematics)
            for method in world.conf.online.methods:
                recs: list[UpdateRecord] = []
                background: list[float] = []
                METHOD_CPU.clear()
                t0 = time.perf_counter()
                for spec in (c for c in cases if c.method == method):
                    ref = ExactReference(world.plan, world.physics.builder) if fast is None else recentred(world, fast)
                    records, _ = emulate(world, spec, ref)
                    recs += records
                    background += getattr(ref, "build_times_s", [])
                report(f"method {method}, reference update {mode}, Delta t {period * 1e3:g} ms ({time.perf_counter() - t0:.0f} s)",
                       recs, background, list(METHOD_CPU))
        gc.enable()
        if fast is not None and period == float(args.period.split(",")[0]):
            for dr in ((0.0, -0.1), (0.0, -0.2)):
                accuracy(world, fast, CaseSpec(world.conf.online.methods[0], dr, "single", None))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
