"""Benchmark of the offline swing optimisation (a preset), with a finite-difference baseline.

Prints: wall time, solver evaluations, function / Jacobian evaluation times, speed at t_h
and peak speed, the kinematic speed bound, the worst margin of every family on the 1 kHz
grid; then the same NLP (first band of the schedule, same solver, same start, same
iteration cap) with every gradient and Jacobian from forward finite differences of the
values instead of torch (each family's :meth:`~swingopt.stages.offline.families.base.Family.values`,
the same definition as its rows), and the ratio of the two, measured in the same run.

    python benchmarks/offline_opt.py                 # paper preset
    python benchmarks/offline_opt.py --preset extended
    python benchmarks/offline_opt.py --fd-evals 40   # cap of the finite-difference run
    python benchmarks/offline_opt.py offline.grid_rate_hz=5 offline.refinements=0 --fd-evals 3   # a quick look
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import time

import numpy as np
import torch

from swingopt.pipeline.config import compose
from swingopt.robots.loader import build_swing_model
from swingopt.stages.keypose.stage import solve_key_poses
from swingopt.stages.offline.backends import get_backend
from swingopt.stages.offline.backends.common import SolveOptions
from swingopt.stages.offline.families.base import FamilyEval
from swingopt.stages.offline.families.sole import Sole
from swingopt.stages.offline.problem import SwingProblem, build_problem
from swingopt.stages.offline.stage import solve, verify_swing
from swingopt.stages.offline.verify import margin_table


class FiniteDifferenceProblem:
    """The same problem with derivatives from forward differences of the values (step h)."""

    def __init__(self, prob: SwingProblem, h: float = 1e-7) -> None:
        self.p, self.h = prob, h

    def __getattr__(self, name):
        return getattr(self.p, name)

    def _fd(self, fun, x):
        f0 = np.atleast_1d(fun(x))
        jac = np.empty((f0.size, len(x)))
        for i in range(len(x)):
            xp = np.array(x, float)
            xp[i] += self.h
            jac[:, i] = (np.atleast_1d(fun(xp)) - f0) / self.h
        return f0, jac

    def objective(self, x):
        f, g = self._fd(self.p.objective_value, x)
        return float(f[0]), g[0]

    def equalities(self, x) -> FamilyEval:
        exact = self.p.equalities(x)
        _, jac = self._fd(lambda y: self.p.equalities(y).values, x)
        return dataclasses.replace(exact, jac=jac)

    def inequalities(self, x) -> list[FamilyEval]:
        exact = self.p.inequalities(x)
        vals, jac = self._fd(self.p.inequality_values, x)
        out, k = [], 0
        for fam in exact:
            n = len(fam.values)
            out.append(dataclasses.replace(fam, values=vals[k:k + n], jac=jac[k:k + n]))
            k += n
        return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--preset", default="paper", choices=["paper", "paper_cwc", "extended"])
    ap.add_argument("--fd-evals", type=int, default=30, help="iteration cap of both runs of the FD comparison")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("overrides", nargs="*", help="config overrides, e.g. offline.grid_rate_hz=5")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    logging.basicConfig(level=logging.WARNING)
    log = logging.getLogger("bench")
    conf, _ = compose([f"offline={args.preset}", *args.overrides])
    off = conf.offline
    sm = build_swing_model(conf.robot)
    _, soles, solved = solve_key_poses(conf.keypose, sm)
    keys = np.stack([s.q for s in solved])
    prob = build_problem(sm, keys, soles, off)

    t0 = time.perf_counter()
    solution = solve(prob, off, log)
    wall = time.perf_counter() - t0
    x, results = solution.x, solution.results
    margins = verify_swing(prob, x, off, log)
    p = prob.control_points(x)
    t_h = float(prob.unpack(x)[1])
    ts = prob.spline.sample_times(500.0)
    with torch.no_grad():
        speeds = prob.racket_normal_speed(p, ts).numpy()
    print(f"preset {args.preset}: solver {off.solver} (refinements: {off.refine_solver}), {prob.n_x} variables, "
          f"grid {len(prob.grid)} times + {prob.grid_size() - len(prob.grid)} added by the exchange loop")
    print(f"wall time (solve incl. schedule and refinements): {wall:.1f} s")
    its = " + ".join(str(r.iterations) if r.iterations >= 0 else "?" for r in results)
    print(f"runs: {len(results)}, iterations: {its}, evaluations: f {sum(r.n_fun for r in results)}, jac {sum(r.n_jac for r in results)}; "
          f"time in f {sum(r.fun_time_s for r in results):.1f} s, in constraints+Jacobians {sum(r.jac_time_s for r in results):.1f} s")
    print(f"t_h = {t_h:.3f} s, speed at t_h = {prob.speed_at_hit(x):.2f} m/s, peak = {speeds.max():.2f} m/s at "
          f"{float(ts[int(np.argmax(speeds))]):.3f} s (paper: t_h 1.596 s, 14.6 m/s)")
    print(margin_table(margins))

    # finite-difference baseline on the first band, same start, same cap
    first = (off.band_schedule or [off.sole_band_m])[0]
    fresh = build_problem(sm, keys, soles, off)
    x0 = fresh.start(off.hit_time_init_s, log)
    sole = fresh.family_of(Sole)
    if sole is not None:
        sole.set_band(first)
    backend = get_backend(off.solver)
    options = SolveOptions(args.fd_evals, off.tolerance, off.optimality_tolerance, 10**9)
    t0 = time.perf_counter()
    ex = backend.solve(fresh, x0, options)
    t_exact = time.perf_counter() - t0
    t0 = time.perf_counter()
    fdr = backend.solve(FiniteDifferenceProblem(fresh), x0, options)  # type: ignore[arg-type]  # duck-typed SwingProblem
    t_fd = time.perf_counter() - t0
    per_exact = ex.jac_time_s / max(ex.n_jac, 1)
    per_fd = fdr.jac_time_s / max(fdr.n_jac, 1)
    print(f"first band ({first:g} m), cap {args.fd_evals}: exact derivatives {t_exact:.1f} s ({ex.n_jac} Jacobians, "
          f"{per_exact * 1e3:.0f} ms each), finite differences {t_fd:.1f} s ({fdr.n_jac} Jacobians, {per_fd * 1e3:.0f} ms each)")
    print(f"ratio finite differences / exact: wall {t_fd / t_exact:.1f}x, per Jacobian {per_fd / per_exact:.1f}x")


if __name__ == "__main__":
    main()
