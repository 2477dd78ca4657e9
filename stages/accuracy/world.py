"""One pattern's :class:`~swingopt.stages.online.case.CaseWorld`: the online stage's world built from a pattern's swing.

The online stage builds its world from an ``offline.mcap`` path (:func:`~swingopt.stages.online.case.load_world`);
a pattern's swing is a message of ``patterns.mcap``. :func:`pattern_world` builds the same world from the swing
itself with the online stage's own pieces (:func:`~swingopt.stages.online.plan.load_plan`,
:func:`~swingopt.stages.online.schedule.make_schedule`, :class:`~swingopt.stages.online.physics.Physics`, the exact
or first-order reference update), so every run is judged exactly as an online case. (Report: a ``world_of(conf, sm,
spline, soles, preset)`` split out of ``load_world`` would make this module one call.)
"""

from __future__ import annotations

from typing import Any

from swingopt.robots.loader import SwingModel
from swingopt.robots.support import SolePose
from swingopt.stages.offline.messages import BSplineMessage
from swingopt.stages.online.case import CaseWorld, changed_columns
from swingopt.stages.online.hook import ReferenceUpdate
from swingopt.stages.online.linear import ExactReference, FirstOrderReference, sensitivities
from swingopt.stages.online.physics import Physics
from swingopt.stages.online.plan import load_plan
from swingopt.stages.online.schedule import make_schedule


def pattern_world(conf: Any, sm: SwingModel, spline: BSplineMessage, soles: dict[str, SolePose], preset: str) -> CaseWorld:
    """The online stage's world of the swing ``spline`` (a few seconds: the whole reference; 15 s more for the first-order
    model's sensitivities with ``online.reference_update: first_order``).

    Raises:
        ConfigError: t_end = t_h - ``online.stop_before_hit_s`` is not in (0, t_h) of this swing, or Delta t is not a multiple
            of the control step (naming the key).
    """
    on = conf.online
    plan = load_plan(sm, spline, conf.validate.time_scale)
    schedule = make_schedule(plan.hit_time_s, on.stop_before_hit_s, on.update_period_s, conf.validate.time_step_s)
    physics = Physics.of(sm, spline, soles, conf.validate)
    reference: ReferenceUpdate
    sens = None
    if on.reference_update == "exact":
        reference = ExactReference(plan, physics.builder)
    else:
        sens = sensitivities(plan, physics.builder, changed_columns(conf, plan))
        reference = FirstOrderReference(plan, physics.reference, sens, sm.kinematics)
    return CaseWorld(conf, sm, plan, soles, physics, schedule, preset, sens, reference)
