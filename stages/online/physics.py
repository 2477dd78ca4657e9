"""The physics judge: the validate stage's PyBullet run with the ZMP stabiliser, as the online stage uses it.

The one module of the online stage that imports the validate stage's run machinery
(:func:`~swingopt.stages.validate.run.simulate` with its reference hook,
:class:`~swingopt.stages.validate.reference.ReferenceBuilder` with ``from_time``, :class:`RunSpec`), so a change of
that interface touches this file only. :class:`Physics` is built once per job (the whole unmodified reference takes
about a second); :meth:`Physics.run` is one case's run: a fresh PyBullet client (``simulate`` opens its own), the
nominal run spec of ``validate.*``, and optionally the tennis ball.

The ball (``online.ball``): the validate run launches it ``validate.ball.lead_time_s`` before t_h aimed at the sweet
spot of the plan as it is at the launch (:func:`~swingopt.stages.validate.ball.aim`). So that it comes to the final
plan's sweet spot, r(t_end) once the last update succeeded, the launch is moved after t_end where needed:
lead time min(``validate.ball.lead_time_s``, t_h - t_end). The run then goes on to t_h + 0.3 s whatever fails
first, so the balance after the hit is measured.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from swingopt.robots.loader import SwingModel
from swingopt.robots.support import SolePose
from swingopt.stages.offline.messages import BSplineMessage
from swingopt.stages.validate.live import LiveReference, Measured, ReferenceHook
from swingopt.stages.validate.reference import Reference, ReferenceBuilder
from swingopt.stages.validate.run import POST_HIT_S, RunResult, simulate
from swingopt.stages.validate.settings import BallSpec, ReferenceSettings, RunSpec, mirror

__all__ = ["LiveReference", "Measured", "Physics", "Reference", "ReferenceHook", "RunResult"]


@dataclass(frozen=True, eq=False)
class Physics:
    """The validate run of one swing model and plan.

    Attributes:
        sm: the swing model.
        builder: samples (a window of) a plan at the control rate.
        reference: the whole unmodified plan.
        spec: the nominal run of ``validate.*`` (no progress lines).
        ball: the ball of ``validate.ball``.
    """

    sm: SwingModel
    builder: ReferenceBuilder
    reference: Reference
    spec: RunSpec
    ball: BallSpec

    @classmethod
    def of(cls, sm: SwingModel, spline: BSplineMessage, soles: dict[str, SolePose], validate: Any) -> Physics:
        """Build the reference builder and the whole reference of ``spline`` under the ``validate`` config."""
        builder = ReferenceBuilder(sm, soles, ReferenceSettings.of(validate))
        spec = replace(RunSpec.of(validate, "online"), progress_every_s=0.0)
        return cls(sm, builder, builder.build(spline), spec, mirror(BallSpec, validate.ball))

    @property
    def time_step_s(self) -> float:
        """The control step [s]."""
        return self.spec.sim.time_step_s

    def run(self, hook: ReferenceHook | None, label: str, ball: bool, last_update_s: float) -> RunResult:
        """One run of the plan under ``hook`` (a fresh PyBullet client); with the ball launched after ``last_update_s``."""
        spec = replace(self.spec, label=label)
        if ball:
            hit = self.reference.hit_time_s
            lead = min(self.ball.lead_time_s, hit - last_update_s)
            spec = replace(spec, ball=replace(self.ball, lead_time_s=lead), min_end_s=hit + POST_HIT_S)
        return simulate(self.sm, self.reference, spec, hook)
