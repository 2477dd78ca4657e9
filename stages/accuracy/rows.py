"""The rows ``accuracy.mcap`` adds to a sweep's table (``swingopt-aggregate``): one per Monte Carlo run.

The aggregator's own job columns (``job``, ``overrides``, ``status``, ``error``) stay its own: a run's status is
``run_status``.
"""

from __future__ import annotations

from typing import Any

from swingopt.pipeline.artefacts import Artefact
from swingopt.stages.accuracy.messages import RUNS_TOPIC, AccuracyRun


def run_row(r: AccuracyRun) -> dict[str, Any]:
    """One run as flat columns."""
    return {
        "method": r.method,
        "set": r.set,
        "number": r.number,
        "lead_time_s": r.lead_time_s,
        "truth_x_m": r.truth_m[0],
        "truth_z_m": r.truth_m[1],
        "error_x_m": r.error_m[0],
        "error_z_m": r.error_m[1],
        "pattern": r.pattern,
        "cell": r.cell,
        "inside": r.inside,
        "fallback": r.fallback,
        "truth_in_cell_x": r.truth_in_cell[0],
        "truth_in_cell_z": r.truth_in_cell[1],
        "success": r.success,
        "run_status": r.status,
        "cause": r.cause,
        "verdict_success": r.verdict.success,
        "verdict_cause": r.verdict.cause,
        "verdict_time_s": r.verdict.time_s,
        "hit_error_m": r.hit_error_m,
        "ball_hit": r.ball_hit,
        "ball_exit_speed_m_s": r.ball_exit_speed_m_s,
        "speed_at_hit_m_s": r.speed_at_hit_m_s,
        "planned_speed_at_hit_m_s": r.planned_speed_at_hit_m_s,
        "updates": r.updates,
        "updates_flagged": r.updates_flagged,
        "first_flag": r.first_flag,
        "simulated_s": r.simulated_s,
        "wall_time_s": r.wall_time_s,
    }


def table_rows(art: Artefact) -> list[dict[str, Any]]:
    """Every run of the artefact."""
    return [run_row(r) for _, r in art.read(RUNS_TOPIC, AccuracyRun)] if RUNS_TOPIC in art.channels else []
