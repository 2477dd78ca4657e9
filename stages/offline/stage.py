"""The work of stage ``offline`` (declared in :mod:`swingopt.stages.offline`): the optimal swing of Sec. III,
verified on a 1 kHz grid.

:func:`run` is six named steps: :func:`load_inputs` (``keypose.mcap``: theta_0,
theta_h, theta_f and the fixed soles), :func:`~swingopt.stages.offline.problem.build_problem`
(the NLP and its families), :func:`check_feasible`, :func:`solve` (warm start, band schedule and
exchange loop: :mod:`.exchange`), :func:`verify_swing` (every family on the dense grid:
:mod:`.verify`) with :func:`accept`, and :func:`~swingopt.stages.offline.artefact.write_offline`
(``offline.mcap``, schema: docs/artefacts.md).

A hard constraint violated on the dense grid beyond its tolerance fails the stage with the
margin table, naming the last solve's backend and status; no artefact is written then. A solve
that reported no success but whose swing passes the dense check is written, with its status in
``/offline/solver`` (``success`` false, ``warnings``) and a warning in the log.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from swingopt.pipeline.artefacts import ArtefactWriter, read_artefact
from swingopt.pipeline.errors import SolverError
from swingopt.pipeline.stage import StageContext
from swingopt.robots.loader import SwingModel, build_swing_model
from swingopt.robots.support import SolePose
from swingopt.stages.keypose.messages import POSE_TOPIC, SUPPORT_TOPIC, KeyPose, SupportPolygon
from swingopt.stages.offline import OfflineStage
from swingopt.stages.offline.artefact import swing_figures, write_offline
from swingopt.stages.offline.backends import get_backend
from swingopt.stages.offline.config import OfflineConf
from swingopt.stages.offline.exchange import Solution, solve_with_exchange
from swingopt.stages.offline.families.collision import collision_pairs
from swingopt.stages.offline.families.floor import check_floor_links
from swingopt.stages.offline.messages import SPLINE_TOPIC, BSplineMessage, FamilyMargin
from swingopt.stages.offline.problem import ProblemSettings, SwingProblem, build_problem
from swingopt.stages.offline.starts import solve_offline
from swingopt.stages.offline.verify import margin_table, verify

__all__ = ["OfflineStage", "accept", "check_feasible", "load_inputs", "preflight", "run", "solve", "solve_offline", "start_swing",
           "verify_swing"]


@dataclass(frozen=True)
class OfflineInputs:
    """What the stage reads from ``keypose.mcap``.

    Attributes:
        urdf: the robot's URDF (the artefact's attachment).
        model: the swing model built from it.
        key_poses: (3, K) theta_0, theta_h, theta_f.
        support: keypose's support polygon message (copied onto ``/offline/support``).
        soles: the fixed sole poses by side.
    """

    urdf: str
    model: SwingModel
    key_poses: np.ndarray
    support: SupportPolygon
    soles: dict[str, SolePose]


def load_inputs(ctx: StageContext) -> OfflineInputs:
    """Read the key poses and the soles from the keypose artefact."""
    kp = ctx.artefact("keypose")
    urdf = kp.attachment("robot.urdf").decode()
    sm = build_swing_model(ctx.conf.robot, urdf=urdf)
    key_q = np.array([pose.q for _, pose in kp.read(POSE_TOPIC, KeyPose)])
    sup = kp.read_first(SUPPORT_TOPIC, SupportPolygon)
    soles = {side: SolePose(side, sm.desc.soles[side].frame, np.array(sole.xyz), sole.yaw_rad)
             for side, sole in (("left", sup.left_sole), ("right", sup.right_sole))}
    return OfflineInputs(urdf, sm, key_q, sup, soles)


def check_feasible(problem: SwingProblem) -> None:
    """Reject settings no swing can meet, naming the family, before any solver time is spent.

    Raises:
        InfeasibleError: naming the family, the config key, its value and the feasible range.
    """
    for fam in problem.families:
        fam.check_feasible()


def solve(problem: SwingProblem, off: OfflineConf, log: logging.Logger) -> Solution:
    """Warm start, band schedule and exchange loop with the configured backends (:mod:`.exchange`)."""
    return solve_with_exchange(problem, off, log, get_backend(off.solver), get_backend(off.refine_solver))


def verify_swing(problem: SwingProblem, x: np.ndarray, off: OfflineConf, log: logging.Logger) -> list[FamilyMargin]:
    """Every family's margin on the ``offline.verify_rate_hz`` grid, logged as a table."""
    margins = verify(problem.families, problem.dense_swing(x, off.verify_rate_hz))
    log.info("offline: verification on a %.0f Hz grid\n%s", off.verify_rate_hz, margin_table(margins))
    return margins


