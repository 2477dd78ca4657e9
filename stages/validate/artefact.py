"""What the validate stage writes to ``validate.mcap``: the typed messages of its runs (docs/artefacts.md)."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from swingopt.pipeline.artefacts import ArtefactWriter
from swingopt.pipeline.foxglove import add_foxglove_channels
from swingopt.robots.loader import SwingModel
from swingopt.robots.scene import scene_message, tf_message
from swingopt.stages.keypose.messages import SupportPolygon
from swingopt.stages.validate import messages
from swingopt.stages.validate.config import ValidateConf
from swingopt.stages.validate.pictures import animation_gif, snapshot_strip
from swingopt.stages.validate.reference import SIDES, Reference
from swingopt.stages.validate.run import RunResult

COMPARE_RATE_HZ = 100.0
"""Rate of the per-run comparison series in ``/validate/compare``."""
TF_RATE_HZ = 50.0
"""Rate of the ``/tf`` frames of the nominal run (Foxglove)."""


@dataclass(frozen=True)
class Runs:
    """Everything the stage ran: the plan, its friction certificate, the runs with their kind, the robustness table."""

    ref: Reference
    friction: messages.FrictionCertificate
    runs: list[tuple[RunResult, str]]
    robustness: messages.RobustnessTable | None

    @property
    def nominal(self) -> RunResult:
        return self.runs[0][0]


def _realtime(res: RunResult) -> float | None:
    return res.realtime_factor if np.isfinite(res.realtime_factor) else None


def run_message(res: RunResult, kind: str) -> messages.ValidateRun:
    """The ``/validate/runs`` message of one run."""
    s = res.spec
    return messages.ValidateRun(label=s.label, kind=kind, verdict=res.verdict, failures=res.failures, impacts=res.impacts,
                       summary=res.summary, ball=res.ball, self_contacts=res.self_contacts, non_sole_contacts=res.non_sole_contacts,
                       realtime_factor=_realtime(res), wall_time_s=res.wall_time_s, stabiliser=s.stabiliser.enabled,
                       friction_mu=s.sim.friction_mu, mass_scale=s.sim.mass_scale, delay_s=s.delay_s,
                       push=None if s.push is None else messages.PushRecord(list(s.push.force_n), s.push.duration_s))


def _reference_index(res: RunResult, index: np.ndarray | slice) -> np.ndarray:
    """The executed reference's sample index of each recorded step."""
    return np.minimum(np.round(res.arrays["t"][index] / res.reference.time_step_s).astype(int), len(res.reference.t) - 1)


def compare_series(res: RunResult) -> messages.ValidateSeries:
    """Down-sampled series of one run for the with/without comparisons of the report."""
    a, ref = res.arrays, res.reference
    idx = np.arange(0, len(a["t"]), max(1, int(round(1 / (COMPARE_RATE_HZ * ref.time_step_s)))))
    k = _reference_index(res, idx)
    slip = {side: np.linalg.norm(a["sole_xy"][idx, i] - ref.soles[side].position[:2], axis=1) for i, side in enumerate(SIDES)}
    return messages.ValidateSeries(label=res.spec.label, t=a["t"][idx].tolist(), zmp=np.nan_to_num(a["zmp"][idx]).tolist(),
                          zmp_ref=ref.zmp[k].tolist(), normal_speed=a["normal_speed"][idx].tolist(),
                          normal_speed_ref=ref.normal_speed[k].tolist(), slip_left_m=slip["left"].tolist(),
                          slip_right_m=slip["right"].tolist(), root_z=a["q"][idx, 2].tolist(), foot_fz=a["foot_fz"][idx].tolist(),
                          verdict=res.verdict)


def summary_message(v: ValidateConf, sm: SwingModel, done: Runs) -> messages.ValidateSummary:
    """The ``/validate/summary`` message: the nominal run, the plan, every non-robustness verdict, the settings."""
    nominal, ref, km = done.nominal, done.ref, sm.kinematics
    plan = messages.PlanFigures(hit_time_s=ref.hit_time_s, duration_s=ref.duration_s, time_scale=ref.time_scale,
                       speed_at_hit_m_s=float(ref.normal_speed[ref.index(ref.hit_time_s)]),
                       peak_speed_m_s=float(np.max(ref.normal_speed)), friction=done.friction)
    settings: dict[str, Any] = {k: (vars(x) if hasattr(x, "__dataclass_fields__") else x) for k, x in vars(v).items()}
    return messages.ValidateSummary(
        verdict=nominal.verdict, failures=nominal.failures, impacts=nominal.impacts, summary=nominal.summary,
        self_contacts=nominal.self_contacts, non_sole_contacts=nominal.non_sole_contacts, kept_pairs=nominal.kept_pairs,
        excluded_pairs=nominal.excluded_pairs, realtime_factor=_realtime(nominal), wall_time_s=nominal.wall_time_s, plan=plan,
        joint_names=list(km.joint_names), effort_nm=list(map(float, km.limits.effort)),
        velocity_limits_rad_s=list(map(float, km.limits.velocity)),
        variants={r.spec.label: r.verdict for r, kind in done.runs if kind != "robustness"}, settings=settings)


