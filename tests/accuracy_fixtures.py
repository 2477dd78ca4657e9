"""Synthetic ``patterns.mcap``, ``accuracy.mcap`` and ``online.mcap`` for the accuracy report tests (made-up swings,
real file format and the stages' own analysis).

The accuracy runs are the stage's own draws (:func:`~swingopt.stages.accuracy.sampling.draws` of the default
``accuracy`` config with :data:`RUNS` runs per set) judged by a known rule instead of PyBullet: a run succeeds when
|e_x| <= :data:`TRUE_HALF_M` [0] and |e_z| <= :data:`TRUE_HALF_M` [1] (the ``paper`` method), or within twice that
(``balance``). The summary is the stage's :func:`~swingopt.stages.accuracy.analysis.method_accuracy` of those runs, so
a test can check the measured box against the rule.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from configs import conf
from report_fixtures import provenance

from swingopt.pipeline.artefacts import ArtefactWriter
from swingopt.stages.accuracy.analysis import method_accuracy
from swingopt.stages.accuracy.messages import CHANNELS as ACC_CHANNELS
from swingopt.stages.accuracy.messages import RUNS_TOPIC, SUMMARY_TOPIC, AccuracyRun, AccuracySummary
from swingopt.stages.accuracy.sampling import draws
from swingopt.stages.online.messages import SWEEP_TOPIC, Bisection, OnlineSweep
from swingopt.stages.patterns.grid import PatternGrid
from swingopt.stages.patterns.messages import GRID_TOPIC, PATTERN_TOPIC, HitPoseRecord, Pattern, PatternGridMessage
from swingopt.stages.validate.messages import Verdict

CELL_M = (0.05, 0.17)
SHAPE = (3, 3)
ORIGIN_M = (0.71, 0.72, 0.57)
RUNS = 200
TRUE_HALF_M = {"paper": (0.015, 0.06), "balance": (0.03, 0.12)}
"""Half-widths [x, z] of the error box within which a method's runs succeed (the rule of the module docstring) [m]."""
STATUSES = ["success", "success", "validate_failed", "success", "success", "success", "ik_failed", "success", "solve_failed"]
"""Pattern status per cell index of the 3 x 3 grid."""
T_H = 1.596
T_END = 1.43


def make_pattern(grid: PatternGrid, index: int, status: str) -> Pattern:
    ix, iz = grid.cell(index)
    cx, cz = grid.bounds(index)
    solved = status in ("success", "validate_failed")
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
        usable=solved,
        cause=None if status == "success" else f"{status} cause",
        detail="",
        source="offline" if index == grid.centre_index else "warm",
        start_from=None if index == grid.centre_index else 4,
        hit_pose=HitPoseRecord(
            status="infeasible" if status == "ik_failed" else "ok",
            iterations=5,
            position_residual_m=1e-10,
            rotation_residual_rad=1e-10,
            q=[0.0] * 39,
            detail="",
        ),
        spline=None,
        hit_time_s=T_H if solved else None,
        speed_at_hit_m_s=14.0 + 0.1 * index if solved else None,
        sweet_spot_at_hit_m=grid.target(index).tolist() if solved else None,
        margins=[],
        solve_time_s=20.0 + index,
        solver_runs=[],
        solver_warnings=[],
        exchange=None,
        validation=None,
    )


def write_patterns_artefact(path: Path) -> PatternGrid:
    """``path`` <- a 3 x 3 grid of the paper's cells with the statuses of :data:`STATUSES`; returns its grid."""
    grid = PatternGrid(np.array(ORIGIN_M), np.array([0.0, 1.0, 0.0]), CELL_M, SHAPE)
    patterns = [make_pattern(grid, i, s) for i, s in enumerate(STATUSES)]
    msg = PatternGridMessage(
        origin_m=list(ORIGIN_M),
        normal=[0.0, 1.0, 0.0],
        cell_m=list(CELL_M),
        shape=list(SHAPE),
        cell_source="config",
        cell_from=None,
        cell_from_sha256=None,
        cell_from_method=None,
        online_rates_m_s=None,
        online_last_update_s=None,
        paper_cell_m=list(CELL_M),
        base_hit_time_s=T_H,
        base_speed_at_hit_m_s=14.4,
        offline_preset="paper_cwc",
        warm_start=True,
        warm_solver="snopt",
        waves=grid.waves(),
        wall_time_s=300.0,
        solve_time_s=250.0,
        n_jobs=2,
        patterns_per_minute=1.6,
    )
    with ArtefactWriter(path, "patterns") as w:
        w.add_channel(GRID_TOPIC, PatternGridMessage)
        w.add_channel(PATTERN_TOPIC, Pattern)
        w.write(GRID_TOPIC, msg, 0)
        for p in patterns:
            w.write(PATTERN_TOPIC, p, p.index)
        w.set_provenance(provenance("patterns"))
    return grid


