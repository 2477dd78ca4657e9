"""Which NLP solver for the offline swing problem: wall time, iterations and result per backend.

Run: ``python benchmarks/solver_choice.py [--backends slsqp,snopt,ipopt] [--quick]``.

Builds the swing NLP of Sec. III for JAXON (Table I key poses, constraint grid 20 Hz, ZMP
and collision families off), warm-starts it (minimum-jerk spline with t_h = 1.6 s, then the
sole restoration) and runs every selected backend on the same band homotopy ``sole_band_m``
= 3e-3 -> 1e-3 -> 3e-4 -> 1e-4 (``sole_band_rad`` = 2 x band), each band starting from the
previous band's solution. ``--quick`` runs only the last band (1e-4) from a shared warm start:
the homotopy's 3e-4 solution computed once by SLSQP.

Prints one row per backend: total wall time, iterations, objective evaluations,
constraint (Jacobian) evaluations, racket normal speed at t_h [m/s], the worst violation
over all families at the final x, and the wall time relative to SLSQP's in the same run
(SLSQP is always run as the reference when it is not selected, unless ``--no-reference``).
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time

import numpy as np
import torch

from swingopt.pipeline.config import compose
from swingopt.robots.loader import build_swing_model
from swingopt.stages.keypose.stage import solve_key_poses
from swingopt.stages.offline.backends import BACKEND_MODULES, get_backend
from swingopt.stages.offline.backends.common import SolveOptions, worst_violation
from swingopt.stages.offline.families.sole import Sole
from swingopt.stages.offline.problem import SwingProblem, build_problem

BANDS = (3e-3, 1e-3, 3e-4, 1e-4)
LOG = logging.getLogger("swingopt")


def build(grid_rate_hz: float = 20.0) -> tuple[SwingProblem, Sole, np.ndarray]:
    """The JAXON swing problem (Table I key poses, ZMP and collision off), its sole family and the restored warm start x0."""
    conf, _ = compose([f"offline.grid_rate_hz={grid_rate_hz}", "offline.zmp=false", "offline.collision=false",
                       f"offline.sole_band_m={BANDS[0]}", f"offline.sole_band_rad={2 * BANDS[0]}"])
    sm = build_swing_model(conf.robot)
    _, soles, solved = solve_key_poses(conf.keypose, sm)
    prob = build_problem(sm, np.stack([s.q for s in solved]), soles, conf.offline)
    sole = prob.family_of(Sole)
    assert sole is not None
    return prob, sole, prob.start(1.6, LOG)


def final_metrics(prob: SwingProblem, x) -> tuple[float, float]:
    """(racket normal speed at t_h [m/s], worst violation) at x."""
    viol, _ = worst_violation(prob.equalities(x), prob.inequalities(x))
    return prob.speed_at_hit(x), viol


def run_backend(name: str, prob: SwingProblem, sole: Sole, x0: np.ndarray, bands, max_iterations: int, progress_every: int) -> dict:
    backend = get_backend(name)
    tol = 1e-8 if name == "slsqp" else 1e-6  # SLSQP's ftol (its measured setting) / SNOPT, IPOPT tolerances
    x, row = np.array(x0), {"backend": name, "wall": 0.0, "it": 0, "nfun": 0, "njac": 0, "ok": True, "status": []}
    for band in bands:
        sole.set_band(band)
        t0 = time.perf_counter()
        res = backend.solve(prob, x, SolveOptions(max_iterations, tol, None, progress_every))
        row["wall"] += time.perf_counter() - t0
        row["it"] = -1 if (res.iterations < 0 or row["it"] < 0) else row["it"] + res.iterations
        row["nfun"] += res.n_fun
        row["njac"] += res.n_jac
        row["ok"] &= res.success
        row["status"].append(res.status)
        x = res.x
        sp, vi = final_metrics(prob, x)
        LOG.info("%s band %.0e: %s, %d it, %.1f s, speed %.3f m/s, worst violation %.1e", name, band, res.status, res.iterations,
                 time.perf_counter() - t0, sp, vi)
    row["speed"], row["viol"] = final_metrics(prob, x)
    row["x"] = x
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--backends", default="slsqp,snopt,casadi_ipopt,ipopt", help="comma-separated names from BACKEND_MODULES")
    ap.add_argument("--quick", action="store_true", help="only the last band, from a shared warm start")
    ap.add_argument("--no-reference", action="store_true", help="do not add SLSQP when it is not selected")
    ap.add_argument("--max-iterations", type=int, default=100, help="SLSQP iterations per band (its measured setting)")
    ap.add_argument("--sparse-max-iterations", type=int, default=300,
                    help="major / IPOPT iterations per band for the other backends (they stop earlier when converged)")
    ap.add_argument("--progress-every", type=int, default=25)
    ap.add_argument("--grid-rate", type=float, default=20.0)
    ap.add_argument("--threads", type=int, default=0, help="torch intra-op threads (0: torch's default)")
    ap.add_argument("-v", "--verbose", action="store_true", help="log progress")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, format="%(asctime)s %(message)s")
    if args.threads:
        torch.set_num_threads(args.threads)
    names = [n.strip() for n in args.backends.split(",") if n.strip()]
    unknown = [n for n in names if n not in BACKEND_MODULES]
    if unknown:
        ap.error(f"unknown backend(s) {unknown}; known: {sorted(BACKEND_MODULES)}")
    if "slsqp" not in names and not args.no_reference:
        names.insert(0, "slsqp")

    t0 = time.perf_counter()
    prob, sole, x0 = build(args.grid_rate)
    print(f"problem: n_x = {prob.n_x}, grid {len(prob.grid)} samples, built in {time.perf_counter() - t0:.1f} s", flush=True)
    bands = BANDS
    if args.quick:
        for band in BANDS[:-1]:
            sole.set_band(band)
            x0 = get_backend("slsqp").solve(prob, x0, SolveOptions(args.max_iterations, 1e-8, None, 10**9)).x
        bands = BANDS[-1:]
        print(f"quick: shared warm start = SLSQP homotopy through band {BANDS[-2]:.0e}; timing band {BANDS[-1]:.0e} only", flush=True)

    rows = []
    for name in names:
        its = args.max_iterations if name == "slsqp" else args.sparse_max_iterations
        row = run_backend(name, prob, sole, x0, bands, its, args.progress_every)
        rows.append(row)
        print(f"  {name}: {row['wall']:.1f} s, {'; '.join(row['status'])}", flush=True)
    print_table(rows, bands, args)
    return 0


def print_table(rows: list[dict], bands, args) -> None:
    """The result table, wall times relative to SLSQP's."""
    ref = next((r["wall"] for r in rows if r["backend"] == "slsqp"), float("nan"))
    print()
    print(f"bands {', '.join(f'{b:.0e}' for b in bands)}; max iterations per band: SLSQP {args.max_iterations}, others "
          f"{args.sparse_max_iterations}; {os.cpu_count()} CPUs, torch threads {torch.get_num_threads()}, "
          f"OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}")
    hdr = (f"| {'backend':12s} | {'wall [s]':>8s} | {'iterations':>10s} | {'f evals':>7s} | {'c evals':>7s} | {'speed [m/s]':>11s} | "
           f"{'worst viol.':>11s} | {'wall / SLSQP':>12s} | all bands converged |")
    print(hdr)
    print("|" + "|".join("-" * (len(c)) for c in hdr.split("|")[1:-1]) + "|")
    for r in rows:
        its = "n/a" if r["it"] < 0 else str(r["it"])
        print(f"| {r['backend']:12s} | {r['wall']:8.1f} | {its:>10s} | {r['nfun']:7d} | {r['njac']:7d} | {r['speed']:11.3f} | "
              f"{r['viol']:11.1e} | {r['wall'] / ref:12.2f} | {'yes' if r['ok'] else 'no':19s} |")


if __name__ == "__main__":
    sys.exit(main())