def samples(res: RunResult, effort: np.ndarray, rate_hz: float) -> Iterator[tuple[int, messages.ValidateSample]]:
    """``(log time [ns], message)`` of the run at ``rate_hz`` (the ``/validate/samples`` channel)."""
    a, ref = res.arrays, res.reference
    k_ref = _reference_index(res, slice(None))
    for i in range(0, len(a["t"]), max(1, int(round(1 / (rate_hz * ref.time_step_s))))):
        kr = k_ref[i]
        yield max(int(round(float(a["t"][i]) * 1e9)), 0), messages.ValidateSample(
            t=float(a["t"][i]), q=a["q"][i].tolist(), q_ref=ref.q[kr].tolist(), qd=a["qd"][i].tolist(), tau=a["tau"][i].tolist(),
            tau_ratio=(a["tau"][i] / effort).tolist(), zmp=np.nan_to_num(a["zmp"][i], nan=0.0).tolist(),
            zmp_valid=bool(np.all(np.isfinite(a["zmp"][i]))), zmp_ref=a["zmp_ref"][i].tolist(),
            zmp_target=np.nan_to_num(a["zmp_target"][i]).tolist(), foot_fz=a["foot_fz"][i].tolist(), sole_xy=a["sole_xy"][i].tolist(),
            sole_yaw=a["sole_yaw"][i].tolist(), toe_height=a["toe_height"][i].tolist(), heel_height=a["heel_height"][i].tolist(),
            com=a["com"][i].tolist(), com_ref=ref.com[kr].tolist(), sweet_spot=a["sweet_spot"][i].tolist(),
            sweet_spot_ref=ref.sweet_spot[kr].tolist(), normal_speed=float(a["normal_speed"][i]),
            normal_speed_ref=float(ref.normal_speed[kr]), stabiliser_offsets=a["stab"][i].tolist())


def write_validate(out: ArtefactWriter, v: ValidateConf, sm: SwingModel, done: Runs, support: SupportPolygon, urdf: str) -> None:
    """Every channel and attachment of ``validate.mcap``."""
    km = sm.kinematics
    for topic, cls in messages.CHANNELS.items():
        if topic != messages.ROBUSTNESS_TOPIC or done.robustness is not None:
            out.add_channel(topic, cls)
    add_foxglove_channels(out)
    out.write(messages.SUMMARY_TOPIC, summary_message(v, sm, done), 0)
    for t_ns, sample in samples(done.nominal, np.asarray(km.limits.effort, float), v.sample_rate_hz):
        out.write(messages.SAMPLES_TOPIC, sample, t_ns)
    for res, kind in done.runs:
        out.write(messages.RUNS_TOPIC, run_message(res, kind), 0)
        if kind != "robustness":
            out.write(messages.COMPARE_TOPIC, compare_series(res), 0)
    if done.robustness is not None:
        out.write(messages.ROBUSTNESS_TOPIC, done.robustness, 0)
    out.write(messages.SUPPORT_TOPIC, support, 0)
    out.write("/robot/scene", scene_message(urdf, 0), 0)
    a = done.nominal.arrays
    for i in range(0, len(a["t"]), max(1, int(round(1 / (TF_RATE_HZ * v.time_step_s))))):
        ts = max(0, int(round(float(a["t"][i]) * 1e9)))
        out.write("/tf", tf_message(km, a["q"][i], ts), ts)
    out.attach("robot.urdf", urdf.encode(), "application/xml")
    attach_pictures(out, v, sm, done, urdf)


def attach_pictures(out: ArtefactWriter, v: ValidateConf, sm: SwingModel, done: Runs, urdf: str) -> None:
    """The snapshot strip of the nominal run (``validate.render``) and its GIF (``validate.video``)."""
    a, names, dt = done.nominal.arrays, sm.kinematics.joint_names, v.time_step_s
    t_end, t_h = float(a["t"][-1]), done.ref.hit_time_s
    times = sorted(set(np.linspace(0, t_end, 8).round(3)) | ({round(t_h, 3)} if t_h <= t_end else set()))
    idx = [int(np.argmin(np.abs(a["t"] - t))) for t in times]
    if v.render:
        out.attach("validate_strip.png", snapshot_strip(urdf, a["q"][idx], names), "image/png")
    if v.video:
        frames = np.arange(0, len(a["t"]), max(1, int(round(1 / (v.video_fps * dt)))))
        out.attach("validate.gif", animation_gif(urdf, a["q"][frames], names, v.video_fps), "image/gif")
