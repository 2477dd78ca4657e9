"""Benchmark of the offline swing optimisation (paper preset), with a finite-difference baseline.

Prints: wall time, solver evaluations, function / Jacobian evaluation times, speed at t_h
and peak speed, the kinematic speed bound, the worst margin of every family on the 1 kHz
grid; then the same NLP (first band of the schedule, same solver, same start, same
iteration cap) with every gradient and Jacobian from forward finite differences of the
values instead of torch, and the ratio of the two, measured in the same run.

    python benchmarks/offline_opt.py                 # paper preset
    python benchmarks/offline_opt.py --preset extended
    python benchmarks/offline_opt.py --fd-evals 40   # cap of the finite-difference run
"""

from __future__ import annotations

import argparse
import logging
import time

import numpy as np
import torch
from omegaconf import OmegaConf

import swingopt.conf as conf_pkg
from swingopt.pipeline.config import KeyposeConf, OfflineConf, RobotConf
from swingopt.robots.dynamics import zmp
from swingopt.robots.loader import build_swing_model
from swingopt.stages.keypose import solve_key_poses
from swingopt.stages.offline.backends import BACKENDS
from swingopt.stages.offline.problem import FamilyEval
from swingopt.stages.offline.speed_bound import speed_bound
from swingopt.stages.offline.stage import build_problem, margin_table, problem_settings, solve_offline
from swingopt.stages.offline.verify import verify


class FiniteDifferenceProblem:
    """The same problem with derivatives from forward differences of the values (step h)."""

    def __init__(self, prob, h: float = 1e-7) -> None:
        self.p, self.h = prob, h
        self.__dict__.update({k: getattr(prob, k) for k in ("n_x", "nz", "s", "elim", "K", "km", "spline", "unpack", "racket_normal_speed", "control_points")})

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

    def hit_pose(self, x):
        exact = self.p.hit_pose(x)
        _, jac = self._fd(lambda y: self.p.hit_pose(y).values, x)
        return FamilyEval("hit_pose", exact.values, jac, exact.times, exact.labels)

    def inequalities(self, x):
        exact = self.p.inequalities(x)
        vals, jac = self._fd(self.p.inequality_values, x)
        out, k = [], 0
        for fam in exact:
            n = len(fam.values)
            out.append(FamilyEval(fam.name, vals[k:k + n], jac[k:k + n], fam.times, fam.labels))
            k += n
        return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--preset", default="paper", choices=["paper", "extended"])
    ap.add_argument("--fd-evals", type=int, default=30, help="iteration cap of both runs of the FD comparison")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    logging.basicConfig(level=logging.WARNING)
    off = OfflineConf(**OmegaConf.to_container(OmegaConf.load(f"{conf_pkg.__path__[0]}/offline/paper.yaml")))
    if args.preset == "extended":
        off = OfflineConf(**{**vars(off), "preset": "extended", "torque_limit_fraction": 0.8, "friction_mu": 0.5, "yaw_moment": True})
    kp = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(KeyposeConf), OmegaConf.load(f"{conf_pkg.__path__[0]}/keypose/table1.yaml")))
    sm = build_swing_model(RobotConf())
    _, soles, solved = solve_key_poses(kp, sm)
    keys = np.stack([s.q for s in solved])
    prob, tree, pairs = build_problem(sm, keys, soles, off)

    t0 = time.perf_counter()
    x, results = solve_offline(prob, off, logging.getLogger("bench"), zmp_fn=lambda q, qd, qdd: zmp(tree, q, qd, qdd), capsule_fn=pairs)
    wall = time.perf_counter() - t0
    margins = verify(prob, x, off.verify_rate_hz, zmp_fn=lambda q, qd, qdd: zmp(tree, q, qd, qdd), capsule_fn=pairs,
                     max_sole_drift_m=off.max_sole_drift_m, max_sole_drift_rad=off.max_sole_drift_rad)
    p = prob.control_points(x)
    _, t_h = prob.unpack(x)
    ts = prob.spline.sample_times(500.0)
    speeds = prob.racket_normal_speed(p, ts).detach().numpy()
    v_hit = float(prob.racket_normal_speed(p, t_h.reshape(1))[0])
    bound = speed_bound(sm, prob.spline.evaluate(p, t_h.reshape(1).detach())[0].numpy(), [s.frame for s in soles.values()])
    print(f"preset {args.preset}: solver {off.solver} (refinements: {off.refine_solver}), {prob.n_x} variables, "
          f"grid {len(prob.grid)} times + {prob.grid_size() - len(prob.grid)} added by the exchange loop")
    print(f"wall time (solve incl. schedule and refinements): {wall:.1f} s")
    print(f"runs: {len(results)}, iterations: {' + '.join(str(r.iterations) if r.iterations >= 0 else '?' for r in results)}, evaluations: f {sum(r.n_fun for r in results)}, jac {sum(r.n_jac for r in results)}; "
          f"time in f {sum(r.fun_time_s for r in results):.1f} s, in constraints+Jacobians {sum(r.jac_time_s for r in results):.1f} s")
    print(f"t_h = {float(t_h):.3f} s, speed at t_h = {v_hit:.2f} m/s, peak = {speeds.max():.2f} m/s at {float(ts[int(np.argmax(speeds))]):.3f} s"
          f" (paper: t_h 1.596 s, 14.6 m/s)")
    print(f"kinematic speed bound at theta_h: {bound.speed:.2f} m/s, achieved / bound = {v_hit / bound.speed:.3f}")
    print(margin_table(margins))

    # finite-difference baseline on the first band, same start, same cap
    solve = BACKENDS[off.solver]
    first = (off.band_schedule or [off.sole_band_m])[0]
    x0 = prob.restore_soles(prob.warm_start(off.hit_time_init_s))
    prob.set_grid(torch.linspace(0.0, off.duration_s, int(np.ceil(off.duration_s * off.grid_rate_hz)) + 1, dtype=torch.float64))
    prob.s = problem_settings(off, first)
    t0 = time.perf_counter()
    ex = solve(prob, x0, max_iterations=args.fd_evals, tolerance=off.tolerance, progress_every=10**9)
    t_exact = time.perf_counter() - t0
    fd = FiniteDifferenceProblem(prob)
    t0 = time.perf_counter()
    fdr = solve(fd, x0, max_iterations=args.fd_evals, tolerance=off.tolerance, progress_every=10**9)
    t_fd = time.perf_counter() - t0
    per_exact = ex.jac_time_s / max(ex.n_jac, 1)
    per_fd = fdr.jac_time_s / max(fdr.n_jac, 1)
    print(f"first band ({first:g} m), cap {args.fd_evals}: exact derivatives {t_exact:.1f} s ({ex.n_jac} Jacobians, {per_exact * 1e3:.0f} ms each), "
          f"finite differences {t_fd:.1f} s ({fdr.n_jac} Jacobians, {per_fd * 1e3:.0f} ms each)")
    print(f"ratio finite differences / exact: wall {t_fd / t_exact:.1f}x, per Jacobian {per_fd / per_exact:.1f}x")


if __name__ == "__main__":
    main()
