"""One cell of the grid, start to end: hitting key pose, optimised swing, PyBullet run, and its ``Pattern`` message.

:func:`run_cell` runs in a joblib worker: it loads what it needs from the artefacts' paths (the swing model, the key
poses and the soles: the offline stage's own :func:`~swingopt.stages.offline.stage.load_inputs`), so nothing but
plain data passes between cells, and every PyBullet run opens its own client. Each step may end the cell with a
result, never an exception: an out-of-reach target is ``ik_failed`` with the IK status, a family that cannot be met
``infeasible``, a solve that fails ``solve_failed`` with the family the dense check refused and the solver's status
(:func:`_solve_cause`), a run that fails ``validate_failed`` with the validator's cause. The centre cell's swing is
the base swing of ``offline.mcap`` (the same problem: nothing to solve); it is validated like the others.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from swingopt.pipeline.errors import InfeasibleError, SolverError
from swingopt.pipeline.stage import StageContext
from swingopt.pipeline.threads import set_threads
from swingopt.stages.offline.messages import BSplineMessage, FamilyMargin, SolverRun
from swingopt.stages.offline.stage import load_inputs
from swingopt.stages.offline.starts import exchange_message, problem_state
from swingopt.stages.patterns.base import BaseSwing, hit_figures
from swingopt.stages.patterns.grid import PatternGrid
from swingopt.stages.patterns.hit_pose import HitPose, hitting_pose
from swingopt.stages.patterns.messages import HitPoseRecord, Pattern, PatternValidation
from swingopt.stages.patterns.solve import Start, solve_cell
from swingopt.stages.patterns.validation import validate_swing

log = logging.getLogger("swingopt")


@dataclass(frozen=True)
class CellOutcome:
    """A cell's message and, when it has a swing, that swing as a start for its neighbours."""

    pattern: Pattern
    start: Start | None


@dataclass(frozen=True)
class SolvedSwing:
    """A cell's swing and how it was made (the base swing's or a solve's)."""

    spline: BSplineMessage
    margins: list[FamilyMargin]
    runs: list[SolverRun]
    warnings: list[str]
    source: str
    start: Start


def _pattern(
    grid: PatternGrid,
    index: int,
    hp: HitPose,
    status: str,
    cause: str | None,
    detail: str,
    t0: float,
    swing: SolvedSwing | None = None,
    start_from: int | None = None,
    source: str = "cold",
    sm: Any = None,
    validation: PatternValidation | None = None,
) -> Pattern:
    ix, iz = grid.cell(index)
    cx, cz = grid.bounds(index)
    hit = None if swing is None else hit_figures(sm, swing.spline)
    return Pattern(
        index=index,
        ix=ix,
        iz=iz,
        offset_m=grid.offset(index).tolist(),
        target_m=grid.target(index).tolist(),
        cell_x_m=cx,
        cell_z_m=cz,
        status=status,
        success=status == "success",
        usable=swing is not None,
        cause=cause,
        detail=detail,
        source=source if swing is None else swing.source,
        start_from=start_from,
        hit_pose=HitPoseRecord(
            status=hp.status,
            iterations=hp.iterations,
            position_residual_m=hp.position_residual_m,
            rotation_residual_rad=hp.rotation_residual_rad,
            q=hp.q.tolist(),
            detail=hp.detail,
        ),
        spline=None if swing is None else swing.spline,
        hit_time_s=None if hit is None else hit.hit_time_s,
        speed_at_hit_m_s=None if hit is None else hit.speed_m_s,
        sweet_spot_at_hit_m=None if hit is None else hit.position.tolist(),
        margins=[] if swing is None else swing.margins,
        solve_time_s=time.perf_counter() - t0,
        solver_runs=[] if swing is None else swing.runs,
        solver_warnings=[] if swing is None else swing.warnings,
        exchange=None if swing is None else swing.start.exchange,
        validation=validation,
    )


def _solved(inputs, hp: HitPose, conf, index: int, start: Start | None) -> SolvedSwing:
    """The cell's optimised swing (raises InfeasibleError or SolverError)."""
    cs = solve_cell(inputs, hp.q, conf.offline, start, conf.patterns, log)
    runs = [
        SolverRun(iterations=r.iterations, status=r.status, wall_time_s=r.wall_time_s, solver=r.solver, success=r.success)
        for r in cs.solution.results
    ]
    spline = cs.spline
    exchange = exchange_message(problem_state(cs.problem))
    return SolvedSwing(
        spline, list(cs.margins), runs, list(cs.solution.warnings), "cold" if start is None else "warm", Start(index, spline, exchange)
    )