def rule_success(method: str, error_m: np.ndarray) -> bool:
    """The known rule of the module docstring."""
    return bool(np.all(np.abs(error_m) <= np.asarray(TRUE_HALF_M[method])))


def synthetic_runs(grid: PatternGrid) -> list[AccuracyRun]:
    """Every draw of the default config (``RUNS`` per set) with both methods, judged by :func:`rule_success`."""
    ac = conf(f"accuracy.runs={RUNS}").accuracy
    out = []
    for d in draws(ac, CELL_M):
        cell, inside = grid.cell_of(d.truth + d.error)
        for method in ac.methods:
            ok = rule_success(method, d.error)
            verdict = Verdict(ok, None if ok else "fall", None if ok else 1.5, "")
            out.append(
                AccuracyRun(
                    method=method,
                    set=d.set,
                    number=d.number,
                    lead_time_s=d.lead_time_s,
                    truth_m=d.truth.tolist(),
                    error_m=d.error.tolist(),
                    pattern=cell,
                    cell=cell,
                    inside=inside,
                    fallback=False,
                    truth_in_cell=grid.in_cell(d.truth, grid.cell_of(d.truth)[0]).tolist(),
                    success=ok,
                    status="success" if ok else "validator",
                    cause=None if ok else "fall",
                    detail="",
                    verdict=verdict,
                    hit_error_m=0.01,
                    ball_hit=ok,
                    ball_exit_speed_m_s=20.0 if ok else None,
                    speed_at_hit_m_s=14.0,
                    planned_speed_at_hit_m_s=14.2,
                    updates=23,
                    updates_flagged=0,
                    first_flag=None,
                    simulated_s=1.9,
                    wall_time_s=5.0,
                )
            )
    return out


def write_accuracy_artefact(path: Path, grid: PatternGrid) -> AccuracySummary:
    """``path`` <- the synthetic runs and the stage's summary of them; returns the summary."""
    ac = conf(f"accuracy.runs={RUNS}").accuracy
    runs = synthetic_runs(grid)
    methods = [method_accuracy(m, [r for r in runs if r.method == m], CELL_M, CELL_M, ac, 100.0) for m in ac.methods]
    summary = AccuracySummary(
        methods=methods,
        cell_m=list(CELL_M),
        paper_cell_m=list(CELL_M),
        hit_time_s=T_H,
        last_update_s=T_END,
        patterns_usable=6,
        runs=len(runs),
        wall_time_s=600.0,
        n_jobs=2,
        settings={k: getattr(ac, k) for k in ac.__dataclass_fields__},
    )
    with ArtefactWriter(path, "accuracy") as w:
        for topic, cls in ACC_CHANNELS.items():
            w.add_channel(topic, cls)
        w.write(SUMMARY_TOPIC, summary, 0)
        for i, r in enumerate(runs):
            w.write(RUNS_TOPIC, r, i)
        w.set_provenance(provenance("accuracy"))
    return summary


def write_online_sweep_artefact(path: Path) -> None:
    """``path`` <- an online artefact holding one sweep per method (bisections only, no cases)."""
    rates = {"paper": (0.05, 0.02, 0.06, 0.2), "balance": (0.1, 0.05, 0.14, 0.4)}
    with ArtefactWriter(path, "online") as w:
        w.add_channel(SWEEP_TOPIC, OnlineSweep)
        for k, (method, r) in enumerate(rates.items()):
            bis = [Bisection(d, v, v + 0.01, v * T_END, []) for d, v in zip(("+x", "-x", "+z", "-z"), r)]
            w.write(SWEEP_TOPIC, OnlineSweep(method, 0.065, T_END, False, 0.01, 0.5, bis, [], [], [], 60.0, 2), k)
        w.set_provenance(provenance("online"))
