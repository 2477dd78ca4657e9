"""What the online stage writes to ``online.mcap``: the typed messages of its cases and sweeps (docs/artefacts.md)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from swingopt.pipeline.artefacts import ArtefactWriter
from swingopt.stages.online.case import CaseOutcome, CaseWorld
from swingopt.stages.online.hook import UpdateRecord
from swingopt.stages.online.messages import (
    CASES_TOPIC,
    CHANNELS,
    PAPER_FEASIBLE_M_S,
    PAPER_HIT_TIME_S,
    PAPER_LAST_UPDATE_S,
    SUMMARY_TOPIC,
    SWEEP_TOPIC,
    TARGET_TOPIC,
    UPDATES_TOPIC,
    OnlineSummary,
    OnlineSweep,
    OnlineTarget,
    OnlineUpdate,
    PlanAtHit,
)


def figure_times(world: CaseWorld) -> np.ndarray:
    """Times of the planned curves around t_h (``online.figure_window_s`` at ``online.figure_rate_hz``), in [0, t_f] [s]."""
    on, plan = world.conf.online, world.plan
    lo = max(0.0, plan.hit_time_s + on.figure_window_s[0])
    hi = min(plan.spline.duration / plan.time_scale, plan.hit_time_s + on.figure_window_s[1])
    return np.linspace(lo, hi, max(2, int(round((hi - lo) * on.figure_rate_hz)) + 1))


def _settings(conf_section: Any) -> dict[str, Any]:
    return {f.name: (_settings(v) if dataclasses.is_dataclass(v := getattr(conf_section, f.name)) else v)
            for f in dataclasses.fields(conf_section)}


def summary_message(world: CaseWorld) -> OnlineSummary:
    """The ``/online/summary`` message."""
    plan, on = world.plan, world.conf.online
    ref = world.physics.reference
    k = ref.index(ref.hit_time_s)
    return OnlineSummary(
        plan=PlanAtHit(hit_time_s=plan.hit_time_s, duration_s=ref.duration_s, sweet_spot_m=plan.hit_position.tolist(),
                       normal=plan.hit_normal.tolist(), speed_at_hit_m_s=float(ref.normal_speed[k]), arm_joints=list(plan.arm_joints)),
        methods=list(on.methods), delta_r_m_s=list(on.delta_r_m_s), update_period_s=on.update_period_s,
        stop_before_hit_s=on.stop_before_hit_s, last_update_s=world.schedule.last_update_s, update_times_s=world.schedule.times_s,
        figure_t_s=figure_times(world).tolist(), paper_feasible_m_s=dict(PAPER_FEASIBLE_M_S),
        paper_stop_before_hit_s=PAPER_HIT_TIME_S - PAPER_LAST_UPDATE_S, offline_preset=world.offline_preset, settings=_settings(on))


def update_messages(world: CaseWorld, method: str, records: list[UpdateRecord]) -> list[OnlineUpdate]:
    """The ``/online/updates`` messages of one single case, with each update's planned curves (computed after the run)."""
    times = figure_times(world)
    speed, z = world.plan.planned_curves(world.sm, [r.arm_ctrl for r in records], times)
    out = []
    for i, r in enumerate(records):
        res = r.result
        out.append(OnlineUpdate(
            method=method, index=r.index, current_time_s=r.current_time_s, target_m=r.target.tolist(), status=res.status,
            flagged=res.flagged, ik_status=res.ik_status, ik_iterations=res.ik_iterations, qp_status=res.qp_status,
            delta_theta_h_rad=np.asarray(res.delta_theta_h).tolist(), ik_time_s=res.ik_time_s, qp_time_s=res.qp_time_s,
            reference_time_s=r.reference_time_s, total_time_s=r.total_time_s, cpu_time_s=r.cpu_time_s,
            reference_samples=r.reference_samples,
            acceleration_jump_rad_s2=res.acceleration_jump, planned_speed_at_hit_m_s=float(res.planned.speed),
            planned_sweet_spot_at_hit_m=res.planned.position.tolist(),
            planned_error_m=float(np.linalg.norm(res.planned.position - r.target)), arm_control_points=r.arm_ctrl.tolist(),
            planned_normal_speed_m_s=speed[i].tolist(), planned_sweet_spot_z_m=z[i].tolist()))
    return out


def target_message(world: CaseWorld, method: str, records: list[UpdateRecord]) -> OnlineTarget:
    """The ``/online/target`` message of one single case."""
    return OnlineTarget(method=method, delta_r_m_s=list(world.conf.online.delta_r_m_s), t_s=[r.current_time_s for r in records],
                        position_m=[r.target.tolist() for r in records])


def write_online(out: ArtefactWriter, world: CaseWorld, singles: dict[str, CaseOutcome], sweeps: dict[str, OnlineSweep]) -> None:
    """Every channel of ``online.mcap``."""
    for topic, cls in CHANNELS.items():
        if topic != SWEEP_TOPIC or sweeps:
            out.add_channel(topic, cls)
    out.write(SUMMARY_TOPIC, summary_message(world), 0)
    for method, outcome in singles.items():
        out.write(TARGET_TOPIC, target_message(world, method, outcome.records), 0)
        for msg in update_messages(world, method, outcome.records):
            out.write(UPDATES_TOPIC, msg, max(0, int(round(msg.current_time_s * 1e9))))
        out.write(CASES_TOPIC, outcome.message, 0)
    for sweep in sweeps.values():
        out.write(SWEEP_TOPIC, sweep, 0)