def _from_base(base: BaseSwing, index: int) -> SolvedSwing:
    """The base swing as the centre cell's."""
    return SolvedSwing(base.spline, list(base.margins), list(base.runs), list(base.warnings), "offline",
                       Start(index, base.spline, base.exchange))


def run_cell(
    conf,
    keypose_path: str,
    grid: PatternGrid,
    hit_start: np.ndarray,
    index: int,
    start: Start | None,
    base: BaseSwing | None,
    log_dir: Path | None = None,
) -> CellOutcome:
    """The pattern of cell ``index`` (module docstring): from ``start`` (None: cold), or the base swing when ``base`` is given.

    Args:
        conf: the whole config; keypose_path: ``keypose.mcap`` (theta_0, theta_f, the soles); grid: the targets.
        hit_start: (n_dof,) the base swing's theta(t_h): the IK's start and posture reference.
        index: the cell; start: the neighbour's swing to start from (None: cold); base: the base swing (centre cell only).
        log_dir: where the cell's log lines go as well (``cell_<index>.log``; a joblib worker has no console).
    """
    if log_dir is None:
        return _run_cell(conf, keypose_path, grid, hit_start, index, start, base)
    handler = logging.FileHandler(Path(log_dir) / f"cell_{index}.log", mode="w")
    handler.setFormatter(logging.Formatter("[%(asctime)s][%(name)s][%(levelname)s] - %(message)s"))
    level = log.level
    log.addHandler(handler)
    if log.getEffectiveLevel() > logging.INFO:  # a fresh worker process: no configured level
        log.setLevel(logging.INFO)
    try:
        return _run_cell(conf, keypose_path, grid, hit_start, index, start, base)
    finally:
        log.removeHandler(handler)
        handler.close()
        log.setLevel(level)


def _run_cell(
    conf, keypose_path: str, grid: PatternGrid, hit_start: np.ndarray, index: int, start: Start | None, base: BaseSwing | None
) -> CellOutcome:
    """:func:`run_cell` without its log file."""
    set_threads(conf.torch_threads)  # torch and numpy's BLAS, per job: workers are reused
    t0, pc = time.perf_counter(), conf.patterns
    inputs = load_inputs(StageContext(conf, Path(keypose_path).parent, {"keypose": Path(keypose_path)}, log))
    sm, target = inputs.model, grid.target(index)
    hp = hitting_pose(sm, hit_start, inputs.soles, target, grid.normal, pc.ik_tolerance, pc.ik_max_iterations)
    start_from = None if start is None or base is not None else start.index
    source = "offline" if base is not None else "cold" if start is None else "warm"
    if not hp.ok:
        return CellOutcome(
            _pattern(
                grid,
                index,
                hp,
                "ik_failed",
                f"ik_{hp.status}",
                hp.detail
                or f"sweet spot at {np.round(target, 4).tolist()} m: residual {hp.position_residual_m:.2e} m, "
                f"{hp.rotation_residual_rad:.2e} rad after {hp.iterations} iterations",
                t0,
                start_from=start_from,
                source=source,
            ),
            None,
        )
    try:
        swing = _from_base(base, index) if base is not None else _solved(inputs, hp, conf, index, start)
    except InfeasibleError as e:
        return CellOutcome(_pattern(grid, index, hp, "infeasible", e.family, str(e), t0, start_from=start_from, source=source), None)
    except SolverError as e:
        return CellOutcome(
            _pattern(grid, index, hp, "solve_failed", _solve_cause(e), str(e), t0, start_from=start_from, source=source), None
        )
    solved_at = time.perf_counter()
    if not pc.validate:
        return CellOutcome(
            _pattern(grid, index, hp, "not_validated", None, "solved; validation off (patterns.validate)", t0, swing, start_from, sm=sm),
            swing.start,
        )
    validation = validate_swing(sm, swing.spline, inputs.soles, conf.validate, f"pattern {index}", target, grid.normal, pc.ball)
    vd = validation.verdict
    status, cause = ("success", None) if vd.success else ("validate_failed", vd.cause)
    pattern = _pattern(grid, index, hp, status, cause, vd.detail, t0, swing, start_from, sm=sm, validation=validation)
    return CellOutcome(replace(pattern, solve_time_s=solved_at - t0), swing.start)  # the validation's wall time is its own


def _solve_cause(e: SolverError) -> str:
    """A failed solve's cause: the hard family the dense check refused and the last solver's own status (``dense check:
    collision after casadi_ipopt: IPOPT (casadi) Solve_Succeeded``: the solver may have succeeded on its sample grid),
    or the solver's status alone when it raised."""
    solver = f"{e.solver}: {e.status}"
    return f"dense check: {e.family} after {solver}" if e.family else solver
