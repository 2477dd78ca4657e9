"""Stage ``validate``: run the offline swing in PyBullet with the ZMP stabiliser and judge it.

Reads ``offline.mcap`` (the spline, the fixed soles and the assembled URDF), samples the
plan at 1 kHz (:mod:`.reference`), runs it (:mod:`.run`): the nominal run, the
configured variants (stabiliser off, with the tennis ball) and optionally the
robustness cases (:mod:`.robustness`), and writes ``validate.mcap`` (schema:
docs/artefacts.md). The verdict of the nominal run is the stage's verdict; a failed
swing is a result, not an error, so the artefact is written either way.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from swingopt.pipeline.artefacts import ArtefactWriter
from swingopt.pipeline.foxglove import add_foxglove_channels
from swingopt.robots.loader import build_swing_model
from swingopt.pipeline.stage import Stage, StageContext
from swingopt.stages.validate.config import ValidateConf
from swingopt.stages.keypose.stage import SUPPORT_SCHEMA
from swingopt.robots.scene import scene_message, tf_message
from swingopt.stages.validate import robustness
from swingopt.stages.validate.ball import BallSpec
from swingopt.stages.validate.measure import FailureLimits
from swingopt.stages.validate.reference import build_reference, sole_poses
from swingopt.stages.validate.run import POST_HIT_S, RunResult, RunSpec, simulate
from swingopt.stages.validate.simulation import SimSettings
from swingopt.stages.validate.stabiliser import StabiliserGains

_OBJ = {"type": "object"}
COMPARE_RATE_HZ = 100.0
"""Rate of the per-run comparison series in ``/validate/compare``."""
FRICTION_RATE_HZ = 50.0
"""Rate of the plan's friction certificate (:func:`plan_friction`)."""


def plan_friction(sm, ref, floor_mu: float, rate_hz: float = FRICTION_RATE_HZ) -> dict:
    """The friction the plan itself needs, whatever tracks it (a controller-independent certificate).

    At each sample the planned ground wrench (full dynamics) must lie in both soles' contact
    wrench cone (:mod:`swingopt.robots.wrench_cone`); the least mu that holds it is compared
    with the floor's. A plan that needs more than the floor gives will slip or tip.

    Returns:
        ``floor_mu``, ``max_mu`` (inf: no mu up to 3 holds it, or none does because the ZMP
        leaves the soles), ``max_time_s``, ``above_floor_s`` (time the plan needs
        more than the floor [s]), ``first_above_s`` (or None), and the series ``t`` [s], ``mu``.
    """
    import torch

    from swingopt.robots import contact
    from swingopt.robots.dynamics import RigidBodyTree
    from swingopt.robots.wrench_cone import friction_needed

    step = max(1, int(round(1 / (rate_hz * (ref.t[1] - ref.t[0])))))
    idx = np.arange(0, len(ref.t), step)
    tree = RigidBodyTree(sm.kinematics, sm.urdf)
    with torch.no_grad():
        f, n = contact.ground_wrench(tree, *(torch.as_tensor(a[idx]) for a in (ref.q, ref.qd, ref.qdd)))
    mu = friction_needed(f.numpy(), n.numpy(), ref.soles, {side: sm.desc.soles[side] for side in ref.soles})
    above = mu > floor_mu + 1e-9
    k = int(np.argmax(mu))
    return {"floor_mu": floor_mu, "max_mu": float(mu[k]), "max_time_s": float(ref.t[idx[k]]),
            "above_floor_s": float(above.sum() * step * (ref.t[1] - ref.t[0])),
            "first_above_s": float(ref.t[idx[np.argmax(above)]]) if above.any() else None,
            "t": ref.t[idx], "mu": mu}


