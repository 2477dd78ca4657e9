"""The last step of a run: the figures of :class:`~swingopt.stages.validate.messages.RunSummary` from its arrays.

Speed and racket at t_h against the plan (and the t_h checks of the monitor), the balance after the hit,
ZMP margin and tracking error, slip, lift-off, torque ratios and saturation, joint tracking error; and the
ball's figures. Every figure compares the measured arrays with the reference the run executed (the
spliced one when a hook changed it).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from swingopt.pipeline.messages import finite_or_none
from swingopt.stages.validate.ball import aim
from swingopt.stages.validate.control import BallState, ControlLoop
from swingopt.stages.validate.measure import Monitor, lift_intervals
from swingopt.stages.validate.messages import AfterHit, BallRecord, RunSummary
from swingopt.stages.validate.reference import SIDES, Reference
from swingopt.stages.validate.settings import BallAim, BallSpec

POST_HIT_S = 0.3
"""Window after t_h over which the balance with and without the ball is compared [s]."""


def hit_figures(arrays: dict[str, np.ndarray], ref: Reference, monitor: Monitor) -> dict[str, Any]:
    """Speed and sweet-spot error at t_h and the peak speed against the plan (None before t_h); runs the t_h checks."""
    t, speed = arrays["t"], arrays["normal_speed"]
    names = ("speed_at_hit_m_s", "speed_at_hit_plan_m_s", "speed_error_at_hit", "peak_speed_m_s", "peak_time_s",
             "peak_speed_plan_m_s", "peak_time_plan_s", "racket_error_at_hit_m")
    if t[-1] < ref.hit_time_s - 1e-9:
        return {"reached_hit": False, **dict.fromkeys(names)}
    k_h, k_ref = int(np.argmin(np.abs(t - ref.hit_time_s))), ref.index(ref.hit_time_s)
    pos_err = float(np.linalg.norm(arrays["sweet_spot"][k_h] - ref.sweet_spot[k_ref]))
    speed_ref = float(ref.normal_speed[k_ref])
    monitor.check_hit(ref.hit_time_s, pos_err, float(speed[k_h]), speed_ref)
    peak = int(np.argmax(np.where(t <= ref.duration_s, speed, -np.inf)))
    values = (float(speed[k_h]), speed_ref, float(speed[k_h] / speed_ref - 1), float(speed[peak]), float(t[peak]),
              float(np.max(ref.normal_speed)), float(ref.t[int(np.argmax(ref.normal_speed))]), pos_err)
    return {"reached_hit": True, **dict(zip(names, values))}


def after_hit(arrays: dict[str, np.ndarray], ref: Reference, monitor: Monitor) -> AfterHit | None:
    """The balance from t_h to t_h + :data:`POST_HIT_S` (None when the run ended before)."""
    t, zmp = arrays["t"], arrays["zmp"]
    post = (t >= ref.hit_time_s) & (t <= ref.hit_time_s + POST_HIT_S)
    if not np.any(post) or t[-1] < ref.hit_time_s + POST_HIT_S - 1e-9:
        return None
    valid = post & np.all(np.isfinite(zmp), axis=1)
    k_h0 = int(np.flatnonzero(post)[0])
    return AfterHit(
        window_s=[ref.hit_time_s, ref.hit_time_s + POST_HIT_S],
        zmp_error_max_m=float(np.max(np.linalg.norm(zmp[valid] - arrays["zmp_ref"][valid], axis=1))) if np.any(valid) else None,
        min_zmp_margin_m=float(min(monitor.poly.margin(z) for z in zmp[valid])) if np.any(valid) else None,
        slip_m={side: float(np.max(np.linalg.norm(arrays["sole_xy"][post, i] - arrays["sole_xy"][k_h0, i], axis=1)))
                for i, side in enumerate(SIDES)},
        root_tilt_change_deg=float(np.degrees(np.max(np.abs(arrays["q"][post, 3:5] - arrays["q"][k_h0, 3:5])))),
    )


def summarise(loop: ControlLoop, arrays: dict[str, np.ndarray], steps: int) -> RunSummary:
    """The figures of one run (call once, after its last step: it runs the monitor's t_h checks)."""
    ref, monitor, sim, dt = loop.ref, loop.monitor, loop.world.sim, loop.dt
    names = loop.sm.kinematics.joint_names
    arrays["normal_speed"] = np.einsum("ij,ij->i", arrays["normal"], arrays["sweet_spot_velocity"])
    hit = hit_figures(arrays, ref, monitor)
    ratio = np.abs(arrays["tau"]) / sim.effort
    zmp_err = np.linalg.norm(arrays["zmp"] - arrays["zmp_ref"], axis=1)
    zmp_err = zmp_err[np.isfinite(zmp_err)] if np.any(np.isfinite(zmp_err)) else np.array([np.nan])  # NaN: no contact
    kr = np.minimum(np.round(arrays["t"] / dt).astype(int), len(ref.t) - 1)
    slip_yaw = np.abs(np.degrees((arrays["sole_yaw"] - [ref.soles[s].yaw for s in SIDES] + np.pi) % (2 * np.pi) - np.pi))
    return RunSummary(
        **hit, hit_time_s=ref.hit_time_s, duration_s=ref.duration_s, after_hit=after_hit(arrays, ref, monitor),
        simulated_s=float(arrays["t"][-1]), min_zmp_margin_m=finite_or_none(monitor.min_zmp_margin),
        min_zmp_margin_time_s=monitor.min_zmp_margin_time,
        zmp_error_rms_m=finite_or_none(np.sqrt(np.mean(zmp_err**2))), zmp_error_max_m=finite_or_none(np.max(zmp_err)),
        max_slip_m={side: float(np.max(np.linalg.norm(arrays["sole_xy"][:, i] - ref.soles[side].position[:2], axis=1)))
                    for i, side in enumerate(SIDES)},
        max_slip_yaw_deg={side: float(np.max(slip_yaw[:, i])) for i, side in enumerate(SIDES)},
        lift_off={side: {part: lift_intervals(arrays["t"], arrays[f"{part}_height"][:, i], loop.spec.limits.lift_threshold_m)
                         for part in ("toe", "heel")} for i, side in enumerate(SIDES)},
        max_torque_ratio={name: float(ratio[:, j].max()) for j, name in enumerate(names)},
        saturated_steps={name: int(sim.clipped_steps[j]) for j, name in enumerate(names) if sim.clipped_steps[j]},
        saturated_fraction=float(np.mean(np.any(ratio >= 1 - 1e-12, axis=1))),
        joint_error_max_rad=float(np.max(np.abs(arrays["q"][:, 6:] - ref.q[kr, 6:]))),
        zmp_target_projected_steps=int(loop.stab.projected_steps), steps=steps,
    )


def ball_record(spec: BallSpec, b: BallState, ref: Reference, at: BallAim | None) -> BallRecord:
    """The ball's path and the hit: where it came from, when it touched and left the racket, how it left (a run that
    ended before the launch gives the launch the executed plan aims at)."""
    launch = b.launch if b.launch is not None else aim(spec, ref, at)
    v = b.exit_velocity
    speed = None if v is None else float(np.linalg.norm(v))
    return BallRecord(
        spec=spec, launch_time_s=launch.time_s, launch_position_m=launch.position.tolist(),
        launch_velocity_m_s=launch.velocity.tolist(), planned_hit_position_m=launch.hit_position.tolist(),
        incoming_velocity_m_s=launch.hit_velocity.tolist(), touched_at_s=b.touched_at, left_at_s=b.left_at,
        hit=b.touched_at is not None, exit_velocity_m_s=None if v is None else v.tolist(), exit_speed_m_s=speed,
        exit_direction=None if v is None else (v / speed).tolist(),
        exit_elevation_deg=None if v is None else float(np.degrees(np.arcsin(v[2] / speed))),
        exit_azimuth_deg=None if v is None else float(np.degrees(np.arctan2(v[1], v[0]))),
    )
