"""PyBullet set-up of one validation run: a fresh DIRECT client, the floor, the robot, filters and motors.

Every :class:`Simulation` owns its own ``p.DIRECT`` client (headless; no module-level
state, so joblib workers that reuse a process share nothing) and is closed with
:meth:`Simulation.close` (or as a context manager). The set-up follows the measured
PyBullet pitfalls of this project:

* ``resetSimulation`` + ``loadURDF`` on a fresh client, ``deterministicOverlappingPairs=1``
  (identical runs give identical logs);
* a 1 kHz fixed step, gravity -9.80665 m/s^2 along z;
* the floor is a static plane with lateral friction mu (``validate.friction_mu``);
* the assembled JAXON URDF (robot + racket) with inertias from the file and
  self-collision on, then *every* link pair disabled with ``setCollisionFilterPair``
  except the chosen non-adjacent pairs (the ``URDF_USE_SELF_COLLISION_EXCLUDE_PARENT``
  flag is not used);
* link and joint damping set to 0 (PyBullet's default link damping is 0.04);
* the default velocity motors disabled (``VELOCITY_CONTROL`` with force 0) before
  any ``TORQUE_CONTROL`` command; commanded torques are clipped at the joint's
  peak torque (URDF ``effort``, the figures' peak torques) by :meth:`Simulation.apply_torques`,
  which counts the clipped joints.

Root convention: the model's ``q`` starts with the root link frame (BODY) position and
roll-pitch-yaw (R = Rz Ry Rx); PyBullet's base is the root's *inertial* frame, so
:meth:`Simulation.reset` and :meth:`Simulation.root_pose` convert between the two.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass

import numpy as np
import pybullet as p
from scipy.spatial.transform import Rotation

from swingopt.robots.rotations import matrix_to_rpy
from swingopt.stages.validate.settings import SimSettings

GRAVITY = 9.80665
"""Standard gravity [m/s^2]."""

_MOVABLE = (p.JOINT_REVOLUTE, p.JOINT_PRISMATIC)


@dataclass(frozen=True)
class ContactPoint:
    """One contact point of the robot.

    Attributes:
        link: robot link name.
        other: ``"floor"``, ``"ball"`` or another robot link name (self-collision).
        position: (3,) contact position on the other body, world [m].
        normal_force: normal force [N] (>= 0).
    """

    link: str
    other: str
    position: np.ndarray
    normal_force: float


@dataclass
class Simulation:
    """One PyBullet world with the floor and the robot.

    Args:
        urdf: assembled URDF text (robot + racket; the model artefact's ``robot.urdf``).
        joint_names: the model's 33 joint names, in ``q[6:]`` order.
        root_link: name of the root link (PyBullet's base).
        sole_links: ``{"left": foot link, "right": foot link}``, the links whose floor contacts are sole contacts.
        collision_pairs: self-collision pairs (link names) to keep enabled; every other pair is filtered.
        settings: physics settings.
    """

    urdf: str
    joint_names: list[str]
    root_link: str
    sole_links: dict[str, str]
    collision_pairs: list[tuple[str, str]]
    settings: SimSettings

    def __post_init__(self) -> None:
        s = self.settings
        self.cid = p.connect(p.DIRECT)
        c = self.cid
        p.resetSimulation(physicsClientId=c)
        p.setPhysicsEngineParameter(fixedTimeStep=s.time_step_s, numSolverIterations=s.solver_iterations,
                                    deterministicOverlappingPairs=1, physicsClientId=c)
        p.setGravity(0, 0, -GRAVITY, physicsClientId=c)
        plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=c)
        self.floor = p.createMultiBody(0, plane, physicsClientId=c)
        p.changeDynamics(self.floor, -1, lateralFriction=s.friction_mu, restitution=0.0, physicsClientId=c)
        fd, path = tempfile.mkstemp(suffix=".urdf", prefix="swingopt_validate_")
        try:
            with os.fdopen(fd, "w") as f:
                f.write(self.urdf)
            self.body = p.loadURDF(path, flags=p.URDF_USE_INERTIA_FROM_FILE | p.URDF_USE_SELF_COLLISION, physicsClientId=c)
        finally:
            os.unlink(path)
        n = p.getNumJoints(self.body, physicsClientId=c)
        self.link_index: dict[str, int] = {self.root_link: -1}
        self.link_name: dict[int, str] = {-1: self.root_link}
        self.parent: dict[int, int] = {}
        joint_index: dict[str, int] = {}
        for j in range(n):
            info = p.getJointInfo(self.body, j, physicsClientId=c)
            self.link_index[info[12].decode()] = j
            self.link_name[j] = info[12].decode()
            self.parent[j] = info[16]
            if info[2] in _MOVABLE:
                joint_index[info[1].decode()] = j
        missing = [name for name in self.joint_names if name not in joint_index]
        if missing:
            raise ValueError(f"joints {missing} of the model are not movable joints of the URDF")
        self.joints = [joint_index[name] for name in self.joint_names]
        self.effort = np.array([p.getJointInfo(self.body, j, physicsClientId=c)[10] for j in self.joints])
        for j in range(-1, n):
            p.changeDynamics(self.body, j, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0,
                             lateralFriction=1.0, restitution=0.0, physicsClientId=c)
            if s.mass_scale != 1.0:
                d = p.getDynamicsInfo(self.body, j, physicsClientId=c)
                if d[0] > 0:
                    p.changeDynamics(self.body, j, mass=d[0] * s.mass_scale,
                                     localInertiaDiagonal=[v * s.mass_scale for v in d[2]], physicsClientId=c)
        dyn = p.getDynamicsInfo(self.body, -1, physicsClientId=c)
        self.base_com_local = np.array(dyn[3])
        self.base_inertial_rot = Rotation.from_quat(dyn[4])
        self._inertial_matrix_t = self.base_inertial_rot.as_matrix().T
        self.kept_pairs = self._filter_pairs()
        self.disable_velocity_motors()
        self.clipped_steps = np.zeros(len(self.joints), dtype=np.int64)
        self.steps = 0

    # ------------------------------------------------------------------ set-up
    def _filter_pairs(self) -> list[tuple[str, str]]:
        """Disable every self-collision pair except ``collision_pairs`` (non-adjacent ones only)."""
        c = self.cid
        keep = set()
        for a, b in self.collision_pairs:
            ia, ib = self.link_index[a], self.link_index[b]
            if self.parent.get(ia) == ib or self.parent.get(ib) == ia or ia == ib:
                raise ValueError(f"collision pair {a} / {b} is adjacent (parent and child): it always touches")
            keep.add((min(ia, ib), max(ia, ib)))
        shaped = [j for j in range(-1, p.getNumJoints(self.body, physicsClientId=c))
                  if p.getCollisionShapeData(self.body, j, physicsClientId=c)]
        for x, ia in enumerate(shaped):
            for ib in shaped[x + 1:]:
                if (min(ia, ib), max(ia, ib)) not in keep:
                    p.setCollisionFilterPair(self.body, self.body, ia, ib, 0, physicsClientId=c)
        return sorted((self.link_name[a], self.link_name[b]) for a, b in keep)

    def disable_velocity_motors(self) -> None:
        """Switch off PyBullet's default velocity motors (force 0), required before torque control."""
        p.setJointMotorControlArray(self.body, self.joints, p.VELOCITY_CONTROL, forces=[0.0] * len(self.joints),
                                    physicsClientId=self.cid)

    def joint_mass_matrix(self, qj: np.ndarray) -> np.ndarray:
        """Joint block (n_joints, n_joints) of the floating-base mass matrix at joint positions ``qj`` [kg m^2], model order.

        (``calculateMassMatrix`` orders the movable joints by PyBullet index; its first six
        rows belong to the base. About 35 us here.)
        """
        if not hasattr(self, "_bullet_order"):
            n = p.getNumJoints(self.body, physicsClientId=self.cid)
            order = [j for j in range(n) if p.getJointInfo(self.body, j, physicsClientId=self.cid)[2] in _MOVABLE]
            self._bullet_order = np.argsort(np.argsort(self.joints))  # model joint k -> position in PyBullet order
            self._to_bullet = np.argsort(self._bullet_order)
            assert [self.joints[i] for i in self._to_bullet] == order
        m = np.asarray(p.calculateMassMatrix(self.body, np.asarray(qj)[self._to_bullet].tolist(), physicsClientId=self.cid))
        idx = 6 + self._bullet_order
        return m[np.ix_(idx, idx)]

    def joint_mass_matrix_inverse(self, qj: np.ndarray) -> np.ndarray:
        """Joint block (n_joints, n_joints) of the *inverse* floating-base mass matrix at ``qj`` [1/(kg m^2)], model order.

        ``inv(block)`` of a group is the group's inertia with every other joint and the base free.
        """
        if not hasattr(self, "_bullet_order"):
            self.joint_mass_matrix(qj)
        m = np.asarray(p.calculateMassMatrix(self.body, np.asarray(qj)[self._to_bullet].tolist(), physicsClientId=self.cid))
        idx = 6 + self._bullet_order
        return np.linalg.inv(m)[np.ix_(idx, idx)]

    def close(self) -> None:
        """Disconnect the client."""
        if getattr(self, "cid", None) is not None:
            p.disconnect(physicsClientId=self.cid)
            self.cid = None

    def __enter__(self) -> Simulation:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ state
    def reset(self, q: np.ndarray) -> None:
        """Put the robot at rest in configuration ``q`` (39: root xyz, rpy, joints)."""
        rot = Rotation.from_euler("ZYX", [q[5], q[4], q[3]])
        base_pos = q[:3] + rot.apply(self.base_com_local)
        base_orn = (rot * self.base_inertial_rot).as_quat()
        p.resetBasePositionAndOrientation(self.body, base_pos.tolist(), base_orn.tolist(), physicsClientId=self.cid)
        p.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0], physicsClientId=self.cid)
        for j, v in zip(self.joints, q[6:]):
            p.resetJointState(self.body, j, float(v), 0.0, physicsClientId=self.cid)

    def state(self) -> tuple[tuple, tuple, tuple, tuple, np.ndarray, np.ndarray]:
        """The whole dynamic state, as PyBullet holds it: base COM position (3,) [m], orientation (xyzw), linear and
        angular velocity (3,) [m/s, rad/s], world; joint positions and velocities (n_joints,) [rad, rad/s]."""
        c = self.cid
        pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=c)
        v, w = p.getBaseVelocity(self.body, physicsClientId=c)
        qj, qdj = self.joint_state()
        return pos, orn, v, w, qj, qdj

    def set_state(self, state: tuple[tuple, tuple, tuple, tuple, np.ndarray, np.ndarray]) -> None:
        """Put the robot in ``state`` (:meth:`state`, of this world or of another holding the same URDF)."""
        c = self.cid
        pos, orn, v, w, qj, qdj = state
        p.resetBasePositionAndOrientation(self.body, pos, orn, physicsClientId=c)
        p.resetBaseVelocity(self.body, v, w, physicsClientId=c)
        for j, x, xd in zip(self.joints, qj, qdj):
            p.resetJointState(self.body, j, float(x), float(xd), physicsClientId=c)

    def root_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Root link frame position (3,) [m] and rotation matrix (3, 3), world."""
        pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=self.cid)
        rot = np.asarray(p.getMatrixFromQuaternion(orn)).reshape(3, 3) @ self._inertial_matrix_t
        return np.asarray(pos) - rot @ self.base_com_local, rot

    def root_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """Root COM linear velocity (3,) [m/s] and angular velocity (3,) [rad/s], world."""
        v, w = p.getBaseVelocity(self.body, physicsClientId=self.cid)
        return np.asarray(v), np.asarray(w)

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint positions and velocities (n_joints,) in model order [rad, rad/s]."""
        st = p.getJointStates(self.body, self.joints, physicsClientId=self.cid)
        return np.array([s[0] for s in st]), np.array([s[1] for s in st])

    def q(self) -> np.ndarray:
        """Measured configuration (39) in the model's root convention."""
        pos, rot = self.root_pose()
        qj, _ = self.joint_state()
        return np.concatenate([pos, matrix_to_rpy(rot), qj])

    def link_frames(self, links: list[str]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """World position (3,) and quaternion xyzw (4,) of the URDF frame of each link."""
        out = {}
        for name in links:
            j = self.link_index[name]
            if j == -1:
                pos, rot = self.root_pose()
                out[name] = (pos, Rotation.from_matrix(rot).as_quat())
            else:
                st = p.getLinkState(self.body, j, computeForwardKinematics=1, physicsClientId=self.cid)
                out[name] = (np.asarray(st[4]), np.asarray(st[5]))
        return out

    def link_velocity(self, link: str) -> np.ndarray:
        """Linear velocity (3,) [m/s] of a link frame's origin, world."""
        st = p.getLinkState(self.body, self.link_index[link], computeLinkVelocity=1, computeForwardKinematics=1,
                            physicsClientId=self.cid)
        return np.asarray(st[6])

    def center_of_mass(self) -> np.ndarray:
        """Whole-body COM (3,) [m], world (link COM positions from ``getLinkStates``, no velocities: cheaper)."""
        c = self.cid
        if not hasattr(self, "_massive"):
            n = p.getNumJoints(self.body, physicsClientId=c)
            masses = {j: p.getDynamicsInfo(self.body, j, physicsClientId=c)[0] for j in [-1] + list(range(n))}
            self._massive = [j for j in range(n) if masses[j] > 0]
            self._masses = np.array([masses[-1]] + [masses[j] for j in self._massive])
        states = p.getLinkStates(self.body, self._massive, physicsClientId=c)
        pos = [p.getBasePositionAndOrientation(self.body, physicsClientId=c)[0]] + [st[0] for st in states]
        return self._masses @ np.asarray(pos) / self._masses.sum()

    def total_mass(self) -> float:
        """Total mass of the robot [kg] (after ``mass_scale``)."""
        return float(sum(p.getDynamicsInfo(self.body, j, physicsClientId=self.cid)[0]
                         for j in range(-1, p.getNumJoints(self.body, physicsClientId=self.cid))))

    # ------------------------------------------------------------------ actuation and stepping
    def apply_torques(self, tau: np.ndarray) -> np.ndarray:
        """Command joint torques for the next step, clipped at the peak torques.

        Args:
            tau: (n_joints,) desired torques [N m], model order.

        Returns:
            (n_joints,) the torques applied [N m]; the joints that were clipped are
            counted in :attr:`clipped_steps`.
        """
        applied = np.clip(tau, -self.effort, self.effort)
        self.clipped_steps += np.abs(tau) > self.effort
        p.setJointMotorControlArray(self.body, self.joints, p.TORQUE_CONTROL, forces=applied.tolist(), physicsClientId=self.cid)
        return applied

    def step(self) -> None:
        """Advance one time step."""
        p.stepSimulation(physicsClientId=self.cid)
        self.steps += 1

    def contacts(self) -> list[ContactPoint]:
        """Every contact point of the robot: with the floor, with other bodies and with itself."""
        out = []
        for cp in p.getContactPoints(bodyA=self.body, physicsClientId=self.cid):
            a, b = cp[1], cp[2]
            if a != self.body:
                continue
            if b == self.floor:
                other = "floor"
            elif b == self.body:
                other = self.link_name[cp[4]]
            else:
                other = getattr(self, "other_names", {}).get(b, f"body{b}")
            out.append(ContactPoint(self.link_name[cp[3]], other, np.asarray(cp[6]), float(cp[9])))
        return out
