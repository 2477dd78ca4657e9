"""Wall time of the exchange round's 1 kHz check on a solved swing: the NLP's collision pairs queried in PyBullet
everywhere (the baseline, as before 2026-12-25) against the capsule bound's selection (``Collision._held_dense``).

Run: ``python benchmarks/dense_check.py --offline RUN/offline.mcap --keypose RUN/keypose.mcap [--repeats 3]
[overrides ...]`` (the overrides: the config the artefacts were made with, e.g. ``offline=paper_cwc``, the default).
It builds the offline problem of the keypose artefact, starts it from the offline artefact's swing (its pool pairs
join as in a warm start), and times, alternating baseline and bound so that the machine's load hits both alike:

* the held pairs' dense clearance alone (``all exact`` / ``bound``), and the whole check of an exchange round
  (violation times and missing rows of every family: the pool, ZMP, contact and the rest included);
* the final verification after that check (the same x: the same swing, read from the families' caches).

It prints the medians, their ratio, and whether the two give the same margins and trigger times.
"""

from __future__ import annotations

import argparse
import logging
import statistics
import time

import numpy as np
import torch

from swingopt.pipeline.artefacts import read_artefact
from swingopt.pipeline.config import compose
from swingopt.robots.loader import build_swing_model
from swingopt.robots.support import SolePose
from swingopt.stages.keypose.messages import POSE_TOPIC, SUPPORT_TOPIC, KeyPose, SupportPolygon
from swingopt.stages.offline.families.collision import Collision
from swingopt.stages.offline.messages import SPLINE_TOPIC, BSplineMessage
from swingopt.stages.offline.problem import build_problem
from swingopt.stages.offline.starts import spline_start
from swingopt.stages.offline.verify import missing_rows, verify, violation_times


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--offline", required=True, help="an offline.mcap whose swing is checked")
    parser.add_argument("--keypose", required=True, help="the keypose.mcap it was solved from")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("overrides", nargs="*")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    conf = compose(list(args.overrides))[0]
    off = conf.offline
    kp = read_artefact(args.keypose, "keypose")
    sm = build_swing_model(conf.robot, urdf=kp.attachment("robot.urdf").decode())
    key_q = np.array([p.q for _, p in kp.read(POSE_TOPIC, KeyPose)])
    sup = kp.read_first(SUPPORT_TOPIC, SupportPolygon)
    soles = {s: SolePose(s, sm.desc.soles[s].frame, np.array(o.xyz), o.yaw_rad)
             for s, o in (("left", sup.left_sole), ("right", sup.right_sole))}
    problem = build_problem(sm, key_q, soles, off)
    spline = read_artefact(args.offline, "offline").read_first(SPLINE_TOPIC, BSplineMessage)
    x = problem.start(spline.hit_time_s, logging.getLogger("benchmark"), spline_start(problem, spline))
    coll = problem.family_of(Collision)
    if coll is None:
        raise SystemExit("this config has no collision family (offline.collision=false): nothing to compare")
    exact_of = coll._held_dense

    def all_exact(swing):
        return coll.clearance(coll.pairs(swing.q)).numpy()

    def fresh_swing():
        problem._dense_seen = None  # a new swing object: no family cache holds it
        return problem.dense_swing(x, off.verify_rate_hz)

    def check(selection) -> tuple[float, float, float, list, dict]:
        coll._held_dense = selection
        t0 = time.perf_counter()
        selection(fresh_swing())
        held = time.perf_counter() - t0
        swing = fresh_swing()  # the round's check from scratch, the held pairs included
        t0 = time.perf_counter()
        found = violation_times(problem.families, swing, off.refine_trigger)
        missing_rows(problem.families, swing, off.refine_trigger)
        round_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        margins = verify(problem.families, problem.dense_swing(x, off.verify_rate_hz))
        final = time.perf_counter() - t0
        table = [(m.name, m.worst_margin, m.where, m.time_s) for m in margins]
        return held, round_s, final, table, {k: v.tolist() for k, v in found.items()}

    results: dict[str, list] = {"all exact": [], "bound": []}
    for _ in range(args.repeats):
        for name, selection in (("all exact", all_exact), ("bound", exact_of)):
            results[name].append(check(selection))
    coll._held_dense = exact_of
    n_held = len(coll.pairs.names)
    print(f"{args.offline}: {n_held} NLP pairs, {len(problem.dense_swing(x, off.verify_rate_hz).t)} times at "
          f"{off.verify_rate_hz:.0f} Hz; median of {args.repeats}, alternating, 1 torch thread")
    med = {k: [statistics.median(r[i] for r in v) for i in range(3)] for k, v in results.items()}
    for i, what in enumerate(("held pairs' clearance", "exchange round's check", "final verification")):
        a, b = med["all exact"][i], med["bound"][i]
        print(f"  {what:24s} all exact {a:7.3f} s   bound {b:7.3f} s   ratio {a / max(b, 1e-9):6.1f}x")
    same = all(r[3] == results["all exact"][0][3] and r[4] == results["all exact"][0][4] for v in results.values() for r in v)
    print(f"  the same margins (family, worst, where, time) and trigger times: {same}")


if __name__ == "__main__":
    main()
