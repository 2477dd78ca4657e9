"""One control step of a run: sense -> (hook) -> stabilise -> track -> actuate -> measure and judge.

:class:`ControlLoop` holds the state that lives from step to step (the stabiliser, the failure
monitor, the recorder, the actuation-delay queue, the PD's group inertias, the ball's state) and
runs one step per :meth:`ControlLoop.step`. The plan is read from the run's
:class:`~swingopt.stages.validate.live.LiveReference` at every step, after the hook (if any) had its
chance to splice it, so the joint targets and velocities, the feed-forward torques, the
stabiliser's planned ZMP/COM and the ball's aim all follow a modified plan.
"""

from __future__ import annotations

import logging
from collections import deque
from dataclasses import dataclass

import numpy as np
import pybullet as p

from swingopt.robots.loader import SwingModel
from swingopt.robots.rotations import matrix_to_rpy, quat_to_matrix
from swingopt.stages.validate.ball import BallLaunch, aim
from swingopt.stages.validate.controller_model import ControllerModel
from swingopt.stages.validate.live import LiveReference, Measured, ReferenceHook
from swingopt.stages.validate.measure import Monitor, Recorder
from swingopt.stages.validate.reference import SIDES
from swingopt.stages.validate.settings import RunSpec
from swingopt.stages.validate.stabiliser import Sensors, Stabiliser
from swingopt.stages.validate.tracking import block_inertias, joint_gains, tracking_torque
from swingopt.stages.validate.world import World

log = logging.getLogger("swingopt")


@dataclass
class BallState:
    """The ball of a run as it goes: its launch (None until launched) and the racket contact."""

    launch: BallLaunch | None = None
    touched_at: float | None = None
    left_at: float | None = None
    exit_velocity: np.ndarray | None = None


