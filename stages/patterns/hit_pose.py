"""Each cell's hitting key pose theta_h: whole-body IK with the soles held, the sweet spot at the cell's target and
the face normal kept (:func:`~swingopt.robots.racket_ik.solve_racket_ik` with ``arm_only=False``).

The IK starts from the base swing's hitting key pose (keypose.mcap's, which the base swing meets at t_h by Eq. 10)
and stays as close to it as the task allows (its posture reference); head and left arm stay held (robot.yaml
``held_joints``). A target out of reach is a result, not an error: status ``infeasible`` (a QP step found no
solution within the joint limits) or ``not_converged`` (the residual stayed above the tolerance).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swingopt.pipeline.errors import SolverError
from swingopt.robots.loader import SwingModel
from swingopt.robots.racket_ik import solve_racket_ik
from swingopt.robots.support import SolePose

IK_STATUSES = ("ok", "not_converged", "infeasible")
""":attr:`HitPose.status`: solved, or why not."""


@dataclass(frozen=True)
class HitPose:
    """A cell's hitting key pose.

    Attributes:
        status: ``ok``, ``not_converged`` or ``infeasible`` (:data:`IK_STATUSES`).
        q: (n_dof,) the pose (the start pose when the IK failed) [m, rad].
        iterations: IK iterations (0 when infeasible).
        position_residual_m: sweet spot and soles' largest position residual [m] (None when infeasible).
        rotation_residual_rad: face normal and soles' largest rotation residual [rad] (None when infeasible).
        detail: the solver's message when infeasible, else "".
    """

    status: str
    q: np.ndarray
    iterations: int
    position_residual_m: float | None
    rotation_residual_rad: float | None
    detail: str

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def hitting_pose(
    sm: SwingModel,
    base_hit: np.ndarray,
    soles: dict[str, SolePose],
    target: np.ndarray,
    normal: np.ndarray,
    tolerance: float,
    max_iterations: int,
) -> HitPose:
    """The hitting key pose of one cell (module docstring).

    Args:
        sm: the swing model.
        base_hit: (n_dof,) the base swing's hitting key pose (start and posture reference).
        soles: the fixed soles by side.
        target: (3,) the sweet spot's target [m].
        normal: (3,) the face normal to keep.
        tolerance: residual tolerance [m, rad]; max_iterations: IK iterations.
    """
    try:
        res = solve_racket_ik(
            sm,
            base_hit,
            target,
            normal,
            soles=[soles["left"], soles["right"]],
            arm_only=False,
            tolerance=tolerance,
            max_iterations=max_iterations,
        )
    except SolverError as e:
        return HitPose("infeasible", np.array(base_hit, float), 0, None, None, str(e))
    return HitPose(
        "ok" if res.converged else "not_converged", res.q, res.iterations, res.max_position_residual, res.max_rotation_residual, ""
    )
