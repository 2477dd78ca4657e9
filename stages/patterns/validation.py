"""One pattern in PyBullet: the validate stage's run of its swing (``validate.*``: the nominal run's settings).

The reference is the validate stage's (:func:`~swingopt.stages.validate.reference.build_reference`), the run its
:func:`~swingopt.stages.validate.run.simulate` (a fresh PyBullet client per run), the verdict its monitor's. With
``patterns.ball`` the tennis ball (``validate.ball``) comes to the cell's target at t_h against the kept face normal
and the run goes on to t_h + 0.3 s whatever fails first (as the validate stage's ball variant).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from swingopt.robots.loader import SwingModel
from swingopt.robots.support import SolePose
from swingopt.stages.offline.messages import BSplineMessage
from swingopt.stages.patterns.messages import PatternValidation
from swingopt.stages.validate.reference import build_reference
from swingopt.stages.validate.run import POST_HIT_S, simulate
from swingopt.stages.validate.settings import BallAim, BallSpec, ReferenceSettings, RunSpec, mirror


def validate_swing(
    sm: SwingModel, spline: BSplineMessage, soles: dict[str, SolePose], v, label: str, target: np.ndarray, normal: np.ndarray, ball: bool
) -> PatternValidation:
    """Run ``spline`` under the ``validate`` config ``v`` and judge it (module docstring).

    Args:
        sm: the swing model; spline: the pattern's swing; soles: its fixed soles.
        v: the validate config group; label: the run's name in log lines.
        target: (3,) the cell's target [m]; normal: (3,) the face normal at t_h (the ball's aim).
        ball: launch the ball.
    """
    ref = build_reference(sm, spline, soles, ReferenceSettings.of(v))
    spec = replace(RunSpec.of(v, label), progress_every_s=0.0)
    if ball:
        aim = BallAim(tuple(float(a) for a in target), tuple(float(n) for n in normal))  # type: ignore[arg-type]
        spec = replace(spec, ball=mirror(BallSpec, v.ball), ball_aim=aim, min_end_s=ref.hit_time_s + POST_HIT_S)
    res = simulate(sm, ref, spec)
    s, t = res.summary, res.arrays["t"]
    target_error = None
    if s.reached_hit:
        k = int(np.argmin(np.abs(t - ref.hit_time_s)))
        target_error = float(np.linalg.norm(res.arrays["sweet_spot"][k] - np.asarray(target)))
    return PatternValidation(
        verdict=res.verdict,
        speed_at_hit_m_s=s.speed_at_hit_m_s,
        racket_error_at_hit_m=s.racket_error_at_hit_m,
        target_error_m=target_error,
        min_zmp_margin_m=s.min_zmp_margin_m,
        ball_hit=None if res.ball is None else res.ball.hit,
        ball_exit_speed_m_s=None if res.ball is None else res.ball.exit_speed_m_s,
        wall_time_s=res.wall_time_s,
    )