def run_spec(v: ValidateConf, label: str = "nominal") -> RunSpec:
    """The :class:`RunSpec` of the ``validate`` config (no ball, no push, no delay)."""
    return RunSpec(
        sim=SimSettings(time_step_s=v.time_step_s, friction_mu=v.friction_mu, solver_iterations=v.solver_iterations),
        gains={g: dict(x) for g, x in v.gains.items()}, feedforward=v.feedforward,
        stabiliser=StabiliserGains(**vars(v.stabiliser)), limits=FailureLimits(**vars(v.limits)),
        settle_s=v.settle_s, hold_s=v.hold_s, stop_on_failure=v.stop_on_failure, progress_every_s=v.progress_every_s,
        label=label, collision_scope=v.collision_scope,
    )


def variant_spec(v: ValidateConf, name: str) -> RunSpec:
    """The spec of a variant: ``stabiliser_off`` or ``ball``."""
    base = run_spec(v, name)
    if name == "stabiliser_off":
        return replace(base, stabiliser=replace(base.stabiliser, enabled=False))
    return replace(base, ball=BallSpec(**vars(v.ball)))


def finite(obj):
    """``obj`` with every non-finite float (NaN, inf) replaced by None (JSON has no such values)."""
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return finite(obj.tolist())
    if isinstance(obj, (float, np.floating)):
        return float(obj) if np.isfinite(obj) else None
    return obj


def run_record(res: RunResult, kind: str) -> dict:
    """The ``/validate/runs`` message of one run."""
    return finite({"label": res.spec.label, "kind": kind, "verdict": res.verdict.as_dict(), "failures": res.failures,
            "summary": res.summary, "ball": res.ball, "self_contacts": res.self_contacts,
            "non_sole_contacts": res.non_sole_contacts, "realtime_factor": res.realtime_factor, "wall_time_s": res.wall_time_s,
            "stabiliser": res.spec.stabiliser.enabled, "friction_mu": res.spec.sim.friction_mu,
            "mass_scale": res.spec.sim.mass_scale, "delay_s": res.spec.delay_s,
            "push": None if res.spec.push is None else {"force_n": list(res.spec.push.force_n), "duration_s": res.spec.push.duration_s}})


def compare_series(res: RunResult, ref, dt: float) -> dict:
    """Down-sampled series of one run for the with/without comparisons of the report."""
    a = res.arrays
    step = max(1, int(round(1 / (COMPARE_RATE_HZ * dt))))
    idx = np.arange(0, len(a["t"]), step)
    k = np.minimum(np.round(a["t"][idx] / dt).astype(int), len(ref.t) - 1)
    slip = {side: np.linalg.norm(a["sole_xy"][idx, i] - ref.soles[side].position[:2], axis=1) for i, side in enumerate(("left", "right"))}
    return {"label": res.spec.label, "t": a["t"][idx], "zmp": np.nan_to_num(a["zmp"][idx]), "zmp_ref": ref.zmp[k],
            "normal_speed": a["normal_speed"][idx], "normal_speed_ref": ref.normal_speed[k],
            "slip_left_m": slip["left"], "slip_right_m": slip["right"], "root_z": a["q"][idx, 2], "foot_fz": a["foot_fz"][idx],
            "verdict": res.verdict.as_dict()}


