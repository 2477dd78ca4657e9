"""Real-time factor of the validate stage's simulation: simulated seconds per wall second, on one core.

Run: ``python benchmarks/validate_sim.py --offline RUN/offline.mcap [--repeats 3] [--profile]``.
Pins the process to one CPU core and torch to one thread, builds the 1 kHz reference
once, then times :func:`swingopt.stages.validate.run.simulate` for the whole swing
(settle 0.3 s + t_f + hold 0.5 s, every failure check on but ``stop_on_failure`` off, so
a failing plan is still simulated to the end). Prints the median real-time factor of
the simulation loop, the reference build time, and with ``--profile`` where the loop's
time goes (PyBullet step, mass matrix, contact and state queries, controller).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import statistics
import time
from dataclasses import replace

import torch

from swingopt.pipeline.artefacts import read_artefact
from swingopt.pipeline.config import RobotConf
from swingopt.robots.loader import build_swing_model
from swingopt.stages.validate.reference import build_reference, sole_poses
from swingopt.stages.validate.run import RunSpec, simulate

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


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--offline", required=True, help="an offline.mcap (the plan)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--time-scale", type=float, default=1.0)
    parser.add_argument("--profile", action="store_true", help="print where the loop's time goes (one extra run)")
    args = parser.parse_args(argv)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    torch.set_num_threads(1)
    art = read_artefact(args.offline, expected_stage="offline")
    sm = build_swing_model(RobotConf(), urdf=art.attachments["robot.urdf"].decode())
    t0 = time.perf_counter()
    ref = build_reference(sm, art.first("/offline/spline"), sole_poses(art.first("/offline/support"), sm), time_scale=args.time_scale)
    t_ref = time.perf_counter() - t0
    spec = replace(RunSpec(), stop_on_failure=False, progress_every_s=0.0, label="benchmark")
    rtf, walls, sims = [], [], []
    for _ in range(args.repeats):
        res = simulate(sm, ref, spec)
        rtf.append(res.realtime_factor)
        walls.append(res.wall_time_s)
        sims.append(res.summary["steps"] * spec.sim.time_step_s)
    print(f"plan: t_f = {ref.duration_s:.2f} s (time scale {args.time_scale}), simulated per run {sims[0]:.2f} s "
          f"(settle {spec.settle_s} s + swing + hold {spec.hold_s} s), 1 kHz, one core, torch 1 thread")
    print(f"reference build (1 kHz plan, feed-forward torques, leg maps): {t_ref:.2f} s")
    print(f"simulation loop: median wall {statistics.median(walls):.2f} s over {args.repeats} runs")
    print(f"real-time factor (simulated s / wall s): median {statistics.median(rtf):.2f} (min {min(rtf):.2f}, max {max(rtf):.2f})")
    print(f"verdict of the run: {res.verdict.cause or 'success'}" + (f" at {res.verdict.time_s:.3f} s" if res.verdict.time_s is not None else ""))
    if args.profile:
        prof = cProfile.Profile()
        prof.enable()
        res = simulate(sm, ref, spec)
        prof.disable()
        stats = pstats.Stats(prof, stream=io.StringIO())
        total = res.wall_time_s
        print(f"profile of one run ({total:.2f} s wall under the profiler, steps {res.summary['steps']}):")
        import re

        for label, pattern in PARTS.items():
            cum = sum(v[3] for k, v in stats.stats.items() if re.search(pattern, f"{k[0]}:{k[1]}({k[2]})"))
            print(f"  {label:45s} {cum:6.2f} s  {1e6 * cum / res.summary['steps']:7.1f} us/step")


if __name__ == "__main__":
    main()
