"""One case: a method and a drift rate Delta r, the modified swing run in PyBullet, and the judgement.

A case succeeds only if the validator's verdict is success and the simulated sweet spot at t_h is within
``online.hit_tolerance_m`` of the moved target r(t_end) with the face normal within ``online.normal_tolerance_deg``
of the planned one. Otherwise its status says why (:data:`~swingopt.stages.online.messages.CASE_STATUSES`) and its
cause names the validator's cause (``fall``, ``slip``, ...) or, for a miss, the first flagged update's status
(``ik_out_of_reach``, ``qp_infeasible`` ...: the plan stopped following the target there), else ``hit_error`` /
``normal_error``.

:class:`CaseWorld` holds what every case of a job shares (the swing model, the plan, the physics, the first-order
reference model); build it once per job with :func:`load_world` and run cases with :func:`run_case`: each opens its own
PyBullet client and a fresh method object, so cases share no state.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from swingopt.pipeline.artefacts import read_artefact
from swingopt.robots.loader import SwingModel, build_swing_model
from swingopt.robots.support import SolePose
from swingopt.stages.keypose.messages import SupportPolygon
from swingopt.stages.offline.messages import COLLISION_PAIRS_TOPIC, SPLINE_TOPIC, SUPPORT_TOPIC, BSplineMessage, CollisionPairs
from swingopt.stages.online.hook import OnlineHook, ReferenceUpdate, UpdateRecord
from swingopt.stages.online.linear import ExactReference, FirstOrderReference, RecentredReference, Sensitivities
from swingopt.stages.online.linear import sensitivities as linear_sensitivities
from swingopt.stages.online.messages import LatencyFigures, OnlineCase
from swingopt.stages.online.modifier import ModifierContext, make_modifier, modifier_class
from swingopt.stages.online.physics import Physics, RunResult
from swingopt.stages.online.plan import SwingPlan, check_racket_arm, joined_pairs, load_plan
from swingopt.stages.online.schedule import Schedule, TargetPath, make_schedule
from swingopt.stages.validate.reference import sole_poses


@dataclass(frozen=True, eq=False)
class CaseWorld:
    """What the cases of one job share.

    Attributes:
        conf: the whole validated config.
        sm: the swing model of the offline artefact's robot.urdf.
        plan: the offline plan.
        soles: its fixed soles.
        physics: the validate run (with the whole unmodified reference).
        schedule: the update times (``online.update_period_s``, ``online.stop_before_hit_s``).
        offline_preset: the offline artefact's preset name (for the figures' captions).
        sensitivities: the first-order model's sensitivities (None with ``online.reference_update: exact``).
        reference: how an update puts the new plan's samples in (exact or first-order).
    """

    conf: Any
    sm: SwingModel
    plan: SwingPlan
    soles: dict[str, SolePose]
    physics: Physics
    schedule: Schedule
    offline_preset: str
    sensitivities: Sensitivities | None
    reference: ReferenceUpdate


@dataclass(frozen=True)
class CaseSpec:
    """One case: ``method`` at ``delta_r`` [x, z] [m/s]; ``kind`` single, bisection or map; ``direction`` of a probe."""

    method: str
    delta_r: tuple[float, float]
    kind: str
    direction: str | None


@dataclass(frozen=True)
class CaseOutcome:
    """A case's message, its updates and (kept for the single case only) its run."""

    message: OnlineCase
    records: list[UpdateRecord]
    run: RunResult | None
    hook: OnlineHook
    reference: ReferenceUpdate


