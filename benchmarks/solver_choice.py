"""Which NLP solver for the offline swing problem: wall time, iterations and result per backend.

Run: ``python benchmarks/solver_choice.py [--backends slsqp,snopt,ipopt] [--quick]``.

Builds the swing NLP of Sec. III for JAXON (Table I key poses, constraint grid 20 Hz, ZMP
and collision families off), warm-starts it (minimum-jerk spline with t_h = 1.6 s, then
:meth:`SwingProblem.restore_soles`) and runs every selected backend on the same band
homotopy ``sole_band_m`` = 3e-3 -> 1e-3 -> 3e-4 -> 1e-4 (``sole_band_rad`` = 2 x band),
each band starting from the previous band's solution. ``--quick`` runs only the last band
(1e-4) from a shared warm start: the homotopy's 3e-4 solution computed once by SLSQP.

Prints one row per backend: total wall time, iterations, objective evaluations,
constraint (Jacobian) evaluations, racket normal speed at t_h [m/s], the worst violation
over all families at the final x, and the wall time relative to SLSQP's in the same run
(SLSQP is always run as the reference when it is not selected, unless ``--no-reference``).
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import sys
import time

import numpy as np

BANDS = (3e-3, 1e-3, 3e-4, 1e-4)


def build_problem(grid_rate_hz: float = 20.0):
    """The JAXON swing problem (Table I key poses) and its restored warm start x0."""
    from omegaconf import OmegaConf

    import swingopt.conf as conf
    from swingopt.pipeline.config import KeyposeConf, RobotConf
    from swingopt.robots.loader import build_swing_model
    from swingopt.stages.keypose import solve_key_poses
    from swingopt.stages.offline.problem import ProblemSettings, SwingProblem

    table = OmegaConf.load(conf.__path__[0] + "/keypose/table1.yaml")
    kp = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(KeyposeConf), table))
    sm = build_swing_model(RobotConf())
    _, soles, solved = solve_key_poses(kp, sm)
    keys = np.stack([s.q for s in solved])
    prob = SwingProblem(sm, keys, soles, ProblemSettings(grid_rate_hz=grid_rate_hz, use_zmp=False, use_collision=False))
    x0 = prob.restore_soles(prob.warm_start(1.6))
    return prob, x0


def set_band(prob, band: float) -> None:
    prob.s = dataclasses.replace(prob.s, sole_band_m=band, sole_band_rad=2 * band)


def final_metrics(prob, x) -> tuple[float, float]:
    """(racket normal speed at t_h [m/s], worst violation) at x."""
    from swingopt.stages.offline.solver import worst_violation

    z, t_h = prob.unpack(x)
    speed = float(prob.racket_normal_speed(prob.elim.control_points(z), t_h.reshape(1))[0])
    viol, _ = worst_violation(prob.hit_pose(x), prob.inequalities(x))
    return speed, viol


def run_backend(name: str, prob, x0: np.ndarray, bands, max_iterations: int, progress_every: int) -> dict:
    from swingopt.stages.offline.backends import BACKENDS

    solve = BACKENDS[name]
    tol = 1e-8 if name == "slsqp" else 1e-6  # SLSQP's ftol (its default in the pipeline) / SNOPT, IPOPT tolerances
    x, row = np.array(x0), {"backend": name, "wall": 0.0, "it": 0, "nfun": 0, "njac": 0, "ok": True, "status": []}
    for band in bands:
        set_band(prob, band)
        t0 = time.perf_counter()
        res = solve(prob, x, max_iterations=max_iterations, tolerance=tol, progress_every=progress_every)
        row["wall"] += time.perf_counter() - t0
        row["it"] = -1 if (res.iterations < 0 or row["it"] < 0) else row["it"] + res.iterations
        row["nfun"] += res.n_fun
        row["njac"] += res.n_jac
        row["ok"] &= res.success
        row["status"].append(res.status)
        x = res.x
        sp, vi = final_metrics(prob, x)
        logging.getLogger("swingopt").info("%s band %.0e: %s, %d it, %.1f s, speed %.3f m/s, worst violation %.1e",
                                           name, band, res.status, res.iterations, time.perf_counter() - t0, sp, vi)
    row["speed"], row["viol"] = final_metrics(prob, x)
    row["x"] = x
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--backends", default="slsqp,snopt,casadi_ipopt,ipopt", help="comma-separated names from BACKENDS")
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

    import torch

    from swingopt.stages.offline.backends import BACKENDS
    from swingopt.stages.offline.solver import solve_swing

    if args.threads:
        torch.set_num_threads(args.threads)
    names = [n.strip() for n in args.backends.split(",") if n.strip()]
    unknown = [n for n in names if n not in BACKENDS]
    if unknown:
        ap.error(f"unknown backend(s) {unknown}; known: {sorted(BACKENDS)}")
    if "slsqp" not in names and not args.no_reference:
        names.insert(0, "slsqp")

    t0 = time.perf_counter()
    prob, x0 = build_problem(args.grid_rate)
    print(f"problem: n_x = {prob.n_x}, grid {len(prob.grid)} samples, built in {time.perf_counter() - t0:.1f} s", flush=True)
    bands = BANDS
    if args.quick:
        set_band(prob, BANDS[0])
        for band in BANDS[:-1]:
            set_band(prob, band)
            x0 = solve_swing(prob, x0, max_iterations=args.max_iterations).x
        bands = BANDS[-1:]
        print(f"quick: shared warm start = SLSQP homotopy through band {BANDS[-2]:.0e}; timing band {BANDS[-1]:.0e} only", flush=True)

    rows = []
    for name in names:
        its = args.max_iterations if name == "slsqp" else args.sparse_max_iterations
        row = run_backend(name, prob, x0, bands, its, args.progress_every)
        rows.append(row)
        print(f"  {name}: {row['wall']:.1f} s, {'; '.join(row['status'])}", flush=True)

    ref = next((r["wall"] for r in rows if r["backend"] == "slsqp"), float("nan"))
    print()
    import os

    print(f"bands {', '.join(f'{b:.0e}' for b in bands)}; max iterations per band: SLSQP {args.max_iterations}, others {args.sparse_max_iterations}; "
          f"{os.cpu_count()} CPUs, torch threads {torch.get_num_threads()}, OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}")
    hdr = f"| {'backend':12s} | {'wall [s]':>8s} | {'iterations':>10s} | {'f evals':>7s} | {'c evals':>7s} | {'speed [m/s]':>11s} | {'worst viol.':>11s} | {'wall / SLSQP':>12s} | all bands converged |"
    print(hdr)
    print("|" + "|".join("-" * (len(c)) for c in hdr.split("|")[1:-1]) + "|")
    for r in rows:
        its = "n/a" if r["it"] < 0 else str(r["it"])
        print(f"| {r['backend']:12s} | {r['wall']:8.1f} | {its:>10s} | {r['nfun']:7d} | {r['njac']:7d} | {r['speed']:11.3f} | "
              f"{r['viol']:11.1e} | {r['wall'] / ref:12.2f} | {'yes' if r['ok'] else 'no':19s} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
