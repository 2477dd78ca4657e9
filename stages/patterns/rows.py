"""The index table of ``patterns.mcap``: one flat row per pattern (the Parquet attachment and ``swingopt-aggregate``'s rows).

The aggregator's own job columns (``job``, ``overrides``, ``status``, ``error``) stay its own: a pattern's status is
``pattern_status``.
"""

from __future__ import annotations

import io
from typing import Any

import pandas as pd

from swingopt.pipeline.artefacts import Artefact
from swingopt.stages.patterns.messages import PATTERN_TOPIC, Pattern


def pattern_row(p: Pattern) -> dict[str, Any]:
    """One pattern as flat columns (numbers, strings, booleans, None)."""
    v = p.validation
    worst = min(p.margins, key=lambda m: m.worst_margin / max(m.tolerance, 1e-12), default=None)
    return {
        "pattern": p.index,
        "ix": p.ix,
        "iz": p.iz,
        "offset_x_m": p.offset_m[0],
        "offset_z_m": p.offset_m[1],
        "target_x_m": p.target_m[0],
        "target_y_m": p.target_m[1],
        "target_z_m": p.target_m[2],
        "pattern_status": p.status,
        "pattern_success": p.success,
        "usable": p.usable,
        "cause": p.cause,
        "source": p.source,
        "start_from": p.start_from,
        "ik_status": p.hit_pose.status,
        "ik_iterations": p.hit_pose.iterations,
        "ik_position_residual_m": p.hit_pose.position_residual_m,
        "hit_time_s": p.hit_time_s,
        "speed_at_hit_m_s": p.speed_at_hit_m_s,
        "solve_time_s": p.solve_time_s,
        "solves": len(p.solver_runs),
        "solver_warnings": len(p.solver_warnings),
        "margins_ok": all(m.ok for m in p.margins if m.hard) if p.margins else None,
        "tightest_family": None if worst is None else worst.name,
        "tightest_margin": None if worst is None else worst.worst_margin,
        "verdict_success": None if v is None else v.verdict.success,
        "verdict_cause": None if v is None else v.verdict.cause,
        "verdict_time_s": None if v is None else v.verdict.time_s,
        "sim_speed_at_hit_m_s": None if v is None else v.speed_at_hit_m_s,
        "sim_target_error_m": None if v is None else v.target_error_m,
        "sim_min_zmp_margin_m": None if v is None else v.min_zmp_margin_m,
        "ball_hit": None if v is None else v.ball_hit,
        "validate_wall_time_s": None if v is None else v.wall_time_s,
    }


def index_table(patterns: list[Pattern]) -> pd.DataFrame:
    """The index table of the patterns (one row each, in index order)."""
    return pd.DataFrame([pattern_row(p) for p in sorted(patterns, key=lambda p: p.index)])


def parquet_bytes(table: pd.DataFrame) -> bytes:
    """The table as a Parquet file's bytes."""
    buf = io.BytesIO()
    table.to_parquet(buf, index=False)
    return buf.getvalue()


def table_rows(art: Artefact) -> list[dict[str, Any]]:
    """The rows ``swingopt-aggregate`` takes from a ``patterns.mcap``: one per pattern."""
    return [pattern_row(p) for _, p in art.read(PATTERN_TOPIC, Pattern)] if PATTERN_TOPIC in art.channels else []
