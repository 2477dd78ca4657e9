"""The paper method's hitting-pose IK alone, call by call: every IK call of a latency sweep, replayed and timed.

Run from the repository root::

    python benchmarks/online_ik.py --offline runs/cwc/offline.mcap --cases runs/online/online.mcap [--limit 8]
        [--period 0.065,0.005] [--save calls.pkl | --check calls.pkl]

The online loop of :mod:`benchmarks.online_update` (the cases of ``--cases``: an online.mcap's bisection probes and map
cells; without PyBullet) is run once per Delta t, and every :meth:`HitPoseSolver.solve` call is recorded with its
arguments, status and iterations. Each call is then replayed on a fresh solver (best of 5) and the times are printed per
(status, iterations) group and as p50 / p99 / max over all calls: the IK's cost without the QP and the reference update,
and how it splits between successes and the failures that stall (``out_of_reach`` after 18-50 iterations).

``--save FILE`` keeps the recorded calls; ``--check FILE`` replays a saved file instead of recording and counts the calls
whose status or iteration count differs from the saved one: run it from a checkout of another version of the IK (for
example with ``git worktree``) to show that a change leaves the search's path as it was (2026-12-21: the compiled
search of stages/online/arm_kernel.py against the numpy one before it, 0 of 1976 calls differ).
"""

from __future__ import annotations

import argparse
import pickle
import sys
import time
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).parent))
import online_update  # the sibling benchmark: its case list and emulated loop

from swingopt.pipeline.config import compose
from swingopt.stages.online import hit_pose
from swingopt.stages.online.case import changed_columns, load_world
from swingopt.stages.online.linear import FirstOrderReference, sensitivities


def record(offline: str, cases: str | None, limit: int | None, periods: list[float]) -> dict:
    """Every IK call of the emulated sweep per Delta t: (hit pose, target, normal, warm start, status, iterations)."""
    calls: list[tuple] = []
    solve = hit_pose.HitPoseSolver.solve

    def recording(self, hp, target, normal, initial_guess=None):
        res = solve(self, hp, target, normal, initial_guess)
        calls.append((np.array(hp), np.array(target), np.array(normal), None if initial_guess is None else np.array(initial_guess),
                      res.status, res.iterations))
        return res

    out: dict = {"calls": {}}
    hit_pose.HitPoseSolver.solve = recording  # type: ignore[method-assign]
    try:
        sens = None
        for period in periods:
            conf = compose(["offline=paper_cwc", f"online.update_period_s={period}", "online.methods=[paper]"])[0]
            world = load_world(replace(conf, online=replace(conf.online, reference_update="exact")), offline)
            if sens is None:
                sens = sensitivities(world.plan, world.physics.builder, changed_columns(world.conf, world.plan))
            fast = FirstOrderReference(world.plan, world.physics.reference, sens, world.sm.kinematics)
            calls.clear()
            for spec in online_update.sweep_cases(world, cases, limit):
                online_update.emulate(world, spec, online_update.recentred(world, fast))
            out["calls"][period] = list(calls)
        out.update(chain=world.plan.chain, lower=world.plan.lower, upper=world.plan.upper, max_iterations=conf.online.ik_max_iterations)
    finally:
        hit_pose.HitPoseSolver.solve = solve  # type: ignore[method-assign]
    return out


def replay(data: dict) -> None:
    """Time every call (best of 5) and print the groups and percentiles; count the calls that take another path."""
    solver = hit_pose.HitPoseSolver(data["chain"], data["lower"], data["upper"], max_iterations=data["max_iterations"])
    for period, calls in data["calls"].items():
        hp, target, normal, guess, *_ = calls[0]
        solver.solve(hp, target, normal, initial_guess=guess)  # first call: the compiled code's load
        groups: dict[tuple[str, int], list[float]] = defaultdict(list)
        times, differ = [], 0
        for hp, target, normal, guess, status, iterations in calls:
            best = np.inf
            for _ in range(5):
                t0 = time.perf_counter()
                res = solver.solve(hp, target, normal, initial_guess=guess)
                best = min(best, time.perf_counter() - t0)
            differ += res.status != status or res.iterations != iterations
            groups[(res.status, res.iterations)].append(1e3 * best)
            times.append(1e3 * best)
        p50, p99 = np.percentile(times, [50, 99])
        print(f"\nDelta t {1e3 * period:g} ms: {len(calls)} IK calls, p50 {p50:.3f} / p99 {p99:.3f} / max {max(times):.3f} ms; "
              f"{differ} take another path than recorded")
        print(f"  {'status':14s} {'iterations':>10s} {'calls':>6s} {'median ms':>10s}")
        for (status, iterations), values in sorted(groups.items(), key=lambda g: (g[0][0] != "ok", g[0][1])):
            print(f"  {status:14s} {iterations:10d} {len(values):6d} {np.median(values):10.3f}")


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--offline", help="offline.mcap (offline=paper_cwc); not needed with --check")
    p.add_argument("--cases", help="online.mcap whose sweep's cases to emulate (default: each direction's largest rate)")
    p.add_argument("--limit", type=int, default=None, help="at most this many cases per Delta t")
    p.add_argument("--period", default="0.065,0.005", help="comma-separated Delta t [s]")
    p.add_argument("--save", help="keep the recorded calls in this file")
    p.add_argument("--check", help="replay the calls saved in this file instead of recording")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    if args.check:
        data = pickle.loads(Path(args.check).read_bytes())
    else:
        if not args.offline:
            p.error("--offline is needed unless --check is given")
        data = record(args.offline, args.cases, args.limit, [float(x) for x in args.period.split(",")])
        if args.save:
            Path(args.save).write_bytes(pickle.dumps(data))
    replay(data)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
