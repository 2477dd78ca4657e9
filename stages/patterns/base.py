"""The base swing (``offline.mcap``): the centre cell's pattern, and the hitting point and face normal of the grid."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from swingopt.pipeline.artefacts import Artefact
from swingopt.robots.loader import SwingModel, build_swing_model
from swingopt.stages.offline.messages import (
    EXCHANGE_TOPIC,
    MARGINS_TOPIC,
    SOLVER_TOPIC,
    SPLINE_TOPIC,
    BSplineMessage,
    ConstraintMargins,
    ExchangeGrid,
    FamilyMargin,
    SolverLog,
    SolverRun,
)
from swingopt.stages.online.plan import load_plan


@dataclass(frozen=True)
class HitFigures:
    """A swing at t_h: t_h [s], the configuration theta(t_h) (n_dof,) [m, rad], sweet spot (3,) [m], face normal (3,),
    planned normal speed [m/s]."""

    hit_time_s: float
    q: np.ndarray
    position: np.ndarray
    normal: np.ndarray
    speed_m_s: float


def hit_figures(sm: SwingModel, spline: BSplineMessage) -> HitFigures:
    """The planned racket of ``spline`` at its t_h (forward kinematics and the sweet spot's Jacobian, plan time)."""
    plan = load_plan(sm, spline, 1.0)
    state = plan.hit_state(plan.arm_ctrl)
    q = plan.spline.evaluate(torch.as_tensor(np.array(plan.ctrl)), torch.tensor([plan.hit_time], dtype=torch.float64))[0].numpy()
    return HitFigures(plan.hit_time_s, q, plan.hit_position.copy(), plan.hit_normal.copy(), float(state.speed))


@dataclass(frozen=True)
class BaseSwing:
    """What the grid takes from ``offline.mcap``.

    Attributes:
        urdf: the assembled robot (the artefact's attachment).
        spline: the base swing.
        margins: its dense-grid margins (empty when the artefact has none: a hand-made plan).
        runs: its solves; warnings: those that reported no success.
        hit: its racket at t_h (r_0, n_0: the grid's origin and normal).
        preset: the offline preset it was made with (its provenance's ``offline.preset``).
        exchange: the state its exchange loop ended in (``/offline/exchange``; None where the artefact has none).
    """

    urdf: str
    spline: BSplineMessage
    margins: list[FamilyMargin]
    runs: list[SolverRun]
    warnings: list[str]
    hit: HitFigures
    preset: str
    exchange: ExchangeGrid | None = None


def read_base(art: Artefact, robot_conf) -> tuple[SwingModel, BaseSwing]:
    """The swing model of the artefact's ``robot.urdf`` and its base swing (an artefact without margins or a solver log,
    such as a hand-made plan, gives none)."""
    urdf = art.attachment("robot.urdf").decode()
    sm = build_swing_model(robot_conf, urdf=urdf)
    spline = art.read_first(SPLINE_TOPIC, BSplineMessage)
    margins = art.read_first(MARGINS_TOPIC, ConstraintMargins).families if MARGINS_TOPIC in art.channels else []
    solver = art.read_first(SOLVER_TOPIC, SolverLog) if SOLVER_TOPIC in art.channels else None
    preset = art.provenance.config().get("offline", {}).get("preset", "?")
    return sm, BaseSwing(
        urdf,
        spline,
        list(margins),
        [] if solver is None else list(solver.runs),
        [] if solver is None else list(solver.warnings),
        hit_figures(sm, spline),
        str(preset),
        art.read_first(EXCHANGE_TOPIC, ExchangeGrid) if EXCHANGE_TOPIC in art.channels else None,
    )
