"""Helpers shared by the benchmark scripts (run them from the repository root: python benchmarks/<name>.py)."""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable, Sequence

import torch

from swingopt.pipeline.config import compose
from swingopt.robots.dynamics import RigidBodyTree
from swingopt.robots.loader import SwingModel, build_swing_model


def _median_time(fn: Callable[[], object], repeats: int) -> float:
    """Median wall time [s] of ``fn()`` over ``repeats`` calls (after one warm-up call)."""
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def trajectory(n_dof: int, samples: int, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """A smooth random trajectory q(t) = q0 + a sin(w t + phi) over 1.3 s, with exact qd, qdd: 3 x (T, n_dof)."""
    g = torch.Generator().manual_seed(seed)
    t = torch.linspace(0.0, 1.3, samples, dtype=torch.float64).unsqueeze(-1)
    q0 = 0.2 * torch.randn(n_dof, generator=g, dtype=torch.float64)
    q0[2] = 1.0
    amp = 0.3 * torch.rand(n_dof, generator=g, dtype=torch.float64)
    w = 2.0 + 6.0 * torch.rand(n_dof, generator=g, dtype=torch.float64)
    phi = 6.28 * torch.rand(n_dof, generator=g, dtype=torch.float64)
    arg = w * t + phi
    return q0 + amp * torch.sin(arg), amp * w * torch.cos(arg), -amp * w**2 * torch.sin(arg)


def parse_timing_args(parser: argparse.ArgumentParser, argv: Sequence[str] | None) -> argparse.Namespace:
    """Add ``--repeats`` and ``--threads`` to ``parser``, parse ``argv`` and apply ``--threads`` (0: torch's default)."""
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=0, help="torch intra-op threads (0: torch default)")
    args = parser.parse_args(argv)
    if args.threads > 0:
        torch.set_num_threads(args.threads)
    return args


def default_robot() -> tuple[SwingModel, RigidBodyTree]:
    """The default robot (the composed config's ``robot``) and its rigid-body tree."""
    sm = build_swing_model(compose([])[0].robot)
    return sm, RigidBodyTree(sm.kinematics, sm.urdf)
