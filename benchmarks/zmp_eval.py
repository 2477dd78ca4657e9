"""Wall time of the batched full-dynamics ZMP on JAXON + racket, against a per-sample loop.

Run: ``python benchmarks/zmp_eval.py [--samples 1300] [--repeats 5]``. Prints the median
wall time of :func:`swingopt.robots.dynamics.zmp` (forward), of one reverse-mode backward
pass of ``zmp(...).sum()`` w.r.t. (q, qd, qdd), and the same two figures for a naive
Python loop calling ``zmp`` on one sample at a time, measured in the same run (the
loop with backward is timed on the first ``--loop-samples`` samples and scaled to T,
since the full loop takes about a minute; the printout says so).
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch
from _common import _median_time, default_robot, parse_timing_args, trajectory  # benchmarks/ is on sys.path when run as a script

from swingopt.robots.dynamics import zmp


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=1300)
    parser.add_argument("--loop-samples", type=int, default=130, help="samples timed in the per-sample fwd+bwd loop")
    args = parse_timing_args(parser, argv)
    sm, tree = default_robot()
    q, qd, qdd = trajectory(sm.kinematics.n_dof, args.samples)
    leaves = [x.clone().requires_grad_(True) for x in (q, qd, qdd)]

    def forward() -> torch.Tensor:
        with torch.no_grad():
            return zmp(tree, q, qd, qdd)

    def forward_backward() -> None:
        for x in leaves:
            x.grad = None
        zmp(tree, *leaves).sum().backward()

    def backward_only() -> float:
        out = zmp(tree, *leaves).sum()
        t0 = time.perf_counter()
        out.backward()
        return time.perf_counter() - t0

    def loop_forward() -> None:
        with torch.no_grad():
            torch.cat([zmp(tree, q[t : t + 1], qd[t : t + 1], qdd[t : t + 1]) for t in range(args.samples)])

    def loop_forward_backward() -> None:
        for x in leaves:
            x.grad = None
        total = sum(zmp(tree, leaves[0][t : t + 1], leaves[1][t : t + 1], leaves[2][t : t + 1]).sum() for t in range(n_loop))
        total.backward()

    n_loop = min(args.loop_samples, args.samples)
    t_fwd = _median_time(forward, args.repeats)
    t_fb = _median_time(forward_backward, args.repeats)
    backward_only()
    t_bwd = statistics.median(backward_only() for _ in range(args.repeats))
    loop_repeats = max(1, min(args.repeats, 2))
    t_loop_fwd = _median_time(loop_forward, loop_repeats)
    t_loop_fb = _median_time(loop_forward_backward, loop_repeats) * args.samples / n_loop

    print(f"JAXON + racket: {tree.n_links} links ({len(tree.massive)} with mass), n_dof = {sm.kinematics.n_dof}, "
          f"T = {args.samples} samples, torch {torch.__version__}, {torch.get_num_threads()} threads")
    print(f"zmp forward (no grad)          : {1e3 * t_fwd:9.2f} ms")
    print(f"zmp forward + backward         : {1e3 * t_fb:9.2f} ms")
    print(f"  backward pass alone          : {1e3 * t_bwd:9.2f} ms")
    print(f"per-sample loop, forward       : {1e3 * t_loop_fwd:9.2f} ms  (batched is {t_loop_fwd / t_fwd:6.1f}x faster)")
    print(f"per-sample loop, fwd + backward: {1e3 * t_loop_fb:9.2f} ms  (batched is {t_loop_fb / t_fb:6.1f}x faster)"
          + (f"  [timed on {n_loop} samples, scaled to {args.samples}]" if n_loop < args.samples else ""))


if __name__ == "__main__":
    main()
