"""Joint tracking: feed-forward inverse-dynamics torques of the plan plus joint PD with real gains.

    tau = tau_ff(t) + K_p (q_ref(t) + dq_stab - q) + K_d (qd_ref(t) - qd)

tau_ff comes from :mod:`.reference` (backward Newton-Euler with the planned contact
split between the soles); dq_stab are the stabiliser's offsets of the leg references.
K_p and K_d [N m/rad, N m s/rad] are block-diagonal, one block per joint group
(``validate.gains.<group>``), given in one of two ways:

* ``{kp, kd}``: a diagonal block (legs, ankles, torso): these joints carry the body through
  the soles or sit between the pelvis and the upper body, so their effective inertia
  depends on the contact and on the legs holding the pelvis, and plain gains are the
  honest choice; the ankle gains are lower, because a lifted foot has only
  0.01 kg m^2 about the ankle (K_d dt / I must stay well below 2 at 1 kHz);
* ``{frequency_hz, damping_ratio}``: a mass-matrix block (arms, head),
  ``K_p = M_gg Omega^2``, ``K_d = 2 zeta M_gg Omega`` with M_gg = inv((M^-1)_gg), the group's
  inertia with the other joints and the base free, from the
  joint mass matrix at the measured posture (PyBullet ``calculateMassMatrix``, refreshed
  every ``model_period_s``, 10 ms by default). A diagonal PD sized on the diagonal of M was tried first and
  diverged within 0.3 s: in the initial pose the left shoulder joints 1 and 3 have
  nearly parallel axes, so their inertia with the other arm joints free is about 100
  times smaller than the diagonal entry. The plain block M_gg (the group's inertia with
  the rest held) was stable without delay but oscillated under a 1 ms actuation delay:
  the group's coupling to the torso and base amplifies its effective gain.

The torque is clipped at the peak torque by the simulation, which counts the clipped
steps (a measured figure, not a silent clamp).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

GAIN_GROUPS = ("legs", "ankles", "torso", "arms", "head")
"""Gain groups of ``validate.gains``."""
GAIN_FORMS = ({"kp", "kd"}, {"frequency_hz", "damping_ratio"}, {"frequency_hz", "damping_ratio", "min_inertia_kg_m2"},
              {"frequency_hz", "damping_ratio", "min_inertia_kg_m2", "max_inertia_ratio"})
"""The key sets a gain group may have (:func:`joint_gains`)."""

_GROUP_OF = {"left_leg": "legs", "right_leg": "legs", "torso": "torso", "right_arm": "arms", "left_arm": "arms", "head": "head"}
ANKLE_JOINTS = (4, 5)
"""Positions of the ankle joints (pitch, roll) in a robot.yaml leg group."""


@dataclass(frozen=True)
class JointGains:
    """PD gains, model joint order.

    Attributes:
        kp_diag, kd_diag: (n_joints,) diagonal gains [N m/rad], [N m s/rad] (0 for mass-matrix joints).
        blocks: (indices (k,), omega [rad/s], zeta) of each mass-matrix group.
        min_inertias: each block's floor on the eigenvalues of its inertia [kg m^2] (0: none), see :func:`block_inertias`.
        max_inertia_ratios: each block's largest factor by which the floor raises an eigenvalue (inf: none).
    """

    kp_diag: np.ndarray
    kd_diag: np.ndarray
    blocks: tuple[tuple[np.ndarray, float, float], ...]
    min_inertias: tuple[float, ...] = ()
    max_inertia_ratios: tuple[float, ...] = ()

    def matrices(self, mass: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """K_p, K_d (n_joints, n_joints) for the joint mass matrix ``mass`` [kg m^2]."""
        kp, kd = np.diag(self.kp_diag), np.diag(self.kd_diag)
        for idx, omega, zeta in self.blocks:
            block = mass[np.ix_(idx, idx)]
            kp[np.ix_(idx, idx)] = block * omega**2
            kd[np.ix_(idx, idx)] = block * (2 * zeta * omega)
        return kp, kd


def joint_gains(joint_names: Sequence[str], robot_groups: Mapping[str, Sequence[str]],
                gains: Mapping[str, Mapping[str, float]]) -> JointGains:
    """The gains of ``validate.gains``.

    Args:
        joint_names: the model's joints in ``q[6:]`` order.
        robot_groups: robot.yaml groups (``left_leg``, ``torso`` ...: joint names).
        gains: ``{group: {"kp", "kd"} or {"frequency_hz", "damping_ratio"}}`` for every group of :data:`GAIN_GROUPS`.

    Raises:
        ValueError: a joint belongs to no group.
    """
    group_of = {}
    for robot_group, joints in robot_groups.items():
        if robot_group in _GROUP_OF:
            for i, j in enumerate(joints):
                leg = _GROUP_OF[robot_group] == "legs"
                group_of[j] = "ankles" if leg and i in ANKLE_JOINTS else _GROUP_OF[robot_group]
    missing = [j for j in joint_names if j not in group_of]
    if missing:
        raise ValueError(f"joints {missing} are in none of the robot groups {sorted(_GROUP_OF)}")
    n = len(joint_names)
    kp, kd, blocks, floors, ratios = np.zeros(n), np.zeros(n), [], [], []
    for group in GAIN_GROUPS:
        idx = np.array([i for i, j in enumerate(joint_names) if group_of[j] == group], dtype=int)
        g = gains[group]
        if "kp" in g:
            kp[idx], kd[idx] = float(g["kp"]), float(g["kd"])
        else:
            blocks.append((idx, 2 * np.pi * float(g["frequency_hz"]), float(g["damping_ratio"])))
            floors.append(float(g.get("min_inertia_kg_m2", 0.0)))
            ratios.append(float(g.get("max_inertia_ratio", np.inf)))
    return JointGains(kp, kd, tuple(blocks), tuple(floors), tuple(ratios))


def block_inertias(gains: JointGains, mass_inverse: np.ndarray) -> list[np.ndarray]:
    """The inertia matrix of each mass-matrix group, inv((M^-1)_gg) [kg m^2]: the group's inertia with every
    other joint and the base free (so the PD can never be stiffer than planned, whatever the coupling).

    With a floor (``min_inertia_kg_m2`` of the group) the eigenvalues below it are raised to it: where two joint axes
    of a group line up (the shoulder's joints 1 and 3 of JAXON when joint 2 is near 0), the group's inertia has a
    nearly null direction, its PD no stiffness there, and the tracking error grows along it (measured on the
    Bernstein-hull robust swing: RARM_JOINT1 and 3 drifting apart from 0.9 s on, doubling every 16 ms). With
    ``max_inertia_ratio`` r no eigenvalue w is raised beyond r w (min(floor, r w)): the direction's PD frequency
    grows by sqrt(r) at most, so that an actuation delay does not turn the stiffer direction unstable under
    ``delay_compensation: first_order`` (the model's prediction, the default, does not need it: the default floor is
    uncapped). Measured on the robust_bernstein swing at velocity_limit_fraction 0.85 (15.36 m/s), with delay compensation: floor 0.02 alone
    passes mass x0.9 / x1.1 (velocity_limit on RARM_JOINT3 without it) but falls standing under a 5 ms delay; with
    r = 1.5 it passes all three (r = 2.5: the 5 ms run overspeeds RARM_JOINT1 at 0.03 s). The figures depend on the
    plan: on another solve of the same preset (15.55 m/s at t_h 1.177 s) r = 1.5 fails mass x0.9 (RARM_JOINT2 at
    6.49 rad/s), which the uncapped floor passes (that one falls standing under 5 ms), and r = 1.2 and 2 fail it too.

    Args:
        gains: the gains (their groups).
        mass_inverse: (n_joints, n_joints) joint block of the inverse floating-base mass matrix [1/(kg m^2)].
    """
    out = []
    floors = gains.min_inertias or (0.0,) * len(gains.blocks)
    ratios = gains.max_inertia_ratios or (np.inf,) * len(gains.blocks)
    for (idx, _, _), floor, ratio in zip(gains.blocks, floors, ratios):
        inertia = np.linalg.inv(mass_inverse[np.ix_(idx, idx)])
        if floor > 0.0:
            w, v = np.linalg.eigh(0.5 * (inertia + inertia.T))
            raised = floor if np.isinf(ratio) else np.minimum(floor, ratio * np.maximum(w, 0.0))
            inertia = (v * np.maximum(w, raised)) @ v.T
        out.append(inertia)
    return out


def tracking_torque(tau_ff: np.ndarray, q_ref: np.ndarray, qd_ref: np.ndarray, q: np.ndarray, qd: np.ndarray,
                    gains: JointGains, inertias: list[np.ndarray]) -> np.ndarray:
    """Desired joint torques (n_joints,) [N m] before the peak-torque limit.

    Args:
        tau_ff: (n_joints,) feed-forward torques [N m] (zeros to switch it off).
        q_ref, qd_ref: (n_joints,) reference positions [rad] (stabiliser offsets included) and velocities [rad/s].
        q, qd: (n_joints,) measured positions and velocities.
        gains: the PD gains.
        inertias: :func:`block_inertias` at (about) the measured posture, one per mass-matrix group.
    """
    e, ed = q_ref - q, qd_ref - qd
    tau = tau_ff + gains.kp_diag * e + gains.kd_diag * ed
    for (idx, omega, zeta), inertia in zip(gains.blocks, inertias):
        tau[idx] += inertia @ (omega**2 * e[idx] + 2 * zeta * omega * ed[idx])
    return tau
