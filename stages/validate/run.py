"""One validation run: set up PyBullet, settle in the initial key pose, track the swing, measure, judge.

:func:`simulate` is a pure function of its :class:`RunSpec` and the plan: it opens a
fresh client, so runs in joblib workers or in a loop share nothing, and two identical
calls give bit-identical :class:`RunResult` arrays.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np
import pybullet as p

from swingopt.robots.assembly import SWEET_SPOT_FRAME
from swingopt.robots.loader import SwingModel
from swingopt.robots.support import SupportPolygon
from swingopt.stages.validate.ball import Ball, BallSpec, plan_launch
from swingopt.stages.validate.measure import FailureLimits, Monitor, Recorder, Verdict, lift_intervals
from swingopt.stages.validate.reference import SIDES, Reference
from swingopt.robots.rotations import matrix_to_rpy, quat_to_matrix
from swingopt.stages.validate.simulation import SimSettings, Simulation
from swingopt.stages.validate.stabiliser import Sensors, Stabiliser, StabiliserGains
from swingopt.stages.validate.tracking import block_inertias, joint_gains, tracking_torque

log = logging.getLogger("swingopt")

POST_HIT_S = 0.3
"""Window after t_h over which the balance with and without the ball is compared [s]."""

DEFAULT_GAINS = {"legs": {"kp": 1500.0, "kd": 10.0}, "ankles": {"kp": 500.0, "kd": 3.0}, "torso": {"kp": 2000.0, "kd": 15.0},
                 "arms": {"frequency_hz": 10.0, "damping_ratio": 1.0}, "head": {"frequency_hz": 5.0, "damping_ratio": 1.0}}
"""Default joint gains (= conf/validate/default.yaml). Leg and torso damping is kept low: with kd = 30 N m s/rad
the legs went unstable under a 5 ms actuation delay (measured); with these gains 5 ms survives, 10 ms does not."""


@dataclass(frozen=True)
class Push:
    """A horizontal push on the root link: force (3,) [N] world, from ``time_s`` (swing time) for ``duration_s``."""

    force_n: tuple[float, float, float] = (0.0, 60.0, 0.0)
    time_s: float | None = None  # None: at t_h
    duration_s: float = 0.1


@dataclass(frozen=True)
class RunSpec:
    """Everything one run depends on besides the plan.

    Attributes:
        sim: physics settings.
        gains: ``{group: {"kp", "kd"}}`` joint PD gains.
        feedforward: add the plan's inverse-dynamics torques.
        stabiliser: stabiliser gains (``enabled`` switches it).
        limits: failure thresholds.
        settle_s: time standing in the initial key pose before the swing [s].
        hold_s: time holding the final pose after the swing [s].
        delay_s: actuation delay [s] (torques act this long after they are computed).
        push: optional push on the root.
        ball: optional tennis ball.
        stop_on_failure: end the run ``tail_s`` after the first failure.
        tail_s: see ``stop_on_failure`` [s].
        min_end_s: the run goes on at least to this swing time [s], failure or not (None: no minimum);
            the stage sets t_h + ``POST_HIT_S`` for the runs it compares with and without the ball.
        progress_every_s: log a progress line every this many simulated seconds (0: never).
        label: name of the run in log lines.
        collision_scope: ``"all"`` checks every :func:`candidate_pairs` pair; ``"plan"`` only the
            self-collision pairs the plan was optimised against (robot.yaml ``collision_pairs``, Eq. 13).
        model_period_s: how often the PD's group inertias are refreshed from the mass matrix at the measured
            posture [s] (10 ms: a ``calculateMassMatrix`` call costs about 0.5 ms here; the
            joints move at most 0.04-0.09 rad in 10 ms at the 4 / 9 rad/s limits).
    """

    sim: SimSettings = field(default_factory=SimSettings)
    gains: dict = field(default_factory=lambda: {k: dict(v) for k, v in DEFAULT_GAINS.items()})
    feedforward: bool = True
    stabiliser: StabiliserGains = field(default_factory=StabiliserGains)
    limits: FailureLimits = field(default_factory=FailureLimits)
    settle_s: float = 0.3
    hold_s: float = 0.5
    delay_s: float = 0.0
    push: Push | None = None
    ball: BallSpec | None = None
    stop_on_failure: bool = True
    tail_s: float = 0.1
    min_end_s: float | None = None
    progress_every_s: float = 0.5
    label: str = "nominal"
    collision_scope: str = "all"
    model_period_s: float = 0.01


@dataclass
class RunResult:
    """What one run measured.

    Attributes:
        spec: the run's spec.
        verdict: success or the first failure.
        failures: every failure cause seen (first event of each), as dicts.
        arrays: per-step arrays (``t`` swing time [s] from 0, ``q`` (39), ``qd`` (33), ``tau`` applied (33),
            ``zmp``, ``zmp_ref``, ``zmp_target`` (2), ``foot_fz`` (2: left, right), ``sole_xy`` (2, 2),
            ``sole_yaw`` (2), ``toe_height``, ``heel_height`` (2), ``com`` (3), ``sweet_spot`` (3),
            ``sweet_spot_velocity`` (3), ``normal`` (3), ``stab`` (33 reference offsets)).
        summary: scalar figures (see :func:`summarise`).
        self_contacts, non_sole_contacts: first contact of each pair / link, with its time.
        excluded_pairs: candidate self-collision pairs whose boxes already touch in a key pose of the plan (initial,
            hitting or final: the bounding boxes over-approximate the links there; not checked).
        kept_pairs: the self-collision pairs PyBullet checks.
        ball: ball figures (or None).
        wall_time_s: wall time of the swing loop [s]; realtime_factor: simulated / wall seconds of that loop.
    """

    spec: RunSpec
    verdict: Verdict
    failures: list[dict]
    arrays: dict[str, np.ndarray]
    summary: dict
    self_contacts: list[dict]
    non_sole_contacts: list[dict]
    excluded_pairs: list[list[str]]
    kept_pairs: list[list[str]]
    ball: dict | None
    wall_time_s: float
    realtime_factor: float


def candidate_pairs(sm: SwingModel) -> list[tuple[str, str]]:
    """Self-collision pairs worth checking: links that are not neighbours and can actually meet.

    A pair is a candidate when both links have collision boxes, they are at least three
    joints apart in the kinematic tree, and one of them is a distal arm link (the links
    after the fourth joint of an arm group, and the racket) or they are the knees, shins
    and feet of opposite legs. The rest (e.g. thigh against pelvis) can only touch
    through the joint limits, and filtering them keeps the step fast.
    """
    import xml.etree.ElementTree as ET

    root = ET.fromstring(sm.urdf)
    parent = {j.find("child").get("link"): j.find("parent").get("link") for j in root.findall("joint")}
    shaped = {e.get("name") for e in root.findall("link") if e.find("collision") is not None}
    child_of_joint = {j.get("name"): j.find("child").get("link") for j in root.findall("joint")}
    g = sm.desc.groups

    def chain(link):
        out = [link]
        while link in parent:
            link = parent[link]
            out.append(link)
        return out

    def distance(a, b):
        ca, cb = chain(a), chain(b)
        common = next(x for x in ca if x in cb)
        return ca.index(common) + cb.index(common)

    def descendants(link):
        return {x for x in parent if link in chain(x)}

    distal = set()
    for arm in ("right_arm", "left_arm"):
        first = child_of_joint[g[arm][3]]
        distal |= {first} | descendants(first)
    legs = {side: set() for side in ("left_leg", "right_leg")}
    for side in legs:
        first = child_of_joint[g[side][2]]
        legs[side] = {first} | descendants(first)
    names = sorted(shaped)
    pairs = []
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            if distance(a, b) < 3:
                continue
            limb = a in distal or b in distal
            knees = (a in legs["left_leg"] and b in legs["right_leg"]) or (b in legs["left_leg"] and a in legs["right_leg"])
            if limb or knees:
                pairs.append((a, b))
    return pairs


def _foot_links(sm: SwingModel) -> dict[str, str]:
    import xml.etree.ElementTree as ET

    root = ET.fromstring(sm.urdf)
    parent = {j.find("child").get("link"): j.find("parent").get("link") for j in root.findall("joint")}
    return {side: parent[sm.desc.soles[side].frame] for side in SIDES}


def simulate(sm: SwingModel, ref: Reference, spec: RunSpec) -> RunResult:
    """Run the swing of ``ref`` in PyBullet under ``spec`` and judge it.

    Args:
        sm: the swing model (URDF, kinematics, sole rectangles).
        ref: the plan at the control rate (its step must equal ``spec.sim.time_step_s``).
        spec: settings of the run.
    """
    dt = spec.sim.time_step_s
    if abs((ref.t[1] - ref.t[0]) - dt) > 1e-12:
        raise ValueError(f"reference step {ref.t[1] - ref.t[0]} s differs from the simulation step {dt} s")
    km = sm.kinematics
    feet = _foot_links(sm)
    sole_frames = {side: sm.desc.soles[side].frame for side in SIDES}
    sole_spec = {side: sm.desc.soles[side] for side in SIDES}
    polygon = SupportPolygon.of(ref.soles["left"], ref.soles["right"], sole_spec["left"], sole_spec["right"])
    if spec.collision_scope == "plan":
        pairs = [tuple(x) for x in sm.desc.collision_pairs]
    elif spec.collision_scope == "all":
        pairs = candidate_pairs(sm)
    else:
        raise ValueError(f"collision_scope {spec.collision_scope!r}: allowed 'all', 'plan'")
    with Simulation(sm.urdf, list(km.joint_names), km.root_link, feet, pairs, spec.sim) as sim:
        # pairs whose boxes touch in a key pose of the plan (initial, hitting, final): the figures' bounding boxes
        # over-approximate those links there (the real robot takes these poses), so they are not checked
        touching: set[tuple[str, str]] = set()
        for q_key in (ref.q[ref.index(ref.hit_time_s)], ref.q[-1], ref.q[0]):
            sim.reset(q_key)
            p.performCollisionDetection(physicsClientId=sim.cid)
            touching |= {tuple(sorted((c.link, c.other))) for c in sim.contacts() if c.other not in ("floor", "ball")}
        excluded = sorted(touching)
        gains = joint_gains(km.joint_names, sm.desc.groups, spec.gains)
        for a, b in excluded:
            p.setCollisionFilterPair(sim.body, sim.body, sim.link_index[a], sim.link_index[b], 0, physicsClientId=sim.cid)
        kept = [list(x) for x in sim.kept_pairs if tuple(sorted(x)) not in set(excluded)]
        ball = Ball(sim, spec.ball) if spec.ball is not None else None
        launch = None
        if ball is not None:
            k_h = ref.index(ref.hit_time_s)
            launch = plan_launch(spec.ball, ref.hit_time_s, ref.sweet_spot[k_h], ref.normal[k_h])
        stab = Stabiliser(spec.stabiliser, ref, polygon.hull, km.n_joints, dt)
        monitor = Monitor(spec.limits, polygon.hull, sim.effort, km.limits.velocity, list(km.joint_names), dt)
        rec = Recorder()
        delay = int(round(spec.delay_s / dt))
        pending: deque = deque([np.zeros(km.n_joints)] * delay)
        n_settle = int(round(spec.settle_s / dt))
        n_swing = len(ref.t)
        n_total = n_settle + n_swing + int(round(spec.hold_s / dt))
        ss_link = sim.link_index[SWEET_SPOT_FRAME]
        corners = {side: np.array(sole_spec[side].corners()) for side in SIDES}
        push = spec.push
        push_t0 = None if push is None else (ref.hit_time_s if push.time_s is None else push.time_s)
        stop_at = None
        next_log = spec.progress_every_s
        ball_info = {"launched": False, "touched_at": None, "left_at": None}
        model_every = max(1, int(round(spec.model_period_s / dt)))
        com_prev = None
        inertias = None
        t0 = time.perf_counter()
        for step in range(n_total):
            k = min(max(step - n_settle, 0), n_swing - 1)
            t = (step - n_settle) * dt  # swing time (negative while settling)
            swing = 0 <= step - n_settle
            qj, qdj = sim.joint_state()
            root_pos, root_rot = sim.root_pose()
            roll, pitch, yaw = matrix_to_rpy(root_rot)
            contacts = sim.contacts()
            fz = {side: 0.0 for side in SIDES}
            moment = np.zeros(2)
            total = 0.0
            for c in contacts:
                if c.other == "floor" and c.link in feet.values():
                    side = "left" if c.link == feet["left"] else "right"
                    fz[side] += c.normal_force
                    moment += c.normal_force * c.position[:2]
                    total += c.normal_force
            zmp_m = moment / total if total > 1e-6 else np.full(2, np.nan)
            com = sim.center_of_mass()
            com_v = np.zeros(3) if com_prev is None else (com - com_prev) / dt  # backward difference
            com_prev = com
            sensors = Sensors(zmp_m, fz, com, com_v, np.array([roll, pitch, yaw]))
            offsets = stab.offsets(k, sensors)
            if swing and step - n_settle >= n_swing:  # holding the final pose: no plan velocity
                qd_ref = np.zeros(km.n_joints)
            else:
                qd_ref = ref.qd[k, 6:] if swing else np.zeros(km.n_joints)
            tau_ff = ref.tau_ff[k] if spec.feedforward else np.zeros(km.n_joints)
            if not swing:
                tau_ff = ref.tau_ff[0] if spec.feedforward else tau_ff
            if step % model_every == 0:
                inertias = block_inertias(gains, sim.joint_mass_matrix_inverse(qj))
            tau_des = tracking_torque(tau_ff, ref.q[k, 6:] + offsets, qd_ref, qj, qdj, gains, inertias)
            pending.append(tau_des)
            tau_cmd = pending.popleft()
            applied = sim.apply_torques(tau_cmd)
            if push is not None and swing and push_t0 <= t < push_t0 + push.duration_s:
                com_base = p.getBasePositionAndOrientation(sim.body, physicsClientId=sim.cid)[0]
                p.applyExternalForce(sim.body, -1, list(push.force_n), list(com_base), p.WORLD_FRAME, physicsClientId=sim.cid)
            if launch is not None and not ball_info["launched"] and swing and t >= launch.time_s - 1e-12:
                ball.launch(launch)
                ball_info["launched"] = True
            if not swing:
                tilt = float(np.degrees(np.arccos(np.clip(root_rot[:, 2] @ ref.root_z_axis[0], -1, 1))))
                monitor.check_standing(t, root_z=root_pos[2], root_z_ref=ref.q[0, 2], tilt_deg=tilt, contacts=contacts, sole_links=feet)
            if swing:
                st = p.getLinkState(sim.body, ss_link, computeLinkVelocity=1, computeForwardKinematics=1, physicsClientId=sim.cid)
                ss_rot = quat_to_matrix(st[5])
                sole_xy, sole_yaw, toe, heel = np.zeros((2, 2)), np.zeros(2), np.zeros(2), np.zeros(2)
                slip_m, slip_yaw = {}, {}
                frames = sim.link_frames(list(sole_frames.values()))
                for i, side in enumerate(SIDES):
                    pos, quat = frames[sole_frames[side]]
                    rot = quat_to_matrix(quat)
                    sole_xy[i] = pos[:2]
                    sole_yaw[i] = np.arctan2(rot[1, 0], rot[0, 0])
                    world = np.c_[corners[side], np.zeros(4)] @ rot.T + pos
                    front = corners[side][:, 0] > 0
                    toe[i], heel[i] = world[front, 2].mean(), world[~front, 2].mean()
                    slip_m[side] = float(np.linalg.norm(pos[:2] - ref.soles[side].position[:2]))
                    slip_yaw[side] = float(np.degrees((sole_yaw[i] - ref.soles[side].yaw + np.pi) % (2 * np.pi) - np.pi))
                tilt = float(np.degrees(np.arccos(np.clip(root_rot[:, 2] @ ref.root_z_axis[k], -1, 1))))
                rec.add(t=t, q=np.concatenate([root_pos, [roll, pitch, yaw], qj]), qd=qdj, tau=applied, zmp=zmp_m,
                        zmp_ref=ref.zmp[k], zmp_target=stab.zmp_target, foot_fz=[fz["left"], fz["right"]], sole_xy=sole_xy,
                        sole_yaw=sole_yaw, toe_height=toe, heel_height=heel, com=com, sweet_spot=st[4],
                        sweet_spot_velocity=st[6], normal=ss_rot[:, 2], stab=offsets)
                monitor.check(t, root_z=root_pos[2], root_z_ref=ref.q[k, 2], tilt_deg=tilt, contacts=contacts,
                              sole_links=feet, slip_m=slip_m, slip_yaw_deg=slip_yaw, zmp=zmp_m, tau_desired=tau_cmd, qd=qdj)
                if ball is not None and ball_info["launched"]:
                    touching = ball.touches_racket()
                    if touching and ball_info["touched_at"] is None:
                        ball_info["touched_at"] = t
                    if not touching and ball_info["touched_at"] is not None and ball_info["left_at"] is None:
                        ball_info["left_at"] = t
                        ball_info["exit_velocity"] = ball.state()[1]
                if spec.progress_every_s > 0 and t >= next_log - 1e-9:
                    log.info("validate [%s]: t = %.2f s of %.2f s, root z %.3f m, ZMP (%.3f, %.3f) m, %s", spec.label, t,
                             ref.duration_s + spec.hold_s, root_pos[2], zmp_m[0], zmp_m[1],
                             "ok" if not monitor.failures else f"{monitor.failures[0].cause} at {monitor.failures[0].time_s:.3f} s")
                    next_log += spec.progress_every_s
                if spec.stop_on_failure and monitor.failures and stop_at is None:
                    stop_at = max(t + spec.tail_s, spec.min_end_s if spec.min_end_s is not None else -np.inf)
                if stop_at is not None and t >= stop_at:
                    break
            sim.step()
        wall = time.perf_counter() - t0
        steps_done = step + 1
        arrays = rec.arrays()
        k_h = int(np.argmin(np.abs(arrays["t"] - ref.hit_time_s)))
        reached_hit = arrays["t"][-1] >= ref.hit_time_s - 1e-9
        speed = np.einsum("ij,ij->i", arrays["normal"], arrays["sweet_spot_velocity"])
        arrays["normal_speed"] = speed
        kr = np.minimum(np.round(arrays["t"] / dt).astype(int), n_swing - 1)
        summary = {"reached_hit": bool(reached_hit), "hit_time_s": ref.hit_time_s, "duration_s": ref.duration_s}
        if reached_hit:
            pos_err = float(np.linalg.norm(arrays["sweet_spot"][k_h] - ref.sweet_spot[ref.index(ref.hit_time_s)]))
            speed_ref = float(ref.normal_speed[ref.index(ref.hit_time_s)])
            monitor.check_hit(ref.hit_time_s, pos_err, float(speed[k_h]), speed_ref)
            swing_mask = arrays["t"] <= ref.duration_s
            peak = int(np.argmax(np.where(swing_mask, speed, -np.inf)))
            summary.update({
                "speed_at_hit_m_s": float(speed[k_h]), "speed_at_hit_plan_m_s": speed_ref,
                "speed_error_at_hit": float(speed[k_h] / speed_ref - 1), "peak_speed_m_s": float(speed[peak]),
                "peak_time_s": float(arrays["t"][peak]), "peak_speed_plan_m_s": float(np.max(ref.normal_speed)),
                "peak_time_plan_s": float(ref.t[int(np.argmax(ref.normal_speed))]), "racket_error_at_hit_m": pos_err,
            })
        ratio = np.abs(arrays["tau"]) / sim.effort
        zmp_err = np.linalg.norm(arrays["zmp"] - arrays["zmp_ref"], axis=1)
        zmp_err = zmp_err[np.isfinite(zmp_err)] if np.any(np.isfinite(zmp_err)) else np.array([np.nan])  # NaN: no contact
        post = (arrays["t"] >= ref.hit_time_s) & (arrays["t"] <= ref.hit_time_s + POST_HIT_S)
        if np.any(post) and arrays["t"][-1] >= ref.hit_time_s + POST_HIT_S - 1e-9:
            valid = post & np.all(np.isfinite(arrays["zmp"]), axis=1)
            poly = monitor.poly
            k_h0 = int(np.flatnonzero(post)[0])
            summary["after_hit"] = {
                "window_s": [ref.hit_time_s, ref.hit_time_s + POST_HIT_S],
                "zmp_error_max_m": float(np.max(np.linalg.norm(arrays["zmp"][valid] - arrays["zmp_ref"][valid], axis=1))) if np.any(valid) else None,
                "min_zmp_margin_m": float(min(poly.margin(z) for z in arrays["zmp"][valid])) if np.any(valid) else None,
                "slip_m": {side: float(np.max(np.linalg.norm(arrays["sole_xy"][post, i] - arrays["sole_xy"][k_h0, i], axis=1)))
                           for i, side in enumerate(SIDES)},
                "root_tilt_change_deg": float(np.degrees(np.max(np.abs(arrays["q"][post, 3:5] - arrays["q"][k_h0, 3:5])))),
            }
        summary.update({
            "simulated_s": float(arrays["t"][-1]), "min_zmp_margin_m": float(monitor.min_zmp_margin),
            "min_zmp_margin_time_s": monitor.min_zmp_margin_time,
            "zmp_error_rms_m": float(np.sqrt(np.mean(zmp_err**2))), "zmp_error_max_m": float(np.max(zmp_err)),
            "max_slip_m": {side: float(np.max(np.linalg.norm(arrays["sole_xy"][:, i] - ref.soles[side].position[:2], axis=1)))
                           for i, side in enumerate(SIDES)},
            "max_slip_yaw_deg": {side: float(np.max(np.abs(np.degrees((arrays["sole_yaw"][:, i] - ref.soles[side].yaw + np.pi) % (2 * np.pi) - np.pi))))
                                 for i, side in enumerate(SIDES)},
            "lift_off": {side: {part: lift_intervals(arrays["t"], arrays[f"{part}_height"][:, i], spec.limits.lift_threshold_m)
                                for part in ("toe", "heel")} for i, side in enumerate(SIDES)},
            "max_torque_ratio": {name: float(ratio[:, j].max()) for j, name in enumerate(km.joint_names)},
            "saturated_steps": {name: int(sim.clipped_steps[j]) for j, name in enumerate(km.joint_names) if sim.clipped_steps[j]},
            "saturated_fraction": float(np.mean(np.any(ratio >= 1 - 1e-12, axis=1))),
            "joint_error_max_rad": float(np.max(np.abs(arrays["q"][:, 6:] - ref.q[kr, 6:]))),
            "zmp_target_projected_steps": int(stab.projected_steps), "steps": steps_done,
        })
        ball_out = None
        if ball is not None:
            ball_out = {"spec": vars(spec.ball) if hasattr(spec.ball, "__dict__") else dict(spec.ball.__dict__),
                        "launch_time_s": launch.time_s, "launch_position_m": launch.position.tolist(),
                        "launch_velocity_m_s": launch.velocity.tolist(), "planned_hit_position_m": launch.hit_position.tolist(),
                        "incoming_velocity_m_s": launch.hit_velocity.tolist(), "touched_at_s": ball_info["touched_at"],
                        "left_at_s": ball_info["left_at"], "hit": ball_info["touched_at"] is not None}
            if "exit_velocity" in ball_info:
                v = ball_info["exit_velocity"]
                ball_out.update({"exit_velocity_m_s": v.tolist(), "exit_speed_m_s": float(np.linalg.norm(v)),
                                 "exit_direction": (v / np.linalg.norm(v)).tolist(),
                                 "exit_elevation_deg": float(np.degrees(np.arcsin(v[2] / np.linalg.norm(v)))),
                                 "exit_azimuth_deg": float(np.degrees(np.arctan2(v[1], v[0])))})
        return RunResult(
            spec=spec, verdict=monitor.verdict(), failures=[vars(f) for f in monitor.failures], arrays=arrays, summary=summary,
            self_contacts=monitor.self_contacts, non_sole_contacts=monitor.non_sole_contacts,
            excluded_pairs=[list(x) for x in excluded], kept_pairs=kept, ball=ball_out, wall_time_s=wall,
            realtime_factor=(steps_done * dt) / wall if wall > 0 else float("inf"),
        )
