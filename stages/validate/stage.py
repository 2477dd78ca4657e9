"""Stage ``validate``: run the offline swing in PyBullet with the ZMP stabiliser and judge it.

Reads ``offline.mcap`` (the spline, the fixed soles and the assembled URDF), samples the
plan at 1 kHz (:mod:`.reference`), runs it (:mod:`.run`): the nominal run, the
configured variants (stabiliser off, with the tennis ball) and optionally the
robustness cases (:mod:`.robustness`), and writes ``validate.mcap`` (:mod:`.artefact`; schema:
:mod:`.messages`, docs/artefacts.md). The verdict of the nominal run is the stage's verdict; a failed
swing is a result, not an error, so the artefact is written either way.
"""

from __future__ import annotations

from dataclasses import replace

from swingopt.pipeline.artefacts import ArtefactWriter
from swingopt.pipeline.stage import StageContext
from swingopt.robots.loader import build_swing_model
from swingopt.stages.keypose.messages import SupportPolygon
from swingopt.stages.offline.messages import SPLINE_TOPIC, BSplineMessage
from swingopt.stages.offline.messages import SUPPORT_TOPIC as OFFLINE_SUPPORT_TOPIC
from swingopt.stages.validate import robustness
from swingopt.stages.validate.artefact import Runs, write_validate
from swingopt.stages.validate.config import ValidateConf
from swingopt.stages.validate.friction import plan_friction
from swingopt.stages.validate.reference import build_reference, sole_poses
from swingopt.stages.validate.run import POST_HIT_S, RunResult, simulate
from swingopt.stages.validate.settings import BallSpec, ReferenceSettings, RunSpec, mirror


def variant_spec(v: ValidateConf, name: str) -> RunSpec:
    """The spec of a variant of ``validate.variants``: ``stabiliser_off`` or ``ball``."""
    base = RunSpec.of(v, name)
    if name == "stabiliser_off":
        return replace(base, stabiliser=replace(base.stabiliser, enabled=False))
    return replace(base, ball=mirror(BallSpec, v.ball))


def preflight(conf) -> None:
    """The run settings build from the config (each blamed on its key)."""
    RunSpec.of(conf.validate, "nominal")


def run(ctx: StageContext, out: ArtefactWriter) -> None:
    """The nominal run, the variants and the robustness cases; ``validate.mcap``."""
    v = ctx.conf.validate
    off = ctx.artefact("offline")
    urdf = off.attachments["robot.urdf"].decode()
    sm = build_swing_model(ctx.conf.robot, urdf=urdf)
    support = off.read_first(OFFLINE_SUPPORT_TOPIC, SupportPolygon)
    ref = build_reference(sm, off.read_first(SPLINE_TOPIC, BSplineMessage), sole_poses(support, sm), ReferenceSettings.of(v))
    ctx.log.info("validate: plan t_h = %.3f s, t_f = %.2f s (time scale %.2f), %.2f m/s at t_h planned",
                 ref.hit_time_s, ref.duration_s, v.time_scale, float(ref.normal_speed[ref.index(ref.hit_time_s)]))
    friction = plan_friction(sm, ref, v.friction_mu)
    ctx.log.info("validate: the plan needs friction mu up to %s (at %.2f s; floor %.2f)%s",
                 "beyond 3" if friction.max_mu is None else f"{friction.max_mu:.2f}", friction.max_time_s, v.friction_mu,
                 "" if friction.first_above_s is None else
                 f": more than the floor for {friction.above_floor_s:.2f} s from {friction.first_above_s:.2f} s, it must slip or tip")
    # with the ball compared, the nominal and ball runs both go on to t_h + POST_HIT_S whatever fails first
    min_end = ref.hit_time_s + POST_HIT_S if "ball" in v.variants else None
    runs = [(one_run(ctx, sm, ref, replace(RunSpec.of(v, "nominal"), min_end_s=min_end)), "nominal")]
    for name in v.variants:
        runs.append((one_run(ctx, sm, ref, replace(variant_spec(v, name), min_end_s=min_end if name == "ball" else None)), "variant"))
    rob = None
    if v.robustness.enabled:
        base = replace(RunSpec.of(v, "robustness"), progress_every_s=0.0)
        results = robustness.run_cases(sm, ref, v.robustness, base)
        rob = robustness.table(results)
        runs += [(r, "robustness") for _, r in results]
        ctx.log.info("validate: robustness %d of %d runs succeed", rob.successes, rob.runs)
    write_validate(out, v, sm, Runs(ref, friction, runs, rob), support, urdf)

def one_run(ctx: StageContext, sm, ref, spec: RunSpec) -> RunResult:
    """One run, with its log line (verdict, speed at t_h, ZMP margin, ball impacts, real-time factor)."""
    res = simulate(sm, ref, spec)
    vd, s = res.verdict, res.summary
    speed = "" if s.speed_at_hit_m_s is None else \
        f", {s.speed_at_hit_m_s:.2f} m/s at t_h ({100 * s.speed_error_at_hit:+.1f} % of plan)"
    margin = "none (no contact)" if s.min_zmp_margin_m is None else f"{1000 * s.min_zmp_margin_m:.1f} mm"
    verdict = f"FAILURE {vd.cause} at t = {vd.time_s:.3f} s: {vd.detail}" if not vd.success else \
        f"SUCCESS ({vd.detail})" if res.impacts else "SUCCESS"
    ctx.log.info("validate [%s]: %s%s; min ZMP margin %s; real-time factor %.2f", res.spec.label, verdict, speed, margin,
                 res.realtime_factor)
    return res
