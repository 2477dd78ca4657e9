"""Stage ``model``: assemble the robot and its racket; record what the later stages use.

Artefact ``model.mcap``:

* ``/model/summary`` (``swingopt.ModelSummary``): DoF names, joint limits, masses,
  racket mass properties and frames;
* ``/robot/scene`` (``foxglove.SceneUpdate``) and ``/tf`` (``foxglove.FrameTransforms``):
  the link boxes in the zero pose, for Foxglove;
* attachments ``robot.urdf`` (the assembled URDF every later stage loads) and
  ``racket.obj`` (the racket mesh).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from swingopt.pipeline.artefacts import ArtefactWriter
from swingopt.pipeline.foxglove import add_foxglove_channels
from swingopt.pipeline.stage import StageContext
from swingopt.robots.assembly import SWEET_SPOT_FRAME
from swingopt.robots.loader import build_swing_model
from swingopt.robots.racket import export_obj
from swingopt.robots.scene import scene_message, tf_message
from swingopt.stages.model.messages import SUMMARY_TOPIC, ModelFrames, ModelSummary, RacketSummary


def preflight(conf: Any) -> None:
    """The robot files and the racket config build a model (raises RobotModelError / ConfigError)."""
    build_swing_model(conf.robot)


def run(ctx: StageContext, out: ArtefactWriter) -> None:
    """Assemble the swing model and write model.mcap."""
    sm = build_swing_model(ctx.conf.robot)
    km, rk = sm.kinematics, sm.racket
    ctx.log.info("model: %s, %d DoF, %.3f kg (racket %.3f kg)", sm.desc.name, km.n_dof, km.total_mass, rk.mass)
    out.add_channel(SUMMARY_TOPIC, ModelSummary)
    out.write(SUMMARY_TOPIC, ModelSummary(
        robot=sm.desc.name, credit=sm.desc.credit, dof_names=km.dof_names, joint_names=km.joint_names,
        lower_rad=km.limits.lower, upper_rad=km.limits.upper, velocity_rad_s=km.limits.velocity,
        effort_nm=km.limits.effort, total_mass_kg=km.total_mass,
        racket=RacketSummary(
            mass_kg=rk.mass, com_m=rk.com, inertia_kgm2=rk.inertia, balance_from_butt_m=float(rk.com[0] + rk.spec.grip_offset),
            sweet_spot_m=rk.sweet_spot, face_normal=rk.face_normal, grip_xyz_m=list(sm.mount.grip_xyz),
            grip_rpy_deg=list(sm.mount.grip_rpy_deg), spec={k: float(v) for k, v in vars(rk.spec).items()}),
        frames=ModelFrames(hand=sm.desc.hand_frame, sweet_spot=SWEET_SPOT_FRAME,
                           soles={s: v.frame for s, v in sm.desc.soles.items()}),
    ), 0)
    add_foxglove_channels(out)
    q0 = np.zeros(km.n_dof)
    q0[:3] = sm.desc.root_initial_xyz
    out.write("/robot/scene", scene_message(sm.urdf, 0), 0)
    out.write("/tf", tf_message(km, q0, 0), 0)
    out.attach("robot.urdf", sm.urdf.encode(), "application/xml")
    out.attach("racket.obj", export_obj(rk).encode(), "model/obj")
