"""The work of stage ``accuracy`` (declared in :mod:`swingopt.stages.accuracy`): the Monte Carlo over the prediction error.

:func:`run`: the pattern library (``patterns.mcap``), the lead times checked against its t_h, the draws
(:mod:`.sampling`: the same for every method), each draw's pattern picked from its prediction at t = 0
(:meth:`~swingopt.stages.patterns.library.PatternLibrary.select`), the runs grouped by pattern into joblib tasks
(``accuracy.chunk_runs`` each: a task builds its pattern's world once, then runs its draws, every run with its own
PyBullet client), a tqdm bar over the runs, then the analysis (:mod:`.analysis`) and ``accuracy.mcap``.

Bad input stops the stage before anything is written, naming the key: a negative count (the schema), a lead time
outside (0, t_h) of the library's swings, t_end = t_h - ``online.stop_before_hit_s`` outside (0, t_h), a library with
no usable pattern.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from joblib import Parallel, delayed
from tqdm import tqdm

from swingopt.pipeline.artefacts import ArtefactWriter, read_artefact
from swingopt.pipeline.errors import ArtefactError, ConfigError
from swingopt.pipeline.stage import StageContext
from swingopt.pipeline.threads import set_threads
from swingopt.robots.loader import build_swing_model
from swingopt.stages.accuracy.analysis import method_accuracy
from swingopt.stages.accuracy.case import run_draw
from swingopt.stages.accuracy.messages import CHANNELS, RUNS_TOPIC, SUMMARY_TOPIC, AccuracyRun, AccuracySummary
from swingopt.stages.accuracy.sampling import Draw, draws
from swingopt.stages.accuracy.world import pattern_world
from swingopt.stages.keypose.messages import SupportPolygon
from swingopt.stages.online.modifier import modifier_class
from swingopt.stages.online.schedule import make_schedule, update_period_samples
from swingopt.stages.patterns.cell_size import PAPER_CELL_M
from swingopt.stages.patterns.grid import PatternGrid
from swingopt.stages.patterns.library import PatternLibrary, Selection
from swingopt.stages.patterns.messages import SUPPORT_TOPIC
from swingopt.stages.validate.reference import sole_poses

Case = tuple[str, Draw, Selection]
"""One run to do: the method, the draw, the pattern it picked."""


def check_times(conf: Any, hit_time_s: float) -> None:
    """Every lead time in (0, t_h), and t_end in (0, t_h) (naming the key).

    Raises:
        ConfigError: ``accuracy.lead_time_s`` or an ``accuracy.lead_times_s`` entry not below t_h; or the online schedule's keys.
    """
    ac = conf.accuracy
    for key, value in [("accuracy.lead_time_s", ac.lead_time_s)] + [
        (f"accuracy.lead_times_s[{i}]", t) for i, t in enumerate(ac.lead_times_s)
    ]:
        if not 0.0 < value < hit_time_s:
            raise ConfigError(key, value, f"a lead time in (0, t_h) = (0, {hit_time_s:.4f}) s of the pattern library's base swing")
    make_schedule(hit_time_s, conf.online.stop_before_hit_s, conf.online.update_period_s, conf.validate.time_step_s)


def preflight(conf: Any) -> None:
    """Before any stage runs: the methods exist, Delta t is on the control grid, and with a given patterns (or offline)
    artefact the lead times lie before its t_h."""
    for name in conf.accuracy.methods:
        modifier_class(name, "accuracy.methods")
    update_period_samples(conf.online.update_period_s, conf.validate.time_step_s)
    given = conf.inputs.given()
    if "patterns" in given:
        check_times(conf, PatternLibrary.read(read_artefact(Path(given["patterns"]), expected_stage="patterns")).message.base_hit_time_s)


def cases_of(conf: Any, library: PatternLibrary) -> list[Case]:
    """Every run: each draw with each method, with the pattern its prediction picks."""
    out = []
    for d in draws(conf.accuracy, library.grid.cell_m):
        sel = library.select(d.truth + d.error)
        out += [(m, d, sel) for m in conf.accuracy.methods]
    return out


def tasks_of(cases: list[Case], chunk: int) -> list[list[Case]]:
    """The runs grouped by pattern, in chunks of at most ``chunk`` (largest first, for an even load)."""
    by_pattern: dict[int, list[Case]] = {}
    for c in cases:
        by_pattern.setdefault(c[2].index, []).append(c)
    chunks = [group[i : i + chunk] for group in by_pattern.values() for i in range(0, len(group), chunk)]
    return sorted(chunks, key=len, reverse=True)


def task_world(conf: Any, urdf: str, support: SupportPolygon, library: PatternLibrary, cases: list[Case]):
    """The online world of a task's pattern (every case of a task picked the same one)."""
    set_threads(conf.torch_threads)  # torch and numpy's BLAS, per job: workers are reused
    sm = build_swing_model(conf.robot, urdf=urdf)
    pattern = library.patterns[cases[0][2].index]
    assert pattern.spline is not None  # select() picks usable patterns only
    return pattern_world(conf, sm, pattern.spline, sole_poses(support, sm), library.message.offline_preset)


