"""Racket IK: put the sweet spot at a point with the face normal n along a direction.

This is the IK that online modification (Sec. IV-A, Eq. 16) uses to turn a new
predicted ball position into a new hitting pose theta_h^ref. Two modes:

* ``arm_only=True``: only the racket-arm joints (robot.yaml ``racket_arm``) move;
  everything else, root included, keeps its value (the paper's choice);
* ``arm_only=False``: the whole body moves with both soles held at their poses.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from swingopt.robots.assembly import SWEET_SPOT_FRAME
from swingopt.robots.ik import FrameTarget, IKResult, solve_ik
from swingopt.robots.loader import SwingModel
from swingopt.robots.support import SolePose

FACE_NORMAL_AXIS = 2
"""The sweet-spot frame's z axis is the racket face normal n."""


def sole_targets(soles: Sequence[SolePose]) -> list[FrameTarget]:
    """Hard position + orientation targets that keep soles at their poses (Eq. 11)."""
    return [FrameTarget(s.frame, position=s.position, rotation=s.rotation) for s in soles]


def solve_racket_ik(
    sm: SwingModel,
    q_start: np.ndarray,
    point: np.ndarray,
    normal: np.ndarray | None = None,
    soles: Sequence[SolePose] = (),
    arm_only: bool = True,
    tolerance: float = 1e-10,
    max_iterations: int = 100,
) -> IKResult:
    """Move the racket's sweet spot to ``point`` [m] with its face normal along ``normal``.

    Args:
        sm: the swing model.
        q_start: (n_dof,) starting configuration (also the posture reference).
        point: (3,) target sweet-spot position in the world [m].
        normal: (3,) target face-normal direction; None keeps only the position.
        soles: sole poses to hold (whole-body mode); ignored when ``arm_only``.
        arm_only: move only the racket arm.
        tolerance: residual tolerance [m], [rad].
        max_iterations: QP iterations.
    """
    km = sm.kinematics
    targets = [FrameTarget(SWEET_SPOT_FRAME, position=np.asarray(point, float))]
    if normal is not None:
        targets.append(FrameTarget(SWEET_SPOT_FRAME, axis=FACE_NORMAL_AXIS, direction=np.asarray(normal, float)))
    if arm_only:
        free = list(sm.desc.racket_arm)
    else:
        targets += sole_targets(soles)
        free = [n for n in km.dof_names if n not in sm.desc.held_joints]
    return solve_ik(km, q_start, targets, q_ref=q_start, free=free, tolerance=tolerance, max_iterations=max_iterations)