class ControlLoop:
    """The step-to-step state of one run and its control step.

    Args:
        sm: the swing model.
        world: the run's world (:func:`~swingopt.stages.validate.world.open_world`).
        live: the run's reference.
        spec: the run's settings.
        hook: called at the start of every step with the measured state (may splice ``live``), or None.
    """

    def __init__(self, sm: SwingModel, world: World, live: LiveReference, spec: RunSpec, hook: ReferenceHook | None) -> None:
        km, ref, dt = sm.kinematics, live.reference, spec.sim.time_step_s
        self.sm, self.world, self.live, self.ref, self.spec, self.hook, self.dt = sm, world, live, ref, spec, hook, dt
        self.gains = joint_gains(km.joint_names, sm.desc.groups, spec.gains)
        self.stab = Stabiliser(spec.stabiliser, ref, world.polygon.hull, km.n_joints, dt)
        self.monitor = Monitor(spec.limits, world.polygon.hull, world.sim.effort, km.limits.velocity, list(km.joint_names), dt)
        self.rec = Recorder()
        # the commands sent before the run starts are the standing command (the initial pose's feed-forward torques, the PD
        # at zero error), as for a robot already standing under control. Zeros let it sag for the first delay_s: with them
        # the 5 ms run of the paper_cwc swing slipped at 2.93 s; with the standing command it succeeds.
        hold = ref.tau_ff[0] if spec.feedforward else np.zeros(km.n_joints)
        self.pending: deque = deque([hold.copy() for _ in range(int(round(spec.delay_s / dt)))])
        self.n_settle = int(round(spec.settle_s / dt))
        self.n_swing = len(ref.t)
        self.n_total = self.n_settle + self.n_swing + int(round(spec.hold_s / dt))
        self.model_every = max(1, int(round(spec.model_period_s / dt)))
        self.zeros = np.zeros(km.n_joints)
        self.push_t0 = None if spec.push is None else (ref.hit_time_s if spec.push.time_s is None else spec.push.time_s)
        self.ball = BallState()
        self.com_prev: np.ndarray | None = None
        self.inertias: list[np.ndarray] = []
        self.stop_at: float | None = None
        self.next_log = spec.progress_every_s
        # last: the one resource of the loop (a PyBullet client), closed by close(): the controller's own model where
        # the run's physics differ from it (its PD's mass matrix) or it predicts the state under the delay
        self.predicts = bool(self.pending) and spec.delay_compensation == "model"
        masses = spec.sim.mass_scale != spec.model.mass_scale
        self.model = ControllerModel.open(sm, ref, spec) if self.predicts or masses else None

    def close(self) -> None:
        """Disconnect the controller model's world (if any; the run's own world is the caller's)."""
        if self.model is not None:
            self.model.close()
            self.model = None

    def __enter__(self) -> ControlLoop:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ the step
    def step(self, step: int) -> bool:
        """Run control step ``step``; True when the run should end here (before this step's physics step)."""
        m = self.sense(step)
        if self.hook is not None:
            self.live.open_from, self.live.step = m.k, step
            self.hook(m, self.live)
        offsets, tau_des = self.control(m)
        tau_cmd, applied = self.actuate(m, tau_des)
        if not m.swing:
            self.judge_standing(m)
            return False
        return self.judge_swing(m, tau_cmd, applied, offsets)

    def sense(self, step: int) -> Measured:
        """Joint and root state, contacts, the measured ZMP (centre of pressure of the sole contacts) and COM."""
        sim, feet, dt = self.world.sim, self.world.feet, self.dt
        qj, qdj = sim.joint_state()
        root_pos, root_rot = sim.root_pose()
        rpy = np.array(matrix_to_rpy(root_rot))
        contacts = sim.contacts()
        fz = {side: 0.0 for side in SIDES}
        moment = np.zeros(2)
        total = 0.0
        for c in contacts:
            if c.other == "floor" and c.link in feet.values():
                fz["left" if c.link == feet["left"] else "right"] += c.normal_force
                moment += c.normal_force * c.position[:2]
                total += c.normal_force
        zmp_m = moment / total if total > 1e-6 else np.full(2, np.nan)
        com = sim.center_of_mass()
        com_v = np.zeros(3) if self.com_prev is None else (com - self.com_prev) / dt  # backward difference
        self.com_prev = com
        i = step - self.n_settle
        return Measured(step=step, k=min(max(i, 0), self.n_swing - 1), t=i * dt, swing=i >= 0, q_joints=qj, qd_joints=qdj,
                        root_position=root_pos, root_rotation=root_rot, contacts=contacts,
                        sensors=Sensors(zmp_m, fz, com, com_v, rpy))

    def control(self, m: Measured) -> tuple[np.ndarray, np.ndarray]:
        """Stabilise (leg-reference offsets) and track (feed-forward + PD): the offsets and the desired torques.

        Under an actuation delay of d steps with ``delay_compensation``, the torques are those for the step they act at:
        the plan's reference and feed-forward at step + d, and the feedback on the state predicted for that step:

        * ``model``: every joint's position and velocity from the nominal model stepped through the d pending
          commands (:class:`~swingopt.stages.validate.controller_model.ControllerModel`);
        * ``first_order``: the mass-matrix groups' (arms, head) positions q + q' d dt, the rest as measured (the
          legs' and ankles' velocities under contact are too noisy to extrapolate: with every joint predicted, the 5 ms
          run of the robust_bernstein swing at 15.36 m/s overspeeds RLEG_JOINT5 after the swing; with the plan ahead
          only, LARM_JOINT3 at 1.04 s, as without compensation; with the arms and head predicted it succeeds; under
          10 ms every plan tried fails standing).

        The stabiliser keeps the measured time and sensors. The mass-matrix groups' inertias are the controller
        model's (the plant's where the two are the same physics) at the measured posture."""
        ref, k = self.ref, m.k
        offsets = self.stab.offsets(k, m.sensors)
        i, q, qd = m.step - self.n_settle, m.q_joints, m.qd_joints
        ahead = len(self.pending) if self.spec.delay_compensation != "none" else 0
        if ahead:
            k = min(max(i + ahead, 0), self.n_swing - 1)
            if self.predicts and self.model is not None:
                q, qd = self.model.predict(self.world.sim, self.pending)
            else:
                q = q.copy()
                for idx, _, _ in self.gains.blocks:
                    q[idx] += m.qd_joints[idx] * (ahead * self.dt)
        moving = 0 <= i + ahead < self.n_swing  # the plan's velocity from its start to its end (zero standing and holding)
        qd_ref = ref.qd[k, 6:] if moving else self.zeros
        tau_ff = ref.tau_ff[k] if self.spec.feedforward else self.zeros
        if m.step % self.model_every == 0:
            model = self.model.sim if self.model is not None else self.world.sim
            self.inertias = block_inertias(self.gains, model.joint_mass_matrix_inverse(m.q_joints))
        return offsets, tracking_torque(tau_ff, ref.q[k, 6:] + offsets, qd_ref, q, qd, self.gains, self.inertias)

    def actuate(self, m: Measured, tau_des: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The torques computed ``delay_s`` ago to the motors (clipped at the peaks), the push and the ball's launch."""
        sim, spec = self.world.sim, self.spec
        self.pending.append(tau_des)
        tau_cmd = self.pending.popleft()
        applied = sim.apply_torques(tau_cmd)
        push = spec.push
        if push is not None and m.swing and self.push_t0 <= m.t < self.push_t0 + push.duration_s:
            com_base = p.getBasePositionAndOrientation(sim.body, physicsClientId=sim.cid)[0]
            p.applyExternalForce(sim.body, -1, list(push.force_n), list(com_base), p.WORLD_FRAME, physicsClientId=sim.cid)
        ball = self.world.ball
        if ball is not None and self.ball.launch is None and m.swing and m.t >= self.ref.hit_time_s - ball.spec.lead_time_s - 1e-12:
            self.ball.launch = aim(ball.spec, self.ref, spec.ball_aim)  # ball_aim None: the plan's sweet spot as it is now
            ball.launch(self.ball.launch)
        return tau_cmd, applied

    # ------------------------------------------------------------------ measure and judge
    def judge_standing(self, m: Measured) -> None:
        """Fall and floor-contact checks while standing in the initial pose."""
        ref = self.ref
        tilt = float(np.degrees(np.arccos(np.clip(m.root_rotation[:, 2] @ ref.root_z_axis[0], -1, 1))))
        self.monitor.check_standing(m.t, root_z=m.root_position[2], root_z_ref=ref.q[0, 2], tilt_deg=tilt, contacts=m.contacts,
                                    sole_links=self.world.feet)

    def judge_swing(self, m: Measured, tau_cmd: np.ndarray, applied: np.ndarray, offsets: np.ndarray) -> bool:
        """Record the step, run every check, follow the ball; True when the run should end here."""
        ref, k, t, s, w = self.ref, m.k, m.t, m.sensors, self.world
        sim = w.sim
        st = p.getLinkState(sim.body, w.sweet_spot_link, computeLinkVelocity=1, computeForwardKinematics=1, physicsClientId=sim.cid)
        soles = self.sole_state()
        tilt = float(np.degrees(np.arccos(np.clip(m.root_rotation[:, 2] @ ref.root_z_axis[k], -1, 1))))
        self.rec.add(t=t, q=np.concatenate([m.root_position, s.root_rpy, m.q_joints]), qd=m.qd_joints, tau=applied, zmp=s.zmp,
                     zmp_ref=ref.zmp[k], zmp_target=self.stab.zmp_target, foot_fz=[s.foot_fz["left"], s.foot_fz["right"]],
                     sole_xy=soles["xy"], sole_yaw=soles["yaw"], toe_height=soles["toe"], heel_height=soles["heel"], com=s.com,
                     sweet_spot=st[4], sweet_spot_velocity=st[6], normal=quat_to_matrix(st[5])[:, 2], stab=offsets)
        self.follow_ball(t)
        self.monitor.check(t, root_z=m.root_position[2], root_z_ref=ref.q[k, 2], tilt_deg=tilt, contacts=m.contacts,
                           sole_links=w.feet, slip_m=soles["slip_m"], slip_yaw_deg=soles["slip_yaw_deg"], zmp=s.zmp,
                           tau_desired=tau_cmd, qd=m.qd_joints)
        self.progress(m)
        spec, failures = self.spec, self.monitor.failures
        if spec.stop_on_failure and failures and self.stop_at is None:
            self.stop_at = max(t + spec.tail_s, spec.min_end_s if spec.min_end_s is not None else -np.inf)
        return self.stop_at is not None and t >= self.stop_at

    def sole_state(self) -> dict:
        """Each sole's position and yaw, toe and heel heights, and its slip from the plan's sole pose."""
        w, soles = self.world, self.ref.soles
        out: dict = {"xy": np.zeros((2, 2)), "yaw": np.zeros(2), "toe": np.zeros(2), "heel": np.zeros(2), "slip_m": {},
                     "slip_yaw_deg": {}}
        frames = w.sim.link_frames(list(w.sole_frames.values()))
        for i, side in enumerate(SIDES):
            pos, quat = frames[w.sole_frames[side]]
            rot = quat_to_matrix(quat)
            out["xy"][i] = pos[:2]
            out["yaw"][i] = np.arctan2(rot[1, 0], rot[0, 0])
            corners = w.corners[side]
            world = np.c_[corners, np.zeros(4)] @ rot.T + pos
            front = corners[:, 0] > 0
            out["toe"][i], out["heel"][i] = world[front, 2].mean(), world[~front, 2].mean()
            out["slip_m"][side] = float(np.linalg.norm(pos[:2] - soles[side].position[:2]))
            out["slip_yaw_deg"][side] = float(np.degrees((out["yaw"][i] - soles[side].yaw + np.pi) % (2 * np.pi) - np.pi))
        return out

    def follow_ball(self, t: float) -> None:
        """The ball's first contact with the racket (the monitor's impact window opens) and its leaving."""
        ball, b = self.world.ball, self.ball
        if ball is None or b.launch is None:
            return
        touching = ball.touches_racket()
        if touching and b.touched_at is None:
            b.touched_at = t
            self.monitor.ball_contact(t)
        if not touching and b.touched_at is not None and b.left_at is None:
            b.left_at = t
            b.exit_velocity = ball.state()[1]

    def progress(self, m: Measured) -> None:
        """A progress line every ``progress_every_s`` of swing time."""
        spec, failures = self.spec, self.monitor.failures
        if spec.progress_every_s > 0 and m.t >= self.next_log - 1e-9:
            zmp = m.sensors.zmp
            log.info("validate [%s]: t = %.2f s of %.2f s, root z %.3f m, ZMP (%.3f, %.3f) m, %s", spec.label, m.t,
                     self.ref.duration_s + spec.hold_s, m.root_position[2], zmp[0], zmp[1],
                     "ok" if not failures else f"{failures[0].cause} at {failures[0].time_s:.3f} s")
            self.next_log += spec.progress_every_s
