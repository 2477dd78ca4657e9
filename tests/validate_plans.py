"""Run settings and hand-made plans for the validate tests, from the composed config (conf/validate/default.yaml).

:func:`run_spec` is the stage's nominal :class:`RunSpec` of ``swingopt <overrides>``, quiet; :func:`gentle_spline`
is a slow racket-arm motion with the feet and the body still (a plan a correct validator must pass).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from configs import conf

from swingopt.robots.bspline import UniformBSpline
from swingopt.robots.loader import SwingModel
from swingopt.stages.offline.messages import BSplineMessage
from swingopt.stages.validate.settings import ReferenceSettings, RunSpec


def run_spec(*overrides: str, label: str = "nominal", **changes) -> RunSpec:
    """The nominal run of the composed config with ``overrides``, without progress lines, with ``changes``."""
    return replace(RunSpec.of(conf(*overrides).validate, label), progress_every_s=0.0, **changes)


def reference_settings(*overrides: str, **changes) -> ReferenceSettings:
    """How the stage samples the plan under the composed config with ``overrides``, with ``changes``."""
    return replace(ReferenceSettings.of(conf(*overrides).validate), **changes)


def gentle_spline(sm: SwingModel, q0: np.ndarray, n_ctrl: int = 8, hit_time_s: float = 0.9) -> BSplineMessage:
    """``q0`` held still (``n_ctrl`` control points, the offline config's degree and t_f), with the racket arm's
    shoulder moving 0.3 rad (RARM_JOINT0) and 0.15 rad (RARM_JOINT1) and back on control points 3 and 4."""
    off, km = conf().offline, sm.kinematics
    curve = UniformBSpline(n_ctrl, off.degree, off.duration_s)
    ctrl = np.tile(np.asarray(q0, float), (n_ctrl, 1))
    for name, amp in (("RARM_JOINT0", 0.3), ("RARM_JOINT1", 0.15)):
        ctrl[3:5, km.index(name)] += amp
    return BSplineMessage(dof_names=list(km.dof_names), degree=off.degree, n_ctrl=n_ctrl, knots=curve.knots.tolist(),
                          control_points=ctrl.tolist(), hit_time_s=hit_time_s, duration_s=off.duration_s,
                          root_convention="root xyz in world [m], then roll-pitch-yaw [rad]",
                          velocity_limits_rad_s=list(map(float, km.limits.velocity)), lower_rad=list(map(float, km.limits.lower)),
                          upper_rad=list(map(float, km.limits.upper)))
