"""Kinematic upper bound on the swing speed at a hitting pose (a small LP).

At theta_h, the largest racket normal speed n^T J(theta_h) theta' that the velocity
limits allow with both soles fixed:

    max_{theta'}  n^T J_ss(theta_h) theta'
    s.t.          J_sole,L(theta_h) theta' = 0,  J_sole,R(theta_h) theta' = 0   (Eq. 11, differentiated)
                  |theta'_j| <= v_j for every joint j                            (Eq. 12)

The root's 6 rates are free (the soles tie them to the legs). No spline, balance or
collision constraint enters, so no swing through theta_h can beat this bound.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

from swingopt.pipeline.errors import SolverError
from swingopt.robots.assembly import SWEET_SPOT_FRAME


@dataclass(frozen=True)
class SpeedBound:
    """Result of :func:`speed_bound`.

    Attributes:
        speed: the bound [m/s].
        qd: (K,) the maximising rates.
        saturated: joints that move the racket or a sole and sit at their velocity limit in the maximiser.
    """

    speed: float
    qd: np.ndarray
    saturated: list[str]


def speed_bound(sm, q_hit: np.ndarray, sole_frames: list[str]) -> SpeedBound:
    """Solve the LP at ``q_hit`` (K,) with HiGHS."""
    km = sm.kinematics
    poses = km.link_poses(q_hit)
    jac = km.jacobian(q_hit, SWEET_SPOT_FRAME, poses=poses)[0].numpy()
    n = poses[SWEET_SPOT_FRAME][0, :3, 2].numpy()
    c = -(n @ jac[:3])
    a_eq = np.vstack([km.jacobian(q_hit, f, poses=poses)[0].numpy() for f in sole_frames])
    v = km.limits.velocity
    bounds = [(None, None)] * 6 + [(-vj, vj) for vj in v]
    res = linprog(c, A_eq=a_eq, b_eq=np.zeros(a_eq.shape[0]), bounds=bounds, method="highs")
    if res.status != 0:
        raise SolverError("HiGHS (speed bound LP)", res.message)
    qd = res.x
    # joints that move the racket (non-zero cost) or the soles, at their limit in the maximiser
    relevant = (np.abs(c[6:]) > 1e-9) | (np.abs(a_eq[:, 6:]).max(0) > 1e-9)
    sat = [km.joint_names[j] for j in range(km.n_joints) if relevant[j] and abs(abs(qd[6 + j]) - v[j]) < 1e-7]
    return SpeedBound(float(-res.fun), qd, sat)
