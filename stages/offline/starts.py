"""Where the offline NLP starts, and the best of several starts (``offline.starts``).

* The first start is the minimum-jerk spline through the key poses (:meth:`SwingProblem.warm_start`,
  hit at ``offline.hit_time_init_s``), or a solved swing (``offline.start_from``, or the ``start``
  argument of :func:`solve_offline`: a warm-started neighbour, e.g. a pattern of the grid whose
  hitting pose moved a few centimetres). A solved swing is projected onto this problem's Eq. 10 ends
  and moved onto its hitting key pose by the least-jerk change (:func:`spline_start`); each family's
  start then applies (the soles restored, the torque rows screened).
* Starts 1 .. N-1 perturb the first: t_h uniform within +- ``offline.start_hit_time_spread_s`` (the
  minimum-jerk spline at that t_h, or the solved swing's curves kept), every joint's free
  coefficients moved by ``offline.start_sigma`` x (upper - lower) x N(0, 1) (seed
  ``offline.start_seed``); the root is left to the sole restoration.
* Every start goes through the whole solve (main solve and exchange loop, :mod:`.exchange`) and the
  dense check on a problem of its own (put first in ``exchange``'s state where given: a neighbour's grid times, rows and
  pairs, :func:`apply_state`); ``offline.start_jobs`` > 1 solves them in parallel processes
  (joblib). The kept swing is the verified one (every hard family passes) with the lowest objective;
  when none verifies, the lowest objective (the stage then fails on its margins). The spread goes
  into ``/offline/starts`` (:class:`~.messages.StartsLog`).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import torch
from joblib import Parallel, delayed

from swingopt.robots.loader import SwingModel
from swingopt.robots.support import SolePose
from swingopt.stages.offline.backends import get_backend
from swingopt.stages.offline.exchange import Solution, solve_with_exchange
from swingopt.stages.offline.families.collision import Collision
from swingopt.stages.offline.families.contact import MarginFamily
from swingopt.stages.offline.messages import BSplineMessage, ExchangeFamily, ExchangeGrid, FamilyMargin, StartRun, StartsLog
from swingopt.stages.offline.problem import SwingProblem, build_problem
from swingopt.stages.offline.verify import verify

__all__ = ["OfflineResult", "StartResult", "onto_hit_pose", "perturbed_starts", "solve_offline", "spline_start"]


@dataclass(frozen=True)
class StartResult:
    """One start's solve, without its problem object (it crosses process boundaries).

    Attributes:
        index: 0 for the first start.
        hit_time_start_s: t_h of the start [s].
        solution: its solves and final point.
        margins: the dense check of the final point.
        objective, speed_at_hit_m_s, hit_time_s: Eq. 9, the speed at t_h [m/s] and t_h [s] there.
        wall_time_s: its solves [s].
        verified: every hard family passed.
        grids: the problem's state after the exchange loop (:func:`problem_state`).
    """

    index: int
    hit_time_start_s: float
    solution: Solution
    margins: list[FamilyMargin]
    objective: float
    speed_at_hit_m_s: float
    hit_time_s: float
    wall_time_s: float
    verified: bool
    grids: dict[str, Any]


@dataclass(frozen=True)
class OfflineResult:
    """The kept swing and the spread of every start.

    Attributes:
        problem: the kept start's problem, with the grids and rows its exchange loop added.
        solution: its solves.
        margins: its dense check.
        starts: the ``/offline/starts`` message.
    """

    problem: SwingProblem
    solution: Solution
    margins: list[FamilyMargin]
    starts: StartsLog


def spline_start(problem: SwingProblem, spline: BSplineMessage) -> np.ndarray:
    """x of a solved swing's control points and t_h on ``problem``: Z = N^T (P - P_part), the projection onto this
    problem's Eq. 10 ends (exact when the initial and final key poses are the same), t_h clipped to the bounds.

    Raises:
        ValueError: the swing's spline (n_ctrl, degree, duration, DoFs) is not this problem's.
    """
    sp = problem.spline
    mine = (sp.n_ctrl, sp.degree, sp.duration, list(problem.km.dof_names))
    theirs = (spline.n_ctrl, spline.degree, spline.duration_s, list(spline.dof_names))
    if mine[:2] != theirs[:2] or abs(mine[2] - theirs[2]) > 1e-9 or mine[3] != theirs[3]:
        raise ValueError(f"the start swing's spline (n_ctrl, degree, duration, DoFs) {theirs[:3]} is not this problem's {mine[:3]}"
                         + ("" if mine[3] == theirs[3] else " (other DoFs)"))
    lo, hi = problem.settings.hit_time_bounds_s
    t_h = float(np.clip(spline.hit_time_s, lo, hi))
    x = problem.pack(torch.as_tensor(np.asarray(spline.control_points, float)), t_h)
    return onto_hit_pose(problem, x)


def onto_hit_pose(problem: SwingProblem, x: np.ndarray) -> np.ndarray:
    """x moved onto the problem's hitting key pose at its own t_h by the least-jerk change of the free coordinates:
    per DoF k, min dz^T G dz s.t. b^T dz = theta_h,k - theta_k(t_h), i.e. dz = G^-1 b delta_k / (b^T G^-1 b), with G the
    jerk Gram matrix on the free coordinates and b the basis at t_h (Eq. 10's ends stay met)."""
    z, t_h = problem.unpack(x)
    null = problem.elim.null
    gram = (null.T @ problem.jerk_gram @ null).numpy()
    basis = problem.spline.basis(t_h.reshape(1), 0)[0]
    b = (basis @ null).numpy()
    delta = problem.key_poses[1] - (basis @ problem.elim.control_points(z)).numpy()  # (K,)
    g_inv_b = np.linalg.lstsq(gram, b, rcond=None)[0]
    return np.r_[(z.numpy() + np.outer(g_inv_b / (b @ g_inv_b), delta)).reshape(-1), float(t_h)]


def perturbed_starts(problem: SwingProblem, off, first: np.ndarray | None) -> list[np.ndarray]:
    """The raw starts (before the families' own start): the first, then ``offline.starts`` - 1 perturbed ones."""
    rng = np.random.default_rng(off.start_seed)
    lo, hi = off.hit_time_bounds_s
    base = problem.warm_start(off.hit_time_init_s) if first is None else np.array(first, float)
    lim = problem.km.limits
    span = np.r_[np.zeros(6), np.asarray(lim.upper) - np.asarray(lim.lower)]  # (K,) the root is left to the sole restoration
    out = [base]
    for _ in range(off.starts - 1):
        t_h = float(np.clip(base[-1] + rng.uniform(-off.start_hit_time_spread_s, off.start_hit_time_spread_s), lo + 1e-3, hi - 1e-3))
        x = problem.warm_start(t_h) if first is None else np.r_[base[:-1], t_h]
        z = x[: problem.nz].reshape(problem.elim.n_free, problem.K)
        z = z + off.start_sigma * span * rng.standard_normal(z.shape)
        out.append(np.r_[z.reshape(-1), t_h])
    return out


def problem_state(problem: SwingProblem) -> dict[str, Any]:
    """What the exchange loop changed in a problem: the times added per family, the rows and the collision pairs added."""
    rows = {f.name: None if f.active_rows is None else f.active_rows.copy() for f in problem.families if isinstance(f, MarginFamily)}
    pairs = {f.name: f.joined() for f in problem.families if isinstance(f, Collision)}
    return {"refined": {k: v.numpy().copy() for k, v in problem.refined.items()}, "rows": rows, "pairs": pairs}


def exchange_message(state: dict[str, Any]) -> ExchangeGrid:
    """:func:`problem_state` as ``/offline/exchange``'s message."""
    names = sorted(set(state["refined"]) | {k for k, v in state["rows"].items() if v is not None}
                   | {k for k, v in state["pairs"].items() if v})
    return ExchangeGrid([ExchangeFamily(name, [float(t) for t in state["refined"].get(name, [])],
                                        None if state["rows"].get(name) is None else [int(i) for i in state["rows"][name]],
                                        [[str(n), str(src)] for n, src in state["pairs"].get(name, [])]) for name in names])


def exchange_state(grid: ExchangeGrid) -> dict[str, Any]:
    """The :func:`problem_state` that ``grid`` (:func:`exchange_message`) records."""
    return {"refined": {f.name: np.asarray(f.refined_times_s, float) for f in grid.families if f.refined_times_s},
            "rows": {f.name: None if f.active_rows is None else np.asarray(f.active_rows, int) for f in grid.families},
            "pairs": {f.name: [(n, src) for n, src in f.joined_pairs] for f in grid.families if f.joined_pairs}}


def apply_state(problem: SwingProblem, state: dict[str, Any]) -> None:
    """Put a fresh problem in the state :func:`problem_state` recorded."""
    for name, times in state["refined"].items():
        problem.refine_grid(times, name)
    for fam in problem.families:
        if isinstance(fam, MarginFamily) and fam.name in state["rows"]:
            fam.active_rows = state["rows"][fam.name]
        if isinstance(fam, Collision) and fam.name in state["pairs"]:
            fam.rejoin(state["pairs"][fam.name])


def solve_start(model: SwingModel, key_poses: np.ndarray, soles: dict[str, SolePose], off, x_raw: np.ndarray, index: int,
                log: logging.Logger, exchange: ExchangeGrid | None = None) -> StartResult:
    """One start on a problem of its own (in ``exchange``'s state where given): the families' start, the solves, the
    dense check."""
    torch.set_num_threads(1)  # joblib workers: one thread each (docs/solver_choice.md, "Threads")
    problem = build_problem(model, key_poses, soles, off)
    if exchange is not None:
        apply_state(problem, exchange_state(exchange))
    t0 = time.perf_counter()
    solution = solve_with_exchange(problem, off, log, get_backend(off.solver), get_backend(off.refine_solver), x0=x_raw)
    wall = time.perf_counter() - t0
    x = solution.x
    margins = verify(problem.families, problem.dense_swing(x, off.verify_rate_hz))
    return StartResult(index, float(x_raw[-1]), solution, margins, problem.objective_value(x), problem.speed_at_hit(x),
                       float(problem.unpack(x)[1]), wall, all(m.ok for m in margins if m.hard), problem_state(problem))


def solve_offline(model: SwingModel, key_poses: np.ndarray, soles: dict[str, SolePose], off, log: logging.Logger,
                  start: BSplineMessage | None = None, exchange: ExchangeGrid | None = None) -> OfflineResult:
    """The offline swing of ``off`` from every start, the best verified one kept (module docstring).

    Args:
        model: the swing model.
        key_poses: (3, K) theta_0, theta_h, theta_f.
        soles: the fixed sole poses by side.
        off: the ``offline`` config group.
        log: where progress goes.
        start: a solved swing to start from (a neighbour: :func:`spline_start`); None: the minimum-jerk start.
        exchange: the state a neighbour's exchange loop ended in (its ``/offline/exchange``): every start's problem
            begins with those grid times, rows and pairs; None: the problem as built.

    Returns:
        The kept swing, its problem and dense check, and the spread of the starts.
    """
    problem = build_problem(model, key_poses, soles, off)
    raw = perturbed_starts(problem, off, None if start is None else spline_start(problem, start))
    t0 = time.perf_counter()
    if off.start_jobs > 1 and len(raw) > 1:
        log.info("offline: %d starts in %d parallel processes", len(raw), off.start_jobs)
        worker_log = logging.getLogger("swingopt.offline.start")
        done = Parallel(n_jobs=min(off.start_jobs, len(raw)), return_as="generator_unordered")(
            delayed(solve_start)(model, key_poses, soles, replace(off, progress=False), x, k, worker_log, exchange)  # no bar per start
            for k, x in enumerate(raw))
    else:
        done = (solve_start(model, key_poses, soles, off, x, k, log, exchange) for k, x in enumerate(raw))
    results: list[StartResult] = []
    for r in done:  # as each start finishes: the progress of a multi-start (its workers' own logs stay in them)
        results.append(r)
        if len(raw) > 1:
            log.info("offline: start %d (t_h %.3f s) done, %d of %d: objective %+.4f, %.2f m/s at t_h = %.3f s, %.1f s, %s", r.index,
                     r.hit_time_start_s, len(results), len(raw), r.objective, r.speed_at_hit_m_s, r.hit_time_s, r.wall_time_s,
                     "verified" if r.verified else "NOT verified")
    results.sort(key=lambda r: r.index)
    wall = time.perf_counter() - t0
    best = min(results, key=lambda r: (not r.verified, r.objective))
    apply_state(problem, best.grids)
    runs = [StartRun(r.index, r.hit_time_start_s, r.objective, r.speed_at_hit_m_s, r.hit_time_s, r.wall_time_s, r.verified,
                     f"{r.solution.last.solver}: {r.solution.last.status}") for r in results]
    spread = StartsLog(best.index, off.start_sigma, off.start_hit_time_spread_s, off.start_seed, off.start_jobs, off.start_from, wall, runs)
    return OfflineResult(problem, best.solution, best.margins, spread)