def load_world(conf: Any, offline_path: Path | str, sensitivities: Sensitivities | None = None) -> CaseWorld:
    """Read the offline artefact and prepare the plan, the physics and the reference update (about 5 s, and 15 s more
    for the first-order model's sensitivities unless they are given: compute them once, pass them to the workers).

    Raises:
        ArtefactError: the artefact is invalid or its swing has no racket arm.
        ConfigError: t_end = t_h - ``online.stop_before_hit_s`` is not in (0, t_h), or Delta t is not a multiple of the
            control step (naming the key).
    """
    art = read_artefact(offline_path, expected_stage="offline")
    sm = build_swing_model(conf.robot, urdf=art.attachments["robot.urdf"].decode())
    spline = art.read_first(SPLINE_TOPIC, BSplineMessage)
    check_racket_arm(art.path, sm, spline)
    record = art.read_first(COLLISION_PAIRS_TOPIC, CollisionPairs) if COLLISION_PAIRS_TOPIC in art.channels else None
    plan = load_plan(sm, spline, conf.validate.time_scale, joined_pairs(record))
    on = conf.online
    schedule = make_schedule(plan.hit_time_s, on.stop_before_hit_s, on.update_period_s, conf.validate.time_step_s)
    soles = sole_poses(art.read_first(SUPPORT_TOPIC, SupportPolygon), sm)
    preset = art.provenance.config().get("offline", {}).get("preset", "?")
    physics = Physics.of(sm, spline, soles, conf.validate)
    reference: ReferenceUpdate
    if on.reference_update == "exact":
        reference, sensitivities = ExactReference(plan, physics.builder), None
    else:
        if sensitivities is None:
            sensitivities = linear_sensitivities(plan, physics.builder, changed_columns(conf, plan))
        reference = FirstOrderReference(plan, physics.reference, sensitivities, sm.kinematics)
    return CaseWorld(conf, sm, plan, soles, physics, schedule, str(preset), sensitivities, reference)


def changed_columns(conf: Any, plan: SwingPlan) -> list[int]:
    """The DoF columns the configured methods may change (their ``columns``; the racket arm by default)."""
    cols: set[int] = set()
    for name in conf.online.methods:
        cols |= set(getattr(modifier_class(name), "columns", lambda p: p.arm_columns.tolist())(plan))
    return sorted(cols)


def run_case(world: CaseWorld, spec: CaseSpec, keep_run: bool = False) -> CaseOutcome:
    """Run one case in PyBullet (a fresh client and method object) and judge it."""
    plan, on = world.plan, world.conf.online
    path = TargetPath(plan.hit_position.copy(), (float(spec.delta_r[0]), float(spec.delta_r[1])))
    modifier = make_modifier(spec.method, ModifierContext(plan, world.sm, world.conf, world.soles))
    reference: ReferenceUpdate = world.reference
    if isinstance(reference, FirstOrderReference):  # the per-case state: its background exact builds
        dt = world.physics.time_step_s
        latency = int(round(on.exact_latency_s / dt))
        reference = RecentredReference(reference, ExactReference(plan, world.physics.builder), latency, int(1.5 * latency))
    hook = OnlineHook(plan, modifier, path, world.schedule, reference, len(world.physics.reference.t))
    label = f"online {spec.method} dr=({spec.delta_r[0]:+.3f}, {spec.delta_r[1]:+.3f}) m/s"
    res = world.physics.run(hook, label, on.ball, world.schedule.last_update_s)
    message = judge(world, spec, path, res, hook)
    return CaseOutcome(message, hook.records, res if keep_run else None, hook, reference)


