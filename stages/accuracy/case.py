"""One Monte Carlo run: the chosen pattern's swing, the online modification following the converging prediction,
the ball coming to the true target, and the judgement.

The run is the online stage's case with two changes the Monte Carlo needs, both through the validate run's own
settings: the target path is :class:`~swingopt.stages.accuracy.target.ConvergingTarget` (not a constant rate), and
the ball is aimed at the true target (:class:`~swingopt.stages.validate.settings.BallAim`; the online stage's run aims
it at the plan as it is at the launch). The rest is theirs: a fresh method object and :class:`OnlineHook` per run
(the update schedule of ``online.*``, the exact or first-order reference update), the validate stage's
:func:`~swingopt.stages.validate.run.simulate` with a fresh PyBullet client.

Shortened to what the verdict needs (``accuracy.after_hit_s``): the reference ends at t_h + after_hit_s and nothing is
held after it, and a run stops ``validate.tail_s`` after its first failure (no least end time): a failure before the
hit already decides the run.

Judgement (``accuracy.criterion``): the validator's success (no fall, slip, self-collision, overspeed, saturation,
tracking error at t_h ...) and the ball touching the racket; with ``sweet_spot`` also the simulated sweet spot at t_h
within ``online.hit_tolerance_m`` of the true target.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from swingopt.stages.accuracy.messages import AccuracyRun
from swingopt.stages.accuracy.sampling import Draw
from swingopt.stages.accuracy.target import ConvergingTarget
from swingopt.stages.online.case import CaseWorld
from swingopt.stages.online.hook import OnlineHook, ReferenceUpdate
from swingopt.stages.online.linear import ExactReference, FirstOrderReference, RecentredReference
from swingopt.stages.online.modifier import ModifierContext, make_modifier
from swingopt.stages.patterns.grid import PatternGrid
from swingopt.stages.patterns.library import Selection
from swingopt.stages.validate.run import RunResult, simulate
from swingopt.stages.validate.settings import BallAim


def case_reference(world: CaseWorld) -> ReferenceUpdate:
    """The run's reference update: the world's, or a fresh re-centred one of the first-order model (per-run state)."""
    reference = world.reference
    if not isinstance(reference, FirstOrderReference):
        return reference
    latency = int(round(world.conf.online.exact_latency_s / world.physics.time_step_s))
    return RecentredReference(reference, ExactReference(world.plan, world.physics.builder), latency, int(1.5 * latency))


def run_modified(
    world: CaseWorld, method: str, path: ConvergingTarget, after_hit_s: float | None, label: str
) -> tuple[RunResult, OnlineHook]:
    """The PyBullet run of ``world``'s swing with ``method`` following ``path`` and the ball coming to ``path.truth``."""
    plan, phys = world.plan, world.physics
    whole = phys.reference
    stop = len(whole.t) if after_hit_s is None else min(len(whole.t), whole.index(whole.hit_time_s + after_hit_s) + 1)
    modifier = make_modifier(method, ModifierContext(plan, world.sm, world.conf, world.soles))
    hook = OnlineHook(plan, modifier, path, world.schedule, case_reference(world), stop)
    aim = BallAim(tuple(float(v) for v in path.truth), tuple(float(v) for v in plan.hit_normal))  # type: ignore[arg-type]
    spec = replace(phys.spec, label=label, ball=phys.ball, ball_aim=aim, min_end_s=None)
    if after_hit_s is not None:
        spec = replace(spec, hold_s=0.0)
    return simulate(world.sm, whole if stop == len(whole.t) else whole.window(0, stop), spec, hook), hook


def judge(
    res: RunResult, hook: OnlineHook, truth: np.ndarray, criterion: str, tolerance_m: float
) -> tuple[str, str | None, str, float | None]:
    """Status, cause, detail and the sweet spot's error at t_h against the truth (module docstring)."""
    t = res.arrays.get("t")
    hit_err = None
    if t is not None and len(t) and res.summary.reached_hit:
        k = int(np.argmin(np.abs(t - res.reference.hit_time_s)))
        hit_err = float(np.linalg.norm(res.arrays["sweet_spot"][k] - truth))
    flagged = [r for r in hook.records if r.result.flagged]
    first = None if not flagged else flagged[0].result.status
    ball_hit = res.ball is not None and res.ball.hit
    if not res.verdict.success:
        return "validator", res.verdict.cause, res.verdict.detail, hit_err
    if not ball_hit:
        return "ball_miss", first or "ball_miss", f"the ball missed the racket (sweet spot {_cm(hit_err)} from the truth at t_h)", hit_err
    if criterion == "sweet_spot" and (hit_err is None or hit_err > tolerance_m):
        return (
            "hit_error",
            first or "hit_error",
            f"sweet spot {_cm(hit_err)} from the truth at t_h (tolerance {100 * tolerance_m:.0f} cm)",
            hit_err,
        )
    return "success", None, res.verdict.detail, hit_err


def _cm(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.1f} cm"


def run_draw(world: CaseWorld, grid: PatternGrid, method: str, draw: Draw, sel: Selection, ac) -> AccuracyRun:
    """One Monte Carlo run of ``draw`` with ``method`` on the pattern of ``sel`` (``world`` is that pattern's)."""
    t0 = time.perf_counter()
    truth = grid.origin + np.array([draw.truth[0], 0.0, draw.truth[1]])
    path = ConvergingTarget(truth, np.array([draw.error[0], 0.0, draw.error[1]]), world.plan.hit_time_s - draw.lead_time_s)
    res, hook = run_modified(world, method, path, ac.after_hit_s, f"accuracy {method} {draw.set} #{draw.number}")
    status, cause, detail, hit_err = judge(res, hook, truth, ac.criterion, world.conf.online.hit_tolerance_m)
    recs = hook.records
    flagged = [r for r in recs if r.result.flagged]
    final = recs[-1].result.planned.speed if recs else world.plan.hit_state(world.plan.arm_ctrl).speed
    return AccuracyRun(
        method=method,
        set=draw.set,
        number=draw.number,
        lead_time_s=draw.lead_time_s,
        truth_m=draw.truth.tolist(),
        error_m=draw.error.tolist(),
        pattern=sel.index,
        cell=sel.cell,
        inside=sel.inside,
        fallback=sel.fallback,
        truth_in_cell=grid.in_cell(draw.truth, grid.cell_of(draw.truth)[0]).tolist(),
        success=status == "success",
        status=status,
        cause=cause,
        detail=detail,
        verdict=res.verdict,
        hit_error_m=hit_err,
        ball_hit=bool(res.ball is not None and res.ball.hit),
        ball_exit_speed_m_s=None if res.ball is None else res.ball.exit_speed_m_s,
        speed_at_hit_m_s=res.summary.speed_at_hit_m_s,
        planned_speed_at_hit_m_s=float(final),
        updates=len(recs),
        updates_flagged=len(flagged),
        first_flag=None if not flagged else f"{flagged[0].result.status} at t_c = {flagged[0].current_time_s:.3f} s",
        simulated_s=res.summary.simulated_s,
        wall_time_s=time.perf_counter() - t0,
    )
