"""The optional tennis ball (paper Fig. 12): a 57 g, r = 33 mm sphere on a path that meets the sweet spot at t_h.

The ball flies ballistically (gravity on) and arrives at t_h against the planned face
normal n with speed v: its centre is then at the planned sweet spot plus
(r + half the frame thickness) n, so the planned racket would hit it at the sweet
spot. Launched ``lead_time_s`` before t_h from

    p0 = p_hit - v_hit T + g T^2 / 2,   v0 = v_hit - g T,   v_hit = -v n(t_h),  T = lead_time_s

(g the gravity vector). Restitution: PyBullet multiplies the bodies' coefficients;
the ball gets ``restitution`` (0.75: an ITF ball dropped from 254 cm rebounds about
140 cm, sqrt(140/254) = 0.74) and the racket 1.0, so the racket-ball contact uses the
ball's value. Continuous collision detection is on for the ball (it moves up to 25 mm
per 1 ms step relative to the racket).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from swingopt.stages.validate.reference import Reference
from swingopt.stages.validate.settings import BallAim, BallSpec
from swingopt.stages.validate.simulation import GRAVITY, Simulation

PARK = (50.0, 50.0, 0.5)
"""Where the ball waits before its launch, far from the robot [m]."""


@dataclass(frozen=True)
class BallLaunch:
    """Launch time [s] (swing time), position (3,) [m] and velocity (3,) [m/s], and the planned hit point."""

    time_s: float
    position: np.ndarray
    velocity: np.ndarray
    hit_position: np.ndarray
    hit_velocity: np.ndarray


def plan_launch(spec: BallSpec, hit_time_s: float, sweet_spot: np.ndarray, normal: np.ndarray) -> BallLaunch:
    """The ball's launch state so that it meets the planned sweet spot at t_h (see the module docstring)."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    g = np.array([0.0, 0.0, -GRAVITY])
    t = spec.lead_time_s
    p_hit = np.asarray(sweet_spot, float) + (spec.radius_m + spec.face_half_thickness_m) * n
    v_hit = -spec.speed_m_s * n
    return BallLaunch(hit_time_s - t, p_hit - v_hit * t + 0.5 * g * t * t, v_hit - g * t, p_hit, v_hit)


def aim(spec: BallSpec, ref: Reference, at: BallAim | None) -> BallLaunch:
    """The launch that meets ``at`` at t_h, or (None) the sweet spot and face normal of the plan ``ref`` at its t_h
    (the live plan as it is at the launch)."""
    if at is not None:
        return plan_launch(spec, ref.hit_time_s, np.asarray(at.sweet_spot_m, float), np.asarray(at.normal, float))
    k_h = ref.index(ref.hit_time_s)
    return plan_launch(spec, ref.hit_time_s, ref.sweet_spot[k_h], ref.normal[k_h])


class Ball:
    """The ball body in a :class:`Simulation` (parked until :meth:`launch`)."""

    def __init__(self, sim: Simulation, spec: BallSpec) -> None:
        c = sim.cid
        self.sim, self.spec = sim, spec
        shape = p.createCollisionShape(p.GEOM_SPHERE, radius=spec.radius_m, physicsClientId=c)
        self.body = p.createMultiBody(spec.mass_kg, shape, basePosition=PARK, physicsClientId=c)
        p.changeDynamics(self.body, -1, restitution=spec.restitution, lateralFriction=0.5, linearDamping=0.0,
                         angularDamping=0.0, ccdSweptSphereRadius=0.9 * spec.radius_m, physicsClientId=c)
        p.changeDynamics(sim.body, sim.link_index["RACKET"], restitution=1.0, physicsClientId=c)
        sim.other_names = {**getattr(sim, "other_names", {}), self.body: "ball"}

    def launch(self, launch: BallLaunch) -> None:
        c = self.sim.cid
        p.resetBasePositionAndOrientation(self.body, launch.position.tolist(), [0, 0, 0, 1], physicsClientId=c)
        p.resetBaseVelocity(self.body, launch.velocity.tolist(), [0, 0, 0], physicsClientId=c)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Position (3,) [m] and velocity (3,) [m/s]."""
        pos, _ = p.getBasePositionAndOrientation(self.body, physicsClientId=self.sim.cid)
        vel, _ = p.getBaseVelocity(self.body, physicsClientId=self.sim.cid)
        return np.asarray(pos), np.asarray(vel)

    def touches_racket(self) -> bool:
        return bool(p.getContactPoints(bodyA=self.body, bodyB=self.sim.body, linkIndexB=self.sim.link_index["RACKET"],
                                       physicsClientId=self.sim.cid))
