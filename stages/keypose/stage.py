"""Stage ``keypose``: the three key poses theta_0, theta_h, theta_f of Table I, made consistent.

Table I's angles, read literally, place the feet slightly differently in the three
poses (the final pose tilts the right sole). This stage fixes that: for each pose it
solves a whole-body IK (root 6 DoF + joints) in which

* both soles lie flat on the floor (z = 0) at the fixed poses r_L, r_R (Eq. 11),
  taken from config or, by default, from the initial pose (sole x, y and yaw);
* head and left arm keep their Table I values (robot.yaml ``held_joints``);
* all other joints stay as close to Table I as those constraints allow (weighted
  least squares, weights from ``keypose.weights``), with hard joint limits.

Artefact ``keypose.mcap``: ``/keypose/poses`` (one ``swingopt.KeyPose`` per pose),
``/keypose/support`` (``swingopt.SupportPolygon``), ``/tf`` and ``/robot/scene`` for
Foxglove, attachments ``robot.urdf`` and ``pose_<name>.png``. Schemas: docs/artefacts.md.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from swingopt.pipeline.artefacts import ArtefactWriter
from swingopt.pipeline.errors import ConfigError, KeyPoseError, SolverError
from swingopt.pipeline.foxglove import add_foxglove_channels
from swingopt.pipeline.messages import json_schema
from swingopt.pipeline.stage import StageContext
from swingopt.robots.geometry import matrix_to_quat_xyzw
from swingopt.robots.ik import IKResult, solve_ik, task_residuals
from swingopt.robots.loader import SwingModel, build_swing_model
from swingopt.robots.racket_ik import sole_targets
from swingopt.robots.rendering import Camera, RobotPose, render_poses
from swingopt.robots.rotations import rpy_to_matrix
from swingopt.robots.scene import scene_message, tf_message
from swingopt.robots.support import SolePose, SupportPolygon
from swingopt.stages.keypose.config import FeetConf, KeyposeConf
from swingopt.stages.keypose.messages import POSE_TOPIC, SUPPORT_TOPIC, KeyPose, SoleOnFloor
from swingopt.stages.keypose.messages import SupportPolygon as SupportMessage

RESIDUAL_KEYS = ("left_sole_position_m", "left_sole_rotation_rad", "right_sole_position_m", "right_sole_rotation_rad")

SUPPORT_SCHEMA = json_schema(SupportMessage)
"""JSON Schema of the support polygon, for stages that copy keypose's message onto their own channel."""


@dataclass(frozen=True)
class KeyPoseTable:
    """Table I as configurations.

    Attributes:
        names: pose names (initial, hitting, final).
        q: (3, n_dof) configurations; root entries at the robot's initial root position.
        held: (n_joints,) True for joints held at their table values.
        weights: (n_dof,) deviation weights (0 for the root).
    """

    names: list[str]
    q: np.ndarray
    held: np.ndarray
    weights: np.ndarray


@dataclass(frozen=True)
class SolvedKeyPose:
    """One solved key pose with its residuals."""

    name: str
    q: np.ndarray  # (n_dof,)
    ik: IKResult
    residuals: dict[str, float]
    table_residuals: dict[str, float]
    table_q: np.ndarray  # (n_dof,) Table I angles with the best-fit root


