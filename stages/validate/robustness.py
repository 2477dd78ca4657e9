"""Robustness figures: the swing re-run under perturbations, each run judged like the nominal one.

One run per value of ``validate.robustness`` (the rest of the run as configured):

* ``mass``: every link mass and inertia scaled (the controller keeps the plan's model);
* ``friction``: floor friction mu;
* ``delay``: actuation delay (the torque computed at step k acts at step k + d; the first d steps act the standing
  command, the initial pose's feed-forward torques, as for a robot already standing under control);
* ``push``: a lateral (+y, world) force on the root link for ``push_duration_s`` from t_h.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

from swingopt.stages.validate.config import RobustnessConf
from swingopt.stages.validate.messages import FamilyCount, RobustnessRow, RobustnessTable
from swingopt.stages.validate.run import RunResult, simulate
from swingopt.stages.validate.settings import Push, RunSpec

log = logging.getLogger("swingopt")


@dataclass(frozen=True)
class Case:
    """One perturbation: family (``mass``, ``friction``, ``delay``, ``push``), its value and unit, the run spec."""

    family: str
    value: float
    unit: str
    spec: RunSpec


def cases(conf: RobustnessConf, base: RunSpec) -> list[Case]:
    """The perturbed specs of ``conf`` around ``base``."""
    out = []
    for m in conf.mass_scales:
        out.append(Case("mass", m, "x", replace(base, sim=replace(base.sim, mass_scale=m), label=f"mass x{m:g}")))
    for mu in conf.friction_mus:
        out.append(Case("friction", mu, "mu", replace(base, sim=replace(base.sim, friction_mu=mu), label=f"mu {mu:g}")))
    for d in conf.delays_s:
        out.append(Case("delay", d * 1000, "ms", replace(base, delay_s=d, label=f"delay {d * 1000:g} ms")))
    for f in conf.push_forces_n:
        push = Push((0.0, f, 0.0), None, conf.push_duration_s)
        out.append(Case("push", f, "N", replace(base, push=push, label=f"push {f:g} N")))
    return out


def run_cases(sm, ref, conf: RobustnessConf, base: RunSpec) -> list[tuple[Case, RunResult]]:
    """Run every case (sequentially: each opens its own PyBullet client); logs one line per run."""
    todo = cases(conf, base)
    out = []
    for i, case in enumerate(todo, 1):
        res = simulate(sm, ref, replace(case.spec, progress_every_s=0.0))
        v = res.verdict
        log.info("validate robustness %d/%d [%s]: %s", i, len(todo), case.spec.label,
                 "success" if v.success else f"{v.cause} at {v.time_s:.3f} s ({v.detail})")
        out.append((case, res))
    return out


def table(results: list[tuple[Case, RunResult]]) -> RobustnessTable:
    """Rows (one per run) and the success count per family."""
    rows = [RobustnessRow(family=c.family, value=c.value, unit=c.unit, label=c.spec.label, success=r.verdict.success,
                          cause=r.verdict.cause, time_s=r.verdict.time_s, detail=r.verdict.detail,
                          speed_at_hit_m_s=r.summary.speed_at_hit_m_s, max_slip_m=max(r.summary.max_slip_m.values()),
                          min_zmp_margin_m=r.summary.min_zmp_margin_m) for c, r in results]
    families: dict[str, FamilyCount] = {}
    for row in rows:
        f = families.get(row.family, FamilyCount(0, 0))
        families[row.family] = FamilyCount(f.runs + 1, f.successes + int(row.success))
    return RobustnessTable(rows=rows, families=families, runs=len(rows), successes=sum(r.success for r in rows))
