"""Real-time factor of the validate stage's simulation loop and the cost of rebuilding its reference, on one core.

Run: ``python benchmarks/validate_sim.py --offline RUN/offline.mcap [--repeats 3] [--profile] [--rebuild]``.
Pins the process to one CPU core and torch to one thread, builds the 1 kHz reference once, then times
:func:`swingopt.stages.validate.run.simulate` for the whole swing (settle + t_f + hold, every failure check
on but ``stop_on_failure`` off, so a failing plan is still simulated to the end), alternately without a hook
and with a hook that does nothing (the online stage's interface: its cost per step, as a ratio in the same
run). Prints the median real-time factor, and with ``--profile`` where the loop's time goes (PyBullet step,
mass matrix, contact and state queries, controller). ``--rebuild`` times
:meth:`~swingopt.stages.validate.reference.ReferenceBuilder.build` of the remaining swing from t_c = 0.5 s
and 1.2 s and of 65 ms and 5 ms windows (the online update periods), split into its parts.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import re
import statistics
import time
from dataclasses import replace

import torch

from swingopt.pipeline.artefacts import read_artefact
from swingopt.pipeline.config import compose
from swingopt.robots.loader import build_swing_model
from swingopt.stages.offline.messages import BSplineMessage, SupportPolygon
from swingopt.stages.validate.reference import ReferenceBuilder, sole_poses
from swingopt.stages.validate.run import simulate
from swingopt.stages.validate.settings import ReferenceSettings, RunSpec

PARTS = {
    "pybullet stepSimulation": "stepSimulation",
    "mass matrix (calculateMassMatrix + inverse)": "joint_mass_matrix_inverse",
    "contact points": "simulation.py:.*\\(contacts\\)",
    "COM (getLinkStates)": "center_of_mass",
    "joint / root state": "joint_state|root_pose",
    "stabiliser": "offsets",
    "tracking PD": "tracking_torque|block_inertias",
    "failure checks": "check",
}
REBUILDS = ((0.5, None), (1.2, None), (0.5, 0.565), (1.2, 1.265), (0.5, 0.505), (1.2, 1.205))
"""(t_c, end) [s] of the timed reference builds (None: to t_f)."""


def idle_hook(state, live) -> None:
    """A hook that never splices: what the interface itself costs per step."""


def time_loop(sm, ref, spec: RunSpec, repeats: int) -> None:
    """Wall-time real-time factor of the loop (the run's own figure) and simulated seconds per CPU second of the whole
    call (set-up and figures included; CPU time is what other processes on the core do not change)."""
    rtf: dict[str, list[float]] = {"no hook": [], "idle hook": []}
    cpu: dict[str, list[float]] = {"no hook": [], "idle hook": []}
    for _ in range(repeats):
        for label, hook in (("no hook", None), ("idle hook", idle_hook)):
            c0 = time.process_time()
            res = simulate(sm, ref, spec, hook=hook)
            cpu[label].append(res.summary.steps * spec.sim.time_step_s / (time.process_time() - c0))
            rtf[label].append(res.realtime_factor)
    print(f"plan: t_f = {ref.duration_s:.2f} s, simulated per run {res.summary.steps * spec.sim.time_step_s:.2f} s "
          f"(settle {spec.settle_s} s + swing + hold {spec.hold_s} s), 1 kHz, one core, torch 1 thread")
    for label, x in rtf.items():
        print(f"real-time factor, {label:9s}: median {statistics.median(x):.3f} (min {min(x):.3f}, max {max(x):.3f}) over {repeats} runs; "
              f"simulated s per CPU s of the call: median {statistics.median(cpu[label]):.3f}")
    print(f"idle hook / no hook: {statistics.median(rtf['idle hook']) / statistics.median(rtf['no hook']):.3f} (wall), "
          f"{statistics.median(cpu['idle hook']) / statistics.median(cpu['no hook']):.3f} (CPU)")
    v = res.verdict
    print(f"verdict of the run: {v.cause or 'success'}" + (f" at {v.time_s:.3f} s" if v.time_s is not None else ""))


def profile_loop(sm, ref, spec: RunSpec) -> None:
    prof = cProfile.Profile()
    prof.enable()
    res = simulate(sm, ref, spec)
    prof.disable()
    stats = pstats.Stats(prof, stream=io.StringIO())
    print(f"profile of one run ({res.wall_time_s:.2f} s wall under the profiler, steps {res.summary.steps}):")
    for label, pattern in PARTS.items():
        cum = sum(v[3] for k, v in stats.stats.items() if re.search(pattern, f"{k[0]}:{k[1]}({k[2]})"))  # type: ignore[attr-defined]
        print(f"  {label:45s} {cum:6.2f} s  {1e6 * cum / res.summary.steps:7.1f} us/step")


def time_rebuilds(builder: ReferenceBuilder, spline: BSplineMessage, repeats: int) -> None:
    """Wall and CPU time of each build of :data:`REBUILDS` (median over ``repeats``), its parts from the median run."""
    print("reference rebuild from t_c: median wall [ms] / median CPU [ms] (parts of the median run, wall [ms]):")
    for first, end in REBUILDS:
        runs = []
        for _ in range(repeats):
            timings: dict[str, float] = {}
            t0, c0 = time.perf_counter(), time.process_time()
            part = builder.build(spline, from_time=first, to_time=end, timings=timings)
            runs.append((time.perf_counter() - t0, time.process_time() - c0, timings))
        runs.sort(key=lambda r: r[0])
        wall, _, parts = runs[len(runs) // 2]
        cpu = statistics.median(r[1] for r in runs)
        what = "to t_f" if end is None else f"window {1000 * (end - first):.0f} ms"
        split = ", ".join(f"{name} {1000 * v:.1f}" for name, v in parts.items())
        print(f"  t_c {first:.2f} s {what:15s} {len(part.t):5d} samples: {1000 * wall:7.1f} / {1000 * cpu:7.1f}  ({split})")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--offline", required=True, help="an offline.mcap (the plan)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--time-scale", type=float, default=1.0)
    parser.add_argument("--profile", action="store_true", help="print where the loop's time goes (one extra run)")
    parser.add_argument("--rebuild", action="store_true", help="time the reference rebuilds from t_c")
    parser.add_argument("--no-loop", action="store_true", help="skip the loop timing")
    args = parser.parse_args(argv)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    torch.set_num_threads(1)
    conf, _ = compose([f"validate.time_scale={args.time_scale}"])
    art = read_artefact(args.offline, expected_stage="offline")
    sm = build_swing_model(conf.robot, urdf=art.attachments["robot.urdf"].decode())
    spline = art.read_first("/offline/spline", BSplineMessage)
    t0 = time.perf_counter()
    builder = ReferenceBuilder(sm, sole_poses(art.read_first("/offline/support", SupportPolygon), sm), ReferenceSettings.of(conf.validate))
    ref = builder.build(spline)
    print(f"reference build (1 kHz plan, feed-forward torques, leg maps): {time.perf_counter() - t0:.2f} s")
    spec = replace(RunSpec.of(conf.validate, "benchmark"), stop_on_failure=False, progress_every_s=0.0)
    if not args.no_loop:
        time_loop(sm, ref, spec, args.repeats)
    if args.profile:
        profile_loop(sm, ref, spec)
    if args.rebuild:
        time_rebuilds(builder, spline, args.repeats)


if __name__ == "__main__":
    main()