def key_pose_table(kp: KeyposeConf, sm: SwingModel) -> KeyPoseTable:
    """Convert and check the configured key poses.

    Raises:
        KeyPoseError: unknown joint, missing joint, or an angle outside the joint's limits.
        ConfigError: unknown held joint or weight key.
    """
    km = sm.kinematics
    names = km.joint_names
    q = np.zeros((3, km.n_dof))
    q[:, :3] = sm.desc.root_initial_xyz
    for joint in kp.angles_deg:
        if joint not in names:
            raise KeyPoseError(f"keypose.angles_deg.{joint}", joint, joint, names, "unknown joint name")
    missing = [n for n in names if n not in kp.angles_deg]
    if missing:
        raise KeyPoseError("keypose.angles_deg", missing[0], "missing", names, f"every joint needs 3 angles; missing: {', '.join(missing)}")
    for j, joint in enumerate(names):
        lo, hi = km.limits.lower[j], km.limits.upper[j]
        for k, deg in enumerate(kp.angles_deg[joint]):
            rad = math.radians(deg)
            if not lo - 1e-12 <= rad <= hi + 1e-12:
                raise KeyPoseError(
                    f"keypose.angles_deg.{joint}[{k}]", joint, deg, f"[{math.degrees(lo):.2f}, {math.degrees(hi):.2f}] deg",
                    f"{kp.pose_names[k]} pose is outside the joint limit",
                )
            q[k, 6 + j] = rad
    held_names = list(sm.desc.held_joints if kp.held_joints is None else kp.held_joints)
    for h in held_names:
        if h not in names:
            raise ConfigError("keypose.held_joints", h, names)
    weights = np.r_[np.zeros(6), np.ones(km.n_joints)]
    for joint, w in kp.weights.items():
        if joint not in names:
            raise ConfigError(f"keypose.weights.{joint}", joint, names)
        weights[6 + names.index(joint)] = w
    return KeyPoseTable(list(kp.pose_names), q, np.array([n in held_names for n in names]), weights)


def _yaw(r: np.ndarray) -> float:
    return float(math.atan2(r[1, 0], r[0, 0]))


def foot_poses(feet: FeetConf, sm: SwingModel, q_initial: np.ndarray) -> dict[str, SolePose]:
    """The fixed sole poses r_L, r_R: from config, or flat at z = 0 under the initial pose's soles."""
    out = {}
    poses = sm.kinematics.link_poses(torch.as_tensor(q_initial)) if feet.from_initial_pose else None
    for side, spec in sm.desc.soles.items():
        if feet.from_initial_pose:
            t = poses[spec.frame][0].numpy()
            out[side] = SolePose(side, spec.frame, np.array([t[0, 3], t[1, 3], 0.0]), _yaw(t[:3, :3]))
        else:
            fc = getattr(feet, side)
            out[side] = SolePose(side, spec.frame, np.asarray(fc.xyz, float), math.radians(fc.yaw_deg))
    return out


def sole_residuals(sm: SwingModel, q: np.ndarray, soles: dict[str, SolePose]) -> dict[str, float]:
    """Position [m] and rotation [rad] residual norms of both soles at ``q``."""
    _, _, summary = task_residuals(sm.kinematics, q, sole_targets([soles["left"], soles["right"]]))
    left, right = summary
    return {
        "left_sole_position_m": left.position_m,
        "left_sole_rotation_rad": left.rotation_rad,
        "right_sole_position_m": right.position_m,
        "right_sole_rotation_rad": right.rotation_rad,
    }


def fit_root(sm: SwingModel, q: np.ndarray, soles: dict[str, SolePose], iterations: int = 30) -> np.ndarray:
    """Root pose that best fits both soles for fixed joint angles (Gauss-Newton least squares).

    This is how the literal Table I pose sits best on the fixed feet; its residuals
    are what the key-pose IK removes.
    """
    q = q.copy()
    targets = sole_targets([soles["left"], soles["right"]])
    for _ in range(iterations):
        r, jac, _ = task_residuals(sm.kinematics, q, targets)
        step, *_ = np.linalg.lstsq(jac[:, :6], -r, rcond=None)
        q[:6] += step
        if np.max(np.abs(step)) < 1e-13:
            break
    return q


def solve_key_poses(kp: KeyposeConf, sm: SwingModel, log=None) -> tuple[KeyPoseTable, dict[str, SolePose], list[SolvedKeyPose]]:
    """Solve the three key poses. Raises SolverError if a pose does not converge."""
    table = key_pose_table(kp, sm)
    soles = foot_poses(kp.feet, sm, table.q[0])
    held = set(np.array(sm.kinematics.joint_names)[table.held])
    free = [n for n in sm.kinematics.dof_names if n not in held]
    solved = []
    for k, name in enumerate(table.names):
        start = fit_root(sm, table.q[k], soles)
        res = solve_ik(sm.kinematics, start, sole_targets([soles["left"], soles["right"]]), q_ref=table.q[k], free=free,
                       weights=table.weights, tolerance=kp.tolerance, max_iterations=kp.max_iterations)
        resid = sole_residuals(sm, res.q, soles)
        if not res.converged:
            worst = max(resid, key=resid.get)
            raise SolverError("keypose IK (CLARABEL QPs)", "not converged",
                              f"{name} pose after {res.iterations} iterations: worst residual {worst} = {resid[worst]:.3e} "
                              f"> tolerance {kp.tolerance:g}")
        if log:
            log.info("keypose %-8s %2d iterations, sole residual %.1e m / %.1e rad, max |change| %.2f deg",
                     name, res.iterations, res.max_position_residual, res.max_rotation_residual,
                     np.degrees(np.max(np.abs(res.q[6:] - table.q[k, 6:]))))
        solved.append(SolvedKeyPose(name, res.q, res, resid, sole_residuals(sm, start, soles), start))
    return table, soles, solved


