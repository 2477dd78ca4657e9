"""Stage ``online``: the swing modified online for a drifting target, each case judged in PyBullet.

Reads ``offline.mcap`` (the spline, the soles, the assembled URDF), checks the input before anything is written
(a swing without a racket arm, t_end = t_h - ``online.stop_before_hit_s`` outside (0, t_h), Delta t not on the control
grid: one line naming the key or file, exit 2, no artefact), runs each method of ``online.methods`` on the single
case ``online.delta_r_m_s`` (the target path, every update, the executed run), then, with ``online.sweep.enabled``,
the bisections and the success map (:mod:`.sweep`), and writes ``online.mcap`` (:mod:`.artefact`). A failed case is
a result, not an error.
"""

from __future__ import annotations

from typing import Any

from swingopt.pipeline.artefacts import ArtefactWriter
from swingopt.pipeline.stage import StageContext
from swingopt.pipeline.threads import set_threads
from swingopt.robots.loader import build_swing_model
from swingopt.stages.offline.families.floor import check_floor_links
from swingopt.stages.online.artefact import write_online
from swingopt.stages.online.case import CaseOutcome, CaseSpec, load_world, run_case
from swingopt.stages.online.modifier import modifier_class
from swingopt.stages.online.schedule import update_period_samples
from swingopt.stages.online.sweep import run_sweep


def preflight(conf: Any) -> None:
    """Before any stage runs: every method exists, Delta t is on the control grid, the balance method's floor rows name
    links with collision boxes (naming the key)."""
    for name in conf.online.methods:
        modifier_class(name)
    update_period_samples(conf.online.update_period_s, conf.validate.time_step_s)
    if "balance" in conf.online.methods and conf.offline.floor_links:
        check_floor_links(build_swing_model(conf.robot), list(conf.offline.floor_links))


def run(ctx: StageContext, out: ArtefactWriter) -> None:
    """The single case of every method, the sweep if enabled, and the artefact."""
    conf, log = ctx.conf, ctx.log
    set_threads(conf.torch_threads)  # torch and numpy's BLAS, per job: workers are reused
    world = load_world(conf, ctx.inputs["offline"])  # bad input raises here, before anything is written
    on, plan = conf.online, world.plan
    log.info("online: t_h = %.4f s, t_end = %.4f s (t_h - %.3f s), %d updates every %.3f s, r_0 = %s, %s reference update",
             plan.hit_time_s, world.schedule.last_update_s, on.stop_before_hit_s, len(world.schedule.samples), on.update_period_s,
             [round(float(x), 4) for x in plan.hit_position], on.reference_update)
    singles: dict[str, CaseOutcome] = {}
    for method in on.methods:
        outcome = run_case(world, CaseSpec(method, (float(on.delta_r_m_s[0]), float(on.delta_r_m_s[1])), "single", None), keep_run=True)
        singles[method] = outcome
        m = outcome.message
        log.info("online [%s] dr = %s m/s: %s%s; hit error %s, speed at t_h %s; %d updates (%d flagged), IK+QP p99 %.2f ms, "
                 "update p99 %.2f ms",
                 method, list(on.delta_r_m_s), m.status.upper(), "" if m.success else f" ({m.cause}: {m.detail})",
                 "-" if m.hit_error_m is None else f"{100 * m.hit_error_m:.1f} cm",
                 "-" if m.speed_at_hit_m_s is None else f"{m.speed_at_hit_m_s:.2f} m/s", m.updates, m.updates_flagged,
                 1e3 * m.latency.ik_qp_p99_s, 1e3 * m.latency.total_p99_s)
    sweeps = {}
    if on.sweep.enabled:
        sweeps = run_sweep(conf, ctx.inputs["offline"], world.sensitivities, world.schedule.last_update_s)
        for method, sw in sweeps.items():
            rates = ", ".join(f"{b.direction} {b.largest_success_m_s:.2f}" for b in sw.bisections)
            cells = sum(c.success for c in sw.map_cases)
            log.info("online [%s] sweep: largest feasible rates %s m/s; map %d of %d cells succeed (%.0f s, %d jobs)", method,
                     rates or "-", cells, len(sw.map_cases), sw.wall_time_s, sw.n_jobs)
    write_online(out, world, singles, sweeps)