def accept(solution: Solution, margins: list[FamilyMargin], rate_hz: float, log: logging.Logger) -> None:
    """The decision on a solved swing: a violated hard margin fails the stage; failed solves whose swing passes
    the dense check are accepted with a warning (their status goes into ``/offline/solver``).

    Raises:
        SolverError: a hard family violated beyond its tolerance, naming the last solve's backend and its status,
            with the margin table (and the solves that reported no success).
    """
    failed = [m for m in margins if m.hard and not m.ok]
    if failed:
        worst, last = failed[0], solution.last
        notes = "".join(f"\n{w}" for w in solution.warnings)
        raise SolverError(last.solver, last.status,
                          f"hard constraint '{worst.name}' violated on the {rate_hz:.0f} Hz grid: margin {worst.worst_margin:.3e} "
                          f"{worst.unit} at {worst.where}, t = {worst.time_s} s (tolerance {worst.tolerance:g})\n"
                          f"{margin_table(margins)}{notes}", family=worst.name)
    if solution.warnings:
        log.warning("offline: %d of %d solves reported no success, but the swing passes the %.0f Hz check: written with success = false "
                    "in /offline/solver", len(solution.warnings), len(solution.results), rate_hz)


def start_swing(off: OfflineConf) -> BSplineMessage | None:
    """The swing of ``offline.start_from`` (an offline.mcap's ``/offline/spline``), or None."""
    if off.start_from is None:
        return None
    return read_artefact(off.start_from, "offline").read_first(SPLINE_TOPIC, BSplineMessage)


def preflight(conf) -> None:
    """Checks of the config before any stage runs: the problem settings, the links of the extra collision pairs and of
    the floor rows."""
    ProblemSettings.of(conf.offline)
    floor = conf.offline.floor_clearance_m is not None
    if conf.offline.extra_collision_pairs or floor:  # unknown links fail before any stage runs
        model = build_swing_model(conf.robot)
        collision_pairs(model, conf.offline)
        if floor:
            check_floor_links(model, list(conf.offline.floor_links))


def run(ctx: StageContext, out: ArtefactWriter) -> None:
    """The stage's six steps (module docstring)."""
    off = ctx.conf.offline
    inputs = load_inputs(ctx)
    problem = build_problem(inputs.model, inputs.key_poses, inputs.soles, off)
    ctx.log.info("offline: %d variables, grid %d samples at %.0f Hz", problem.n_x, len(problem.grid), off.grid_rate_hz)
    check_feasible(problem)
    result = solve_offline(inputs.model, inputs.key_poses, inputs.soles, off, ctx.log, start_swing(off))
    problem, solution, margins = result.problem, result.solution, result.margins
    ctx.log.info("offline: verification on a %.0f Hz grid\n%s", off.verify_rate_hz, margin_table(margins))
    accept(solution, margins, off.verify_rate_hz, ctx.log)
    figs = swing_figures(problem, solution.x, [s.frame for s in inputs.soles.values()], off.sample_rate_hz)
    ctx.log.info("offline: speed at t_h = %.3f s: %.2f m/s (peak %.2f m/s at %.3f s); kinematic bound %.2f m/s (%.0f %%)",
                 figs.hit_time_s, figs.speed_at_hit_m_s, figs.speed[figs.peak], float(figs.dense.t[figs.peak]), figs.bound.speed,
                 100 * figs.speed_at_hit_m_s / figs.bound.speed)
    write_offline(out, off, problem, solution, margins, figs, inputs.support, inputs.urdf, result.starts)