class ValidateStage(Stage):
    """Run the planned swing in PyBullet and judge it."""

    name = "validate"
    config_group = "validate"
    config_schema = ValidateConf
    report = "swingopt.stages.validate.report:render_validate"
    summary = "the swing in PyBullet with a ZMP stabiliser: verdict"
    requires = ("offline",)
    config_keys = ("robot", "validate")

    def preflight(self, conf) -> None:
        run_spec(conf.validate)

    def run(self, ctx: StageContext, out: ArtefactWriter) -> None:
        v = ctx.conf.validate
        off = ctx.artefact("offline")
        urdf = off.attachments["robot.urdf"].decode()
        sm = build_swing_model(ctx.conf.robot, urdf=urdf)
        support = off.first("/offline/support")
        spline = off.first("/offline/spline")
        ref = build_reference(sm, spline, sole_poses(support, sm), rate_hz=1 / v.time_step_s, time_scale=v.time_scale,
                              split=v.feedforward_split, split_mu=v.friction_mu)
        ctx.log.info("validate: plan t_h = %.3f s, t_f = %.2f s (time scale %.2f), %.2f m/s at t_h planned",
                     ref.hit_time_s, ref.duration_s, v.time_scale, float(ref.normal_speed[ref.index(ref.hit_time_s)]))
        friction = plan_friction(sm, ref, v.friction_mu)
        ctx.log.info("validate: the plan needs friction mu up to %s (at %.2f s; floor %.2f)%s",
                     f"{friction['max_mu']:.2f}" if np.isfinite(friction["max_mu"]) else "beyond 3", friction["max_time_s"],
                     v.friction_mu, "" if friction["first_above_s"] is None else
                     f": more than the floor for {friction['above_floor_s']:.2f} s from {friction['first_above_s']:.2f} s, it must slip or tip")
        # with the ball compared, the nominal and ball runs both go on to t_h + POST_HIT_S whatever fails first
        min_end = ref.hit_time_s + POST_HIT_S if "ball" in v.variants else None
        nominal = simulate(sm, ref, replace(run_spec(v), min_end_s=min_end))
        self._log(ctx, nominal)
        runs = [(nominal, "nominal")]
        for name in v.variants:
            res = simulate(sm, ref, replace(variant_spec(v, name), min_end_s=min_end if name == "ball" else None))
            self._log(ctx, res)
            runs.append((res, "variant"))
        rob = None
        if v.robustness.enabled:
            base = replace(run_spec(v, "robustness"), progress_every_s=0.0)
            results = robustness.run_cases(sm, ref, v.robustness, base)
            rob = robustness.table(results)
            runs += [(r, "robustness") for _, r in results]
            ctx.log.info("validate: robustness %d of %d runs succeed", rob["successes"], rob["runs"])
        self._write(ctx, out, sm, ref, runs, rob, support, urdf, friction)

    @staticmethod
    def _log(ctx: StageContext, res: RunResult) -> None:
        vd, s = res.verdict, res.summary
        speed = f", {s['speed_at_hit_m_s']:.2f} m/s at t_h ({100 * s['speed_error_at_hit']:+.1f} % of plan)" if "speed_at_hit_m_s" in s else ""
        ctx.log.info("validate [%s]: %s%s; min ZMP margin %.1f mm; real-time factor %.2f", res.spec.label,
                     "SUCCESS" if vd.success else f"FAILURE {vd.cause} at t = {vd.time_s:.3f} s: {vd.detail}", speed,
                     1000 * s["min_zmp_margin_m"], res.realtime_factor)

    def _write(self, ctx, out, sm, ref, runs, rob, support, urdf, friction) -> None:
        v, km = ctx.conf.validate, sm.kinematics
        nominal = runs[0][0]
        a = nominal.arrays
        dt = v.time_step_s
        for topic, schema in (("/validate/summary", "swingopt.ValidateSummary"), ("/validate/samples", "swingopt.ValidateSample"),
                              ("/validate/runs", "swingopt.ValidateRun"), ("/validate/compare", "swingopt.ValidateSeries")):
            out.add_channel(topic, schema, {**_OBJ, "title": schema})
        if rob is not None:
            out.add_channel("/validate/robustness", "swingopt.RobustnessTable", {**_OBJ, "title": "swingopt.RobustnessTable"})
        out.add_channel("/validate/support", "swingopt.SupportPolygon", SUPPORT_SCHEMA)
        add_foxglove_channels(out)
        effort = np.asarray(km.limits.effort, float)
        out.write("/validate/summary", finite({
            "verdict": nominal.verdict.as_dict(), "failures": nominal.failures, "summary": nominal.summary,
            "self_contacts": nominal.self_contacts, "non_sole_contacts": nominal.non_sole_contacts,
            "kept_pairs": nominal.kept_pairs, "excluded_pairs": nominal.excluded_pairs,
            "realtime_factor": nominal.realtime_factor, "wall_time_s": nominal.wall_time_s,
            "plan": {"hit_time_s": ref.hit_time_s, "duration_s": ref.duration_s, "time_scale": ref.time_scale,
                     "speed_at_hit_m_s": float(ref.normal_speed[ref.index(ref.hit_time_s)]),
                     "peak_speed_m_s": float(np.max(ref.normal_speed)), "friction": friction},
            "joint_names": km.joint_names, "effort_nm": effort, "velocity_limits_rad_s": km.limits.velocity,
            "variants": {r.spec.label: r.verdict.as_dict() for r, kind in runs if kind != "robustness"},
            "settings": {k: (vars(x) if hasattr(x, "__dataclass_fields__") else x) for k, x in vars(v).items()},
        }), 0)
        step = max(1, int(round(1 / (v.sample_rate_hz * dt))))
        k_ref = np.minimum(np.round(a["t"] / dt).astype(int), len(ref.t) - 1)
        for i in range(0, len(a["t"]), step):
            kr = k_ref[i]
            ts = int(round(float(a["t"][i]) * 1e9))
            out.write("/validate/samples", {
                "t": float(a["t"][i]), "q": a["q"][i], "q_ref": ref.q[kr], "qd": a["qd"][i], "tau": a["tau"][i],
                "tau_ratio": a["tau"][i] / effort, "zmp": np.nan_to_num(a["zmp"][i], nan=0.0), "zmp_valid": bool(np.all(np.isfinite(a["zmp"][i]))),
                "zmp_ref": a["zmp_ref"][i], "zmp_target": np.nan_to_num(a["zmp_target"][i]), "foot_fz": a["foot_fz"][i],
                "sole_xy": a["sole_xy"][i], "sole_yaw": a["sole_yaw"][i], "toe_height": a["toe_height"][i],
                "heel_height": a["heel_height"][i], "com": a["com"][i], "com_ref": ref.com[kr], "sweet_spot": a["sweet_spot"][i],
                "sweet_spot_ref": ref.sweet_spot[kr], "normal_speed": float(a["normal_speed"][i]),
                "normal_speed_ref": float(ref.normal_speed[kr]), "stabiliser_offsets": a["stab"][i],
            }, max(ts, 0))
        for res, kind in runs:
            out.write("/validate/runs", run_record(res, kind), 0)
            if kind != "robustness":
                out.write("/validate/compare", finite(compare_series(res, ref, dt)), 0)
        if rob is not None:
            out.write("/validate/robustness", finite(rob), 0)
        out.write("/validate/support", support, 0)
        out.write("/robot/scene", scene_message(urdf, 0), 0)
        tf_step = max(1, int(round(1 / (50.0 * dt))))
        for i in range(0, len(a["t"]), tf_step):
            ts = max(0, int(round(float(a["t"][i]) * 1e9)))
            out.write("/tf", tf_message(km, a["q"][i], ts), ts)
        out.attach("robot.urdf", urdf.encode(), "application/xml")
        if v.render or v.video:
            from swingopt.stages.validate.pictures import animation_gif, snapshot_strip

            t_end = float(a["t"][-1])
            times = sorted(set(np.linspace(0, t_end, 8).round(3)) | ({round(ref.hit_time_s, 3)} if ref.hit_time_s <= t_end else set()))
            idx = [int(np.argmin(np.abs(a["t"] - t))) for t in times]
            if v.render:
                out.attach("validate_strip.png", snapshot_strip(urdf, a["q"][idx], km.joint_names), "image/png")
            if v.video:
                frames = np.arange(0, len(a["t"]), max(1, int(round(1 / (v.video_fps * dt)))))
                out.attach("validate.gif", animation_gif(urdf, a["q"][frames], km.joint_names, v.video_fps), "image/gif")