def run_task(conf: Any, urdf: str, support: SupportPolygon, library: PatternLibrary, cases: list[Case]) -> list[AccuracyRun]:
    """One task in a worker: its pattern's world, then its runs."""
    world = task_world(conf, urdf, support, library, cases)
    return [run_draw(world, library.grid, m, d, sel, conf.accuracy) for m, d, sel in cases]


def _parallel(
    conf: Any, urdf: str, support: SupportPolygon, library: PatternLibrary, tasks: list[list[Case]]
) -> Iterator[list[AccuracyRun]]:
    """The runs as they finish: one by one in this process (``accuracy.n_jobs`` 1 or one task), else task by task."""
    if conf.accuracy.n_jobs == 1 or len(tasks) == 1:
        for t in tasks:
            world = task_world(conf, urdf, support, library, t)
            yield from ([run_draw(world, library.grid, m, d, sel, conf.accuracy)] for m, d, sel in t)
        return
    yield from Parallel(n_jobs=conf.accuracy.n_jobs, return_as="generator_unordered")(
        delayed(run_task)(conf, urdf, support, library, t) for t in tasks
    )


def summarise(conf: Any, library: PatternLibrary, runs: list[AccuracyRun], wall_s: float) -> AccuracySummary:
    """The ``/accuracy/summary`` message."""
    ac, grid = conf.accuracy, library.grid
    methods = [
        method_accuracy(
            m, [r for r in runs if r.method == m], grid.cell_m, PAPER_CELL_M, ac, float(sum(r.wall_time_s for r in runs if r.method == m))
        )
        for m in ac.methods
    ]
    sched = make_schedule(
        library.message.base_hit_time_s, conf.online.stop_before_hit_s, conf.online.update_period_s, conf.validate.time_step_s
    )
    return AccuracySummary(
        methods=methods,
        cell_m=list(grid.cell_m),
        paper_cell_m=list(PAPER_CELL_M),
        hit_time_s=library.message.base_hit_time_s,
        last_update_s=sched.last_update_s,
        patterns_usable=len(library.usable()),
        runs=len(runs),
        wall_time_s=wall_s,
        n_jobs=int(ac.n_jobs),
        settings={k: getattr(ac, k) for k in ac.__dataclass_fields__},
    )


def run(ctx: StageContext, out: ArtefactWriter) -> None:
    """The Monte Carlo and ``accuracy.mcap`` (module docstring)."""
    conf, log = ctx.conf, ctx.log
    art = ctx.artefact("patterns")
    library = PatternLibrary.read(art)
    check_times(conf, library.message.base_hit_time_s)  # bad input raises here, before anything is written
    if not library.usable():
        raise ArtefactError(art.path, "no pattern of the grid is usable (every IK, solve or validation failed): nothing to select")
    cases = cases_of(conf, library)
    tasks = tasks_of(cases, conf.accuracy.chunk_runs)
    log.info(
        "accuracy: %d runs (%s) over %d patterns in %d tasks, %d jobs",
        len(cases),
        ", ".join(conf.accuracy.methods),
        len({c[2].index for c in cases}),
        len(tasks),
        conf.accuracy.n_jobs,
    )
    urdf, support = art.attachment("robot.urdf").decode(), art.read_first(SUPPORT_TOPIC, SupportPolygon)
    t0, runs = time.perf_counter(), []
    with tqdm(total=len(cases), desc="accuracy", unit="run", disable=not conf.accuracy.progress) as bar:
        for done in _parallel(conf, urdf, support, library, tasks):
            runs += done
            bar.update(len(done))
    wall = time.perf_counter() - t0
    runs.sort(key=lambda r: (r.method, r.set, r.lead_time_s, r.number))
    summary = summarise(conf, library, runs, wall)
    for m in summary.methods:
        log.info(
            "accuracy [%s]: %d of %d runs succeed; required accuracy %s m (paper %s m)",
            m.method,
            m.successes,
            m.runs,
            "-" if m.required_accuracy_m is None else np.round(m.required_accuracy_m, 3).tolist(),
            list(PAPER_CELL_M),
        )
    log.info("accuracy: %d runs in %.1f min (%d jobs)", len(runs), wall / 60, conf.accuracy.n_jobs)
    for topic, cls in CHANNELS.items():
        out.add_channel(topic, cls)
    out.write(SUMMARY_TOPIC, summary, 0)
    for i, r in enumerate(runs):
        out.write(RUNS_TOPIC, r, i)


__all__ = ["PatternGrid", "check_times", "preflight", "run"]
