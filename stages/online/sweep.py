"""The Delta r sweep (``online.sweep``): the largest feasible rate per direction by bisection, and the success map.

Tasks, run by joblib (``sweep.n_jobs`` processes, loky): one per (method, direction) for the bisections (its probes
depend on each other) and one per (method, map row) for the map. Each task loads its own
:class:`~swingopt.stages.online.case.CaseWorld` (the swing model, the plan, the physics: a few seconds) and runs its
cases, each with its own PyBullet client and method object, so no state passes between cases or jobs. A tqdm bar
counts the cases as the tasks finish.

Bisection on the grid of ``resolution_m_s``: with N = floor(max_rate / resolution), the bracket starts at
[0, N + 1] steps (0: the unmodified swing, taken as feasible; N + 1: beyond the range, taken as infeasible) and
each probe halves it, so at most ceil(log2(N + 1)) cases find the largest successful rate lo and the first failing
one lo + 1 (None when lo = N: the whole range succeeded). It assumes success is monotonic in the rate along the
direction; the map shows where it is not.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from joblib import Parallel, delayed
from tqdm import tqdm

from swingopt.pipeline.threads import set_threads
from swingopt.stages.online.case import CaseSpec, load_world, run_case
from swingopt.stages.online.linear import Sensitivities
from swingopt.stages.online.messages import Bisection, OnlineCase, OnlineSweep

UNIT = {"+x": (1.0, 0.0), "-x": (-1.0, 0.0), "+z": (0.0, 1.0), "-z": (0.0, -1.0)}
"""The drift direction [x, z] of each bisection."""


@dataclass(frozen=True)
class SweepTask:
    """One joblib task: a bisection (``direction``) or a row of the map (``cells`` [(x, z)] [m/s])."""

    method: str
    kind: str
    direction: str | None
    cells: tuple[tuple[float, float], ...]


def steps(max_rate_m_s: float, resolution_m_s: float) -> int:
    """N, the largest multiple of the resolution within the range."""
    return int(math.floor(max_rate_m_s / resolution_m_s + 1e-9))


def map_axes(sweep: Any) -> tuple[np.ndarray, np.ndarray]:
    """The map's Delta r_x and Delta r_z values [m/s]."""
    nx, nz = (int(n) for n in sweep.map_points)
    (x0, x1), (z0, z1) = sweep.map_x_m_s, sweep.map_z_m_s
    return np.linspace(float(x0), float(x1), nx), np.linspace(float(z0), float(z1), nz)


def tasks(conf: Any) -> list[SweepTask]:
    """Every task of the configured sweep, for every method."""
    sw, out = conf.online.sweep, []
    xs, zs = map_axes(sw)
    for method in conf.online.methods:
        out += [SweepTask(method, "bisection", d, ()) for d in sw.directions]
        if sw.map:
            out += [SweepTask(method, "map", None, tuple((float(x), float(z)) for x in xs)) for z in zs]
    return out


def bisect(world, method: str, direction: str, resolution: float, n_steps: int) -> list[OnlineCase]:
    """The probes of one direction's bisection, in order (see the module docstring)."""
    ux, uz = UNIT[direction]
    lo, hi, probes = 0, n_steps + 1, []
    while hi - lo > 1:
        mid = (lo + hi) // 2
        rate = round(mid * resolution, 10)
        case = run_case(world, CaseSpec(method, (ux * rate, uz * rate), "bisection", direction)).message
        probes.append(case)
        lo, hi = (mid, hi) if case.success else (lo, mid)
    return probes


def run_task(conf: Any, offline_path: str, sens: Sensitivities | None, task: SweepTask) -> tuple[SweepTask, list[OnlineCase]]:
    """One task in a worker: its own world, then its cases."""
    set_threads(conf.torch_threads)  # torch and numpy's BLAS, per job: workers are reused
    world = load_world(conf, offline_path, sens)
    sw = conf.online.sweep
    if task.kind == "bisection":
        assert task.direction is not None
        return task, bisect(world, task.method, task.direction, sw.resolution_m_s, steps(sw.max_rate_m_s, sw.resolution_m_s))
    return task, [run_case(world, CaseSpec(task.method, cell, "map", None)).message for cell in task.cells]


def largest(probes: list[OnlineCase], direction: str, resolution: float, n_steps: int, t_end: float) -> Bisection:
    """The bisection's result from its probes."""
    ok = [abs(sum(c.delta_r_m_s)) for c in probes if c.success]
    bad = [abs(sum(c.delta_r_m_s)) for c in probes if not c.success]
    best = max(ok, default=0.0)
    return Bisection(direction=direction, largest_success_m_s=best, first_failure_m_s=min(bad) if bad else None,
                     displacement_m=best * t_end, probes=probes)


def run_sweep(conf: Any, offline_path: Path | str, sens: Sensitivities | None, t_end: float) -> dict[str, OnlineSweep]:
    """The configured sweep of every method (joblib over :func:`tasks`, a tqdm bar over the cases)."""
    sw, t0 = conf.online.sweep, time.perf_counter()
    n_steps = steps(sw.max_rate_m_s, sw.resolution_m_s)
    todo = tasks(conf)
    per_bisection = max(1, math.ceil(math.log2(n_steps + 1)))
    total = sum(per_bisection if t.kind == "bisection" else len(t.cells) for t in todo)
    done: list[tuple[SweepTask, list[OnlineCase]]] = []
    with tqdm(total=total, desc="online sweep", unit="case", disable=not sw.progress) as bar:
        for task, cases in _parallel(conf, str(offline_path), sens, todo):
            done.append((task, cases))
            bar.update(len(cases))
    wall = time.perf_counter() - t0
    xs, zs = map_axes(sw)
    out = {}
    for method in conf.online.methods:
        mine = [(t, c) for t, c in done if t.method == method]
        bis = {t.direction: largest(c, str(t.direction), sw.resolution_m_s, n_steps, t_end) for t, c in mine if t.kind == "bisection"}
        rows = {t.cells[0][1]: c for t, c in mine if t.kind == "map"}
        cells = [case for z in zs if sw.map for case in rows[float(z)]]
        out[method] = OnlineSweep(method=method, update_period_s=conf.online.update_period_s, last_update_s=t_end, ball=conf.online.ball,
                                  resolution_m_s=sw.resolution_m_s, max_rate_m_s=n_steps * sw.resolution_m_s,
                                  bisections=[bis[d] for d in sw.directions], map_x_m_s=xs.tolist() if sw.map else [],
                                  map_z_m_s=zs.tolist() if sw.map else [], map_cases=cells, wall_time_s=wall, n_jobs=sw.n_jobs)
    return out


def _parallel(conf: Any, path: str, sens: Sensitivities | None, todo: list[SweepTask]) -> Iterator[tuple[SweepTask, list[OnlineCase]]]:
    """The tasks' results as they finish (in this process when ``n_jobs`` is 1)."""
    if conf.online.sweep.n_jobs == 1:
        yield from (run_task(conf, path, sens, t) for t in todo)
        return
    yield from Parallel(n_jobs=conf.online.sweep.n_jobs, return_as="generator_unordered")(
        delayed(run_task)(conf, path, sens, t) for t in todo)
