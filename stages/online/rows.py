"""The rows ``online.mcap`` adds to a sweep's table (``swingopt-aggregate``): one per case, flat columns.

The aggregator's own job columns (``job``, ``overrides``, ``status``, ``error``) come first and are not reused here: a
case's status is ``case_status`` (success, validator, hit_error, normal_error).
"""

from __future__ import annotations

from typing import Any

from swingopt.pipeline.artefacts import Artefact
from swingopt.stages.online.messages import CASES_TOPIC, SWEEP_TOPIC, OnlineCase, OnlineSweep


def case_row(case: OnlineCase) -> dict[str, Any]:
    """One case as flat columns (numbers, strings, booleans, None)."""
    ball = case.ball_record
    after = case.summary.after_hit
    return {
        "method": case.method, "kind": case.kind, "direction": case.direction, "delta_r_x_m_s": case.delta_r_m_s[0],
        "delta_r_z_m_s": case.delta_r_m_s[1], "update_period_s": case.update_period_s, "last_update_s": case.last_update_s,
        "ball": case.ball, "success": case.success, "case_status": case.status, "cause": case.cause,
        "verdict_success": case.verdict.success, "verdict_cause": case.verdict.cause, "verdict_time_s": case.verdict.time_s,
        "hit_error_m": case.hit_error_m, "normal_error_deg": case.normal_error_deg, "speed_at_hit_m_s": case.speed_at_hit_m_s,
        "planned_speed_at_hit_m_s": case.planned_speed_at_hit_m_s, "displacement_x_m": case.displacement_m[0],
        "displacement_z_m": case.displacement_m[1], "updates": case.updates, "updates_flagged": case.updates_flagged,
        "first_flag": case.first_flag, "ik_qp_p99_s": case.latency.ik_qp_p99_s, "update_p99_s": case.latency.total_p99_s,
        "impact_overspeed_joints": len(case.impacts), "ball_hit": None if ball is None else ball.hit,
        "ball_exit_speed_m_s": None if ball is None else ball.exit_speed_m_s, "ball_aim_error_m": case.ball_aim_error_m,
        "ball_exit_elevation_deg": None if ball is None else ball.exit_elevation_deg,
        "ball_exit_azimuth_deg": None if ball is None else ball.exit_azimuth_deg,
        "after_hit_min_zmp_margin_m": None if after is None else after.min_zmp_margin_m,
        "after_hit_tilt_change_deg": None if after is None else after.root_tilt_change_deg,
    }


def table_rows(art: Artefact) -> list[dict[str, Any]]:
    """The single cases, then every bisection probe and map cell of every sweep."""
    rows = [case_row(c) for _, c in art.read(CASES_TOPIC, OnlineCase)] if CASES_TOPIC in art.channels else []
    if SWEEP_TOPIC in art.channels:
        for _, sweep in art.read(SWEEP_TOPIC, OnlineSweep):
            for b in sweep.bisections:
                rows += [case_row(c) for c in b.probes]
            rows += [case_row(c) for c in sweep.map_cases]
    return rows