def _at_hit(res: RunResult, hit_time_s: float) -> int | None:
    """The recorded step nearest t_h, or None when the run ended before t_h."""
    t = res.arrays.get("t")
    if t is None or len(t) == 0 or not res.summary.reached_hit:
        return None
    return int(np.argmin(np.abs(t - hit_time_s)))


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    c = float(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b)))
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def judge(world: CaseWorld, spec: CaseSpec, path: TargetPath, res: RunResult, hook: OnlineHook) -> OnlineCase:
    """The case's message: the validator's verdict, the hit against r(t_end), the updates' statuses and latencies."""
    plan, on, recs = world.plan, world.conf.online, hook.records
    t_end = world.schedule.last_update_s
    goal = path.at(t_end)
    k = _at_hit(res, plan.hit_time_s)
    spot = None if k is None else res.arrays["sweet_spot"][k]
    hit_err = None if spot is None else float(np.linalg.norm(spot - goal))
    normal_err = None if k is None else _angle_deg(res.arrays["normal"][k], plan.hit_normal)
    flagged = [r for r in recs if r.result.flagged]
    first_flag = None if not flagged else f"{flagged[0].result.status} at t_c = {flagged[0].current_time_s:.3f} s"
    if not res.verdict.success:
        status, cause, detail = "validator", res.verdict.cause, res.verdict.detail
    elif hit_err is None or hit_err > on.hit_tolerance_m:
        status, cause = "hit_error", flagged[0].result.status if flagged else "hit_error"
        detail = f"sweet spot {100 * (hit_err or np.nan):.1f} cm from r(t_end) at t_h (tolerance {100 * on.hit_tolerance_m:.0f} cm)"
    elif normal_err is None or normal_err > on.normal_tolerance_deg:
        status, cause = "normal_error", flagged[0].result.status if flagged else "normal_error"
        detail = f"face normal {normal_err:.1f} deg from the planned one at t_h (tolerance {on.normal_tolerance_deg:.0f} deg)"
    else:
        status, cause, detail = "success", None, res.verdict.detail
    if first_flag is not None:
        detail += f"; first flagged update: {first_flag}"
    final = recs[-1].result.planned if recs else plan.hit_state(plan.arm_ctrl)
    speed = res.summary.speed_at_hit_m_s
    return OnlineCase(
        method=spec.method, kind=spec.kind, direction=spec.direction, delta_r_m_s=list(spec.delta_r),
        update_period_s=float(on.update_period_s), last_update_s=t_end, ball=bool(on.ball), success=status == "success",
        status=status, cause=cause, detail=detail, verdict=res.verdict, impacts=res.impacts, target_at_end_m=goal.tolist(),
        displacement_m=[float(path.rate[0] * t_end), float(path.rate[1] * t_end)],
        sweet_spot_at_hit_m=None if spot is None else spot.tolist(), hit_error_m=hit_err, normal_error_deg=normal_err,
        speed_at_hit_m_s=speed, planned_speed_at_hit_m_s=float(final.speed), updates=len(recs),
        updates_applied=sum(r.result.applied for r in recs), updates_flagged=len(flagged), first_flag=first_flag,
        latency=latency(recs), summary=res.summary, ball_record=res.ball, ball_aim_error_m=_aim_error(res, goal),
        wall_time_s=float(res.wall_time_s),
    )


def _aim_error(res: RunResult, goal: np.ndarray) -> float | None:
    """How far from r(t_end) the ball was aimed: its centre at t_h minus (radius + half the frame) along the planned normal."""
    b = res.ball
    if b is None:
        return None
    normal = -np.asarray(b.incoming_velocity_m_s) / np.linalg.norm(b.incoming_velocity_m_s)
    aim = np.asarray(b.planned_hit_position_m) - (b.spec.radius_m + b.spec.face_half_thickness_m) * normal
    return float(np.linalg.norm(aim - goal))


def latency(recs: list[UpdateRecord]) -> LatencyFigures:
    """p50 / p99 / max of the updates' parts [s] (zeros without updates)."""
    def pct(values: list[float], q: float) -> float:
        return float(np.percentile(values, q)) if values else 0.0

    ik = [r.result.ik_time_s for r in recs]
    qp = [r.result.qp_time_s for r in recs]
    both = [a + b for a, b in zip(ik, qp)]
    ref = [r.reference_time_s for r in recs]
    tot = [r.total_time_s for r in recs]
    return LatencyFigures(updates=len(recs), ik_p50_s=pct(ik, 50), ik_p99_s=pct(ik, 99), qp_p50_s=pct(qp, 50),
                          qp_p99_s=pct(qp, 99), ik_qp_p99_s=pct(both, 99), ik_qp_max_s=max(both, default=0.0),
                          reference_p50_s=pct(ref, 50), reference_p99_s=pct(ref, 99), total_p50_s=pct(tot, 50),
                          total_p99_s=pct(tot, 99), total_max_s=max(tot, default=0.0))