def preflight(conf: Any) -> None:
    """Table I names known joints within their limits (raises KeyPoseError)."""
    key_pose_table(conf.keypose, build_swing_model(conf.robot))


def run(ctx: StageContext, out: ArtefactWriter) -> None:
    """Solve the key poses and write keypose.mcap."""
    urdf = ctx.artefact("model").attachment("robot.urdf").decode()
    sm = build_swing_model(ctx.conf.robot, urdf=urdf)
    km = sm.kinematics
    table, soles, solved = solve_key_poses(ctx.conf.keypose, sm, ctx.log)

    out.add_channel(POSE_TOPIC, KeyPose)
    out.add_channel(SUPPORT_TOPIC, SupportMessage)
    add_foxglove_channels(out)
    lower, upper = np.degrees(km.limits.lower), np.degrees(km.limits.upper)
    w = table.weights[6:]
    for k, sp in enumerate(solved):
        t_ns = k * 1_000_000_000
        dev = np.degrees(sp.q[6:] - table.q[k, 6:])
        out.write(POSE_TOPIC, KeyPose(
            name=sp.name, index=k, dof_names=km.dof_names, q=sp.q, joint_names=km.joint_names,
            table_deg=np.degrees(table.q[k, 6:]), solved_deg=np.degrees(sp.q[6:]), lower_deg=lower, upper_deg=upper,
            fixed=table.held.tolist(), residuals={**sp.residuals, "joint_limit_violation_rad": sp.ik.limit_violation_rad},
            table_residuals={**sp.table_residuals, "joint_limit_violation_rad": 0.0}, iterations=sp.ik.iterations,
            weighted_rms_deviation_deg=float(np.sqrt(np.sum(w * dev**2) / max(np.sum(w > 0), 1))),
        ), t_ns)
        out.write("/tf", tf_message(km, sp.q, t_ns), t_ns)
    poly = SupportPolygon.of(soles["left"], soles["right"], sm.desc.soles["left"], sm.desc.soles["right"])
    out.write(SUPPORT_TOPIC, SupportMessage(
        left_sole=SoleOnFloor(xyz=soles["left"].position, yaw_rad=float(soles["left"].yaw), corners_xy=poly.left_corners),
        right_sole=SoleOnFloor(xyz=soles["right"].position, yaw_rad=float(soles["right"].yaw), corners_xy=poly.right_corners),
        hull_xy=poly.hull,
    ), 0)
    out.write("/robot/scene", scene_message(urdf, 0), 0)
    out.attach("robot.urdf", urdf.encode(), "application/xml")
    if ctx.conf.keypose.render:
        for name, png in zip(table.names, render_key_poses(sm, [s.q for s in solved])):
            out.attach(f"pose_{name}.png", png, "image/png")
        ctx.log.info("keypose: rendered %d pictures", len(solved))



def render_key_poses(sm: SwingModel, qs: list[np.ndarray]) -> list[bytes]:
    """TinyRenderer pictures (PNG) of configurations, seen from the front-right like the paper's Fig. 3."""
    km = sm.kinematics
    poses = []
    for q in qs:
        quat = matrix_to_quat_xyzw(rpy_to_matrix(torch.as_tensor(q[3:6])).numpy())
        poses.append(RobotPose(q[:3], quat, dict(zip(km.joint_names, q[6:]))))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "robot.urdf"
        path.write_text(sm.urdf)
        return render_poses(path, poses, Camera(target=(0.1, 0.0, 0.8), distance=3.0, yaw_deg=50.0, pitch_deg=-12.0))
