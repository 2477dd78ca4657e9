"""The work of stage ``patterns`` (declared in :mod:`swingopt.stages.patterns`): the grid, cell by cell, wave by wave.

:func:`run`: the base swing and the cell size (:func:`grid_of`), then the cells in waves from the centre
(:meth:`~swingopt.stages.patterns.grid.PatternGrid.waves`): every cell of a wave starts from the nearest cell
already solved (``patterns.warm_start``; cold otherwise), the cells of one wave run in parallel (joblib,
``patterns.n_jobs``), a tqdm bar counts the patterns. Then ``patterns.mcap``: the grid, one ``Pattern`` per cell
whatever became of it, and the index table as a Parquet attachment.

Bad input stops the stage before anything is written, naming the key: a cell size that is not positive, an even
or zero cell count (the schema), an unknown ``patterns.warm_solver``, a ``patterns.cell_from`` that is not an online
artefact with a sweep, or whose worst-case rate is 0.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from joblib import Parallel, delayed
from tqdm import tqdm

from swingopt.pipeline.artefacts import ArtefactWriter
from swingopt.pipeline.errors import ConfigError
from swingopt.pipeline.stage import StageContext
from swingopt.pipeline.threads import set_threads
from swingopt.stages.keypose.messages import SupportPolygon
from swingopt.stages.offline.backends import backend_names
from swingopt.stages.offline.messages import SUPPORT_TOPIC as OFFLINE_SUPPORT_TOPIC
from swingopt.stages.patterns import checkpoint
from swingopt.stages.patterns.base import BaseSwing, read_base
from swingopt.stages.patterns.cell import CellOutcome, run_cell
from swingopt.stages.patterns.cell_size import PAPER_CELL_M, CellSource, cell_from_config, cell_from_online
from swingopt.stages.patterns.grid import PatternGrid
from swingopt.stages.patterns.messages import (
    CHANNELS,
    GRID_TOPIC,
    INDEX_ATTACHMENT,
    PATTERN_TOPIC,
    SUPPORT_TOPIC,
    Pattern,
    PatternGridMessage,
)
from swingopt.stages.patterns.rows import index_table, parquet_bytes
from swingopt.stages.patterns.solve import Start


def preflight(conf: Any) -> None:
    """Before any stage runs: the warm solver is an installed offline backend; the online artefact gives a cell."""
    pc = conf.patterns
    if pc.warm_solver not in backend_names():
        raise ConfigError("patterns.warm_solver", pc.warm_solver, backend_names())
    if pc.cell_from is not None:
        cell_from_online(pc.cell_from, pc.cell_from_method)


def grid_of(conf: Any, base: BaseSwing) -> tuple[PatternGrid, CellSource]:
    """The grid around the base swing's hitting point, with its cell size and where it came from."""
    pc = conf.patterns
    source = cell_from_config(pc.cell_m) if pc.cell_from is None else cell_from_online(pc.cell_from, pc.cell_from_method)
    shape = (int(pc.shape[0]), int(pc.shape[1]))
    return PatternGrid(base.hit.position, base.hit.normal, source.cell_m, shape), source


def _cells(
    conf: Any,
    keypose: str,
    grid: PatternGrid,
    hit_start: np.ndarray,
    todo: list[tuple[int, Start | None, BaseSwing | None]],
    log_dir: Path,
) -> Iterator[CellOutcome]:
    """The outcomes of one wave's cells as they finish (in this process when ``patterns.n_jobs`` is 1 or the wave has one cell)."""
    n_jobs, q = min(conf.patterns.n_jobs, len(todo)), hit_start
    if n_jobs == 1:
        yield from (run_cell(conf, keypose, grid, q, i, s, b, log_dir) for i, s, b in todo)
        return
    yield from Parallel(n_jobs=n_jobs, return_as="generator_unordered")(
        delayed(run_cell)(conf, keypose, grid, q, i, s, b, log_dir) for i, s, b in todo
    )


def _place(grid: PatternGrid, index: int) -> tuple[int, int]:
    """A cell's place in cells from the centre."""
    ix, iz = grid.cell(index)
    return ix - grid.shape[0] // 2, iz - grid.shape[1] // 2


def _log_cell(log, p: Pattern, note: str = "") -> None:
    log.info(
        "patterns: cell %d (%d, %d) at [%+.3f, %+.3f] m: %s%s, %s %s, %.0f s%s",
        p.index,
        p.ix,
        p.iz,
        *p.offset_m,
        p.status.upper(),
        "" if p.cause is None else f" ({p.cause})",
        p.source,
        "" if p.start_from is None else f"from {p.start_from}",
        p.solve_time_s,
        note,
    )


