"""Multi-start spread of the offline NLP (issue 10): N starts perturbed in t_h and in the joint control points.

Start 0 is the stage's own (minimum-jerk spline through the key poses, hit at ``offline.hit_time_init_s``); start
k >= 1 is the minimum-jerk spline hit at t_h ~ U(init - dt, init + dt) (clipped to the bounds; t_h fixed with
``--fixed-hit-time``) with every joint's free coefficients moved by sigma x (upper - lower) x N(0, 1). Each start goes
through the stage's ``solve`` (sole restoration, main solve, exchange re-solves) and the 1 kHz verification; the Eq. 12
rows are swingopt's (``plain``) or the Bernstein rows of robots/spline_hull.py (``bernstein``, prototyped in
benchmarks/peer_drake.py: ``set_eq12_rows``). Prints one line per start, then best / median / worst per hull.

    OMP_NUM_THREADS=1 python benchmarks/multistart.py                                  # kinematic subset, t_h free, N = 8
    OMP_NUM_THREADS=1 python benchmarks/multistart.py --fixed-hit-time                 # the peer problem (t_h = 1.596 s)
    OMP_NUM_THREADS=1 python benchmarks/multistart.py --preset paper_cwc --hull bernstein   # about 3 min per start
"""

from __future__ import annotations

import argparse
import logging
import statistics
import time

import numpy as np
import torch
from peer_drake import HIT_TIME, compose_config, set_eq12_rows, use_start

from swingopt.robots.loader import build_swing_model
from swingopt.stages.keypose.stage import solve_key_poses
from swingopt.stages.offline.problem import build_problem
from swingopt.stages.offline.stage import solve
from swingopt.stages.offline.verify import verify

log = logging.getLogger("swingopt")


def starts(prob, off, n: int, sigma: float, dt: float, fixed: bool, seed: int) -> list[np.ndarray]:
    """Start 0 the stage's own warm start, then n - 1 perturbed ones (x of ``prob``)."""
    rng = np.random.default_rng(seed)
    lo, hi = off.hit_time_bounds_s
    lim = prob.km.limits
    span = np.r_[np.zeros(6), lim.upper - lim.lower]  # (K,) the root is left to the sole restoration
    out = [prob.warm_start(off.hit_time_init_s)]
    for _ in range(n - 1):
        t_h = off.hit_time_init_s if fixed else float(np.clip(off.hit_time_init_s + rng.uniform(-dt, dt), lo + 1e-3, hi - 1e-3))
        x = prob.warm_start(t_h)
        z = x[: prob.nz].reshape(prob.elim.n_free, prob.K) + sigma * span * rng.standard_normal((prob.elim.n_free, prob.K))
        out.append(np.r_[z.reshape(-1), t_h])
    return out


def solve_from(sm, key_q, soles, off, hull: str, x0: np.ndarray) -> dict:
    """One start through the stage's solve (sole restoration, main solve, exchange) and the 1 kHz verification."""
    prob = build_problem(sm, key_q, soles, off)
    if hull != "plain":
        set_eq12_rows(prob, hull)
    use_start(prob, x0)
    t0, c0 = time.perf_counter(), time.process_time()
    solution = solve(prob, off, log)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    x = solution.x
    margins = verify(prob.families, prob.dense_swing(x, off.verify_rate_hz))
    failed = [m.name for m in margins if m.hard and not m.ok]
    return {"objective": prob.objective_value(x), "speed": prob.speed_at_hit(x), "t_h": float(prob.unpack(x)[1]), "wall": wall, "cpu": cpu,
            "status": f"{solution.last.solver}: {solution.last.status}", "solves": len(solution.results), "verified": not failed,
            "failed": failed}


def summary(name: str, rows: list[dict]) -> None:
    """Best / median / worst of the objective (with that start's speed) and the time over the starts."""
    ok = [r for r in rows if r["verified"]]
    print(f"\n{name}: {len(ok)} of {len(rows)} starts verified at 1 kHz")
    if not ok:
        return
    by = sorted(ok, key=lambda r: r["objective"])
    med = by[(len(by) - 1) // 2]
    for tag, r in (("best", by[0]), ("median", med), ("worst", by[-1])):
        print(f"  {tag:6s} objective {r['objective']:+.4f}  speed {r['speed']:.3f} m/s  t_h {r['t_h']:.3f} s")
    speeds = [r["speed"] for r in ok]
    print(f"  speed at t_h: best {max(speeds):.3f}  median {statistics.median(speeds):.3f}  worst {min(speeds):.3f} m/s")
    wall, cpu = statistics.median(r["wall"] for r in rows), statistics.median(r["cpu"] for r in rows)
    print(f"  time per start: median wall {wall:.1f} s, CPU {cpu:.1f} s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--preset", default="paper", help="offline preset; with 'paper' the kinematic subset unless --full")
    ap.add_argument("--full", action="store_true", help="keep ZMP and collision (the whole preset)")
    ap.add_argument("--hull", default="plain,bernstein", help="comma list of Eq. 12 rows: plain, bernstein (see peer_drake.HULLS)")
    ap.add_argument("-n", type=int, default=8, help="starts (start 0: the stage's own)")
    ap.add_argument("--sigma", type=float, default=0.05, help="joint coefficient noise, fraction of the joint's range")
    ap.add_argument("--dt", type=float, default=0.15, help="t_h of the starts within +-dt of offline.hit_time_init_s [s]")
    ap.add_argument("--fixed-hit-time", action="store_true", help=f"t_h pinned at {HIT_TIME} s (the peer problem)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("overrides", nargs="*")
    args = ap.parse_args()
    torch.set_num_threads(1)
    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(message)s")
    over = [f"offline={args.preset}"] + ([] if args.full or args.preset != "paper" else ["offline.zmp=false", "offline.collision=false"])
    if args.fixed_hit_time:
        over += [f"offline.hit_time_init_s={HIT_TIME}", f"offline.hit_time_bounds_s=[{HIT_TIME - 1e-9},{HIT_TIME + 1e-9}]"]
    conf = compose_config(over + args.overrides)
    off = conf.offline
    sm = build_swing_model(conf.robot)
    _, soles, solved = solve_key_poses(conf.keypose, sm)
    key_q = np.array([s.q for s in solved])
    ref = build_problem(sm, key_q, soles, off)
    xs = starts(ref, off, args.n, args.sigma, args.dt, args.fixed_hit_time, args.seed)
    print(f"{' '.join(over + args.overrides)}: {args.n} starts (sigma {args.sigma}, t_h +-{0 if args.fixed_hit_time else args.dt} s), "
          f"solver {off.solver}, refine {off.refine_solver}")
    for hull in args.hull.split(","):
        rows = []
        for k, x0 in enumerate(xs):
            r = solve_from(sm, key_q, soles, off, hull, x0)
            rows.append(r)
            print(f"{hull:10s} start {k}: t_h0 {x0[-1]:.3f}  objective {r['objective']:+.4f}  speed {r['speed']:.3f} m/s  "
                  f"t_h {r['t_h']:.3f} s  "
                  f"{r['wall']:.1f} s wall / {r['cpu']:.1f} s CPU  {'verified' if r['verified'] else 'FAILED ' + ','.join(r['failed'])}  "
                  f"({r['solves']} solves, {r['status']})", flush=True)
        summary(hull, rows)


if __name__ == "__main__":
    main()
