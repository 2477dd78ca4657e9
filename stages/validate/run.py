"""One validation run, in named steps: open the world, stand and swing step by step, finish with the figures.

:func:`simulate` is a pure function of its :class:`~swingopt.stages.validate.settings.RunSpec`, the plan and
the hook: it opens a fresh client (:func:`~swingopt.stages.validate.world.open_world`), so runs in joblib
workers or in a loop share nothing, and two identical calls give bit-identical :class:`RunResult` arrays.
The steps:

1. :func:`~swingopt.stages.validate.world.open_world`: client, floor, robot, self-collision pairs (those
   touching in a key pose of the plan left out), the parked ball;
2. ``settle_s`` standing in the initial pose, the swing, ``hold_s`` holding the final pose: one
   :meth:`~swingopt.stages.validate.control.ControlLoop.step` per control step (sense -> hook ->
   stabilise -> track -> actuate -> measure and judge), until the end or ``tail_s`` after the first failure;
3. :func:`~swingopt.stages.validate.summary.summarise`: the figures and the verdict.

A ``hook`` (:class:`~swingopt.stages.validate.live.ReferenceHook`) may replace the reference from the current
sample on while the run goes (the online stage); without one the run tracks the plan it is given.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from swingopt.robots.loader import SwingModel
from swingopt.stages.validate.control import ControlLoop
from swingopt.stages.validate.live import LiveReference, ReferenceHook, Splice
from swingopt.stages.validate.messages import BallRecord, Failure, FloorContact, Impact, RunSummary, SelfContact, Verdict
from swingopt.stages.validate.reference import Reference
from swingopt.stages.validate.settings import RunSpec
from swingopt.stages.validate.summary import POST_HIT_S, ball_record, summarise
from swingopt.stages.validate.world import open_world

__all__ = ["POST_HIT_S", "RunResult", "simulate"]


@dataclass
class RunResult:
    """What one run measured.

    Attributes:
        spec: the run's spec.
        verdict: success or the first failure.
        failures: every failure cause seen (first event of each).
        impacts: the joints the ball back-drove (``impact_overspeed``, not failures).
        arrays: per-step arrays of the swing (``t`` swing time [s] from 0, ``q`` (39), ``qd`` (33), ``tau`` applied
            (33), ``zmp``, ``zmp_ref``, ``zmp_target`` (2), ``foot_fz`` (2: left, right), ``sole_xy`` (2, 2),
            ``sole_yaw`` (2), ``toe_height``, ``heel_height`` (2), ``com`` (3), ``sweet_spot`` (3),
            ``sweet_spot_velocity`` (3), ``normal`` (3), ``normal_speed``, ``stab`` (33 reference offsets)).
        summary: the run's figures.
        self_contacts, non_sole_contacts: first contact of each pair / link, with its time.
        excluded_pairs: candidate self-collision pairs whose boxes already touch in a key pose of the plan.
        kept_pairs: the self-collision pairs PyBullet checks.
        ball: ball figures (or None).
        reference: the plan the run executed (the given one, or as the hook spliced it).
        splices: the hook's splices.
        wall_time_s: wall time of the control loop [s]; realtime_factor: simulated / wall seconds of that loop.
    """

    spec: RunSpec
    verdict: Verdict
    failures: list[Failure]
    impacts: list[Impact]
    arrays: dict[str, np.ndarray]
    summary: RunSummary
    self_contacts: list[SelfContact]
    non_sole_contacts: list[FloorContact]
    excluded_pairs: list[list[str]]
    kept_pairs: list[list[str]]
    ball: BallRecord | None
    reference: Reference
    splices: list[Splice]
    wall_time_s: float
    realtime_factor: float


def simulate(sm: SwingModel, ref: Reference, spec: RunSpec, hook: ReferenceHook | None = None) -> RunResult:
    """Run the swing of ``ref`` in PyBullet under ``spec`` and judge it.

    Args:
        sm: the swing model (URDF, kinematics, sole rectangles).
        ref: the whole plan at the control rate (its step must equal ``spec.sim.time_step_s``); not changed.
        spec: settings of the run.
        hook: called at the start of every control step with the measured state and the run's
            :class:`~swingopt.stages.validate.live.LiveReference`, which it may splice (None: the plan as given).
    """
    dt = spec.sim.time_step_s
    if abs(ref.time_step_s - dt) > 1e-12:
        raise ValueError(f"reference step {ref.time_step_s} s differs from the simulation step {dt} s")
    live = LiveReference(ref)
    with open_world(sm, live.reference, spec) as world, ControlLoop(sm, world, live, spec, hook) as loop:
        t0 = time.perf_counter()
        for step in range(loop.n_total):
            if loop.step(step):
                break
            world.sim.step()
        wall = time.perf_counter() - t0
        arrays = loop.rec.arrays()
        summary = summarise(loop, arrays, step + 1)
        m = loop.monitor
        ball = None if spec.ball is None else ball_record(spec.ball, loop.ball, live.reference, spec.ball_aim)
        return RunResult(
            spec=spec, verdict=m.verdict(), failures=list(m.failures), impacts=m.impacts, arrays=arrays, summary=summary,
            self_contacts=m.self_contacts, non_sole_contacts=m.non_sole_contacts, excluded_pairs=world.excluded_pairs,
            kept_pairs=world.kept_pairs, ball=ball,
            reference=live.reference, splices=live.splices, wall_time_s=wall,
            realtime_factor=((step + 1) * dt) / wall if wall > 0 else float("inf"),
        )