def solve_grid(
    conf: Any, keypose: str, grid: PatternGrid, base: BaseSwing, log, folder: Path, digests: dict[str, str]
) -> dict[int, Pattern]:
    """Every cell's pattern, wave by wave (module docstring); a cell finished by an earlier, killed run of the same inputs
    and config is taken from ``folder`` (:mod:`.checkpoint`), every other one is written there as it finishes."""
    pc = conf.patterns
    patterns: dict[int, Pattern] = {}
    starts: dict[int, Start] = {}
    with tqdm(total=grid.size, desc="patterns", unit="pattern", disable=not pc.progress) as bar:
        for wave in grid.waves():
            todo, keys = [], {}
            for i in wave:
                nearest = grid.nearest(i, list(starts)) if pc.warm_start else None
                keys[i] = checkpoint.cell_key(
                    conf, digests, _place(grid, i), None if nearest is None or i == grid.centre_index else _place(grid, nearest)
                )
                done = None if conf.force else checkpoint.load(folder, _place(grid, i), keys[i])
                if done is not None:
                    ix, iz = grid.cell(i)  # this grid's indices (the cell may come from a smaller grid)
                    done = replace(done, index=i, ix=ix, iz=iz, start_from=None if done.start_from is None else nearest)
                    patterns[i] = done
                    if done.spline is not None:
                        starts[i] = Start(i, done.spline, done.exchange)
                    _log_cell(log, done, " (finished by an earlier run: patterns.cells/)")
                    bar.update(1)
                    continue
                todo.append((i, None if nearest is None else starts[nearest], base if i == grid.centre_index else None))
            for outcome in _cells(conf, keypose, grid, base.hit.q, todo, folder) if todo else ():
                p = outcome.pattern
                patterns[p.index] = p
                checkpoint.save(folder, _place(grid, p.index), keys[p.index], p)
                if outcome.start is not None:
                    starts[p.index] = outcome.start
                _log_cell(log, p)
                bar.update(1)
    return patterns


def grid_message(
    grid: PatternGrid, source: CellSource, base: BaseSwing, conf: Any, patterns: dict[int, Pattern], wall_s: float
) -> PatternGridMessage:
    """The ``/patterns/grid`` message."""
    solved = [p for p in patterns.values() if p.source != "offline"]
    return PatternGridMessage(
        origin_m=grid.origin.tolist(),
        normal=grid.normal.tolist(),
        cell_m=list(grid.cell_m),
        shape=list(grid.shape),
        cell_source=source.source,
        cell_from=source.path,
        cell_from_sha256=source.content_sha256,
        cell_from_method=source.method,
        online_rates_m_s=source.rates_m_s,
        online_last_update_s=source.last_update_s,
        paper_cell_m=list(PAPER_CELL_M),
        base_hit_time_s=base.hit.hit_time_s,
        base_speed_at_hit_m_s=base.hit.speed_m_s,
        offline_preset=base.preset,
        warm_start=bool(conf.patterns.warm_start),
        warm_solver=str(conf.patterns.warm_solver),
        waves=grid.waves(),
        wall_time_s=wall_s,
        solve_time_s=float(sum(p.solve_time_s for p in solved)),
        n_jobs=int(conf.patterns.n_jobs),
        patterns_per_minute=60.0 * sum(p.usable for p in solved) / wall_s if wall_s > 0 else 0.0,
    )


def run(ctx: StageContext, out: ArtefactWriter) -> None:
    """The grid and ``patterns.mcap`` (module docstring)."""
    conf, log = ctx.conf, ctx.log
    set_threads(conf.torch_threads)  # torch and numpy's BLAS, per job: workers are reused
    off = ctx.artefact("offline")
    _, base = read_base(off, conf.robot)
    grid, source = grid_of(conf, base)  # bad input raises here, before anything is written
    log.info(
        "patterns: %d x %d cells of %.3f x %.3f m (%s) around r_0 = %s; base swing %.2f m/s at t_h = %.3f s",
        *grid.shape,
        *grid.cell_m,
        source.source,
        np.round(grid.origin, 4).tolist(),
        base.hit.speed_m_s,
        base.hit.hit_time_s,
    )
    t0 = time.perf_counter()
    digests = {name: ctx.artefact(name).provenance.content_sha256 for name in ("keypose", "offline")}
    folder = checkpoint.cells_dir(ctx.run_dir)
    patterns = solve_grid(conf, str(ctx.inputs["keypose"]), grid, base, log, folder, digests)
    wall = time.perf_counter() - t0
    msg = grid_message(grid, source, base, conf, patterns, wall)
    ok = sum(p.success for p in patterns.values())
    log.info(
        "patterns: %d of %d succeed; %.1f min, %.2f patterns per minute (%d jobs)",
        ok,
        grid.size,
        wall / 60,
        msg.patterns_per_minute,
        msg.n_jobs,
    )
    for topic, cls in CHANNELS.items():
        out.add_channel(topic, cls)
    out.write(GRID_TOPIC, msg, 0)
    for i in sorted(patterns):
        out.write(PATTERN_TOPIC, patterns[i], i)
    out.write(SUPPORT_TOPIC, off.read_first(OFFLINE_SUPPORT_TOPIC, SupportPolygon), 0)
    out.attach(INDEX_ATTACHMENT, parquet_bytes(index_table(list(patterns.values()))), "application/vnd.apache.parquet")
    out.attach("robot.urdf", base.urdf.encode(), "application/xml")
    checkpoint.remove(folder)
