"""Section renderer for the ``patterns`` stage: the grid, its map and the table of patterns, from ``patterns.mcap`` alone.

* the grid: cell size and where it came from (config or a measured online sweep) beside the paper's 0.05 x 0.17 m,
  the base swing, the solve order and the timing (patterns per minute);
* the pattern map: every cell on the hitting plane coloured by its status, with its planned speed at t_h
  (:func:`~swingopt.reports.sections.accuracy.pattern_map_figure`, shared with the accuracy report);
* the table: per pattern its target, key-pose IK, source (offline, cold, warm from which cell), speed, tightest
  margin, solve time and PyBullet verdict.

A missing or malformed channel gives a note instead of an exception.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from swingopt.reports.figures import figure_html
from swingopt.reports.sections import Section
from swingopt.reports.sections.accuracy import pattern_map_figure
from swingopt.reports.sections.generic import guarded, html_table, missing_note, num
from swingopt.stages.patterns.messages import GRID_TOPIC, PATTERN_TOPIC, Pattern, PatternGridMessage

if TYPE_CHECKING:
    from swingopt.pipeline.artefacts import Artefact


def _grid_html(g: PatternGridMessage, patterns: list[Pattern]) -> str:
    ok = sum(p.success for p in patterns)
    source = (
        "patterns.cell_m"
        if g.cell_source == "config"
        else (
            f"online.mcap ({g.cell_from_method}): 2 x min rate x t_end, rates {g.online_rates_m_s} m/s, "
            f"t_end {num(g.online_last_update_s)} s"
        )
    )
    rows = [
        (
            "cells",
            f"{g.shape[0]} x {g.shape[1]} of {g.cell_m[0]:.3f} x {g.cell_m[1]:.3f} m (paper {g.paper_cell_m[0]} x {g.paper_cell_m[1]} m)",
        ),
        ("cell from", source),
        ("r_0 (base swing's sweet spot at t_h)", ", ".join(f"{x:.4f}" for x in g.origin_m) + " m"),
        ("base swing", f"{g.offline_preset}: {g.base_speed_at_hit_m_s:.2f} m/s at t_h = {g.base_hit_time_s:.3f} s"),
        ("patterns", f"{ok} of {len(patterns)} solved and validated"),
        ("start", f"warm from the nearest solved cell ({g.warm_solver})" if g.warm_start else "cold (minimum-jerk start)"),
        (
            "time",
            f"{g.wall_time_s / 60:.1f} min wall, {g.patterns_per_minute:.2f} patterns per minute, {g.n_jobs} jobs; "
            f"solves {g.solve_time_s / 60:.1f} min in all",
        ),
    ]
    return html_table(["", ""], rows, cls="data kv")


def _table_html(patterns: list[Pattern]) -> str:
    rows = []
    for p in patterns:
        v = p.validation
        worst = min(p.margins, key=lambda m: m.worst_margin / max(m.tolerance, 1e-12), default=None)
        rows.append(
            [
                p.index,
                f"({p.ix}, {p.iz})",
                f"[{p.offset_m[0]:+.3f}, {p.offset_m[1]:+.3f}]",
                p.status,
                p.cause or "-",
                f"{p.hit_pose.status} ({p.hit_pose.iterations})",
                p.source + ("" if p.start_from is None else f" from #{p.start_from}"),
                num(p.hit_time_s, ".3f"),
                num(p.speed_at_hit_m_s, ".2f"),
                "-" if worst is None else f"{worst.name} {worst.worst_margin:.2e}",
                num(p.solve_time_s, ".0f", "s"),
                "-" if v is None else ("SUCCESS" if v.verdict.success else f"{v.verdict.cause} at {num(v.verdict.time_s, '.3f')} s"),
                "-" if v is None else num(v.speed_at_hit_m_s, ".2f"),
                "-" if v is None or v.target_error_m is None else num(100 * v.target_error_m, ".1f", "cm"),
            ]
        )
    return html_table(
        [
            "#",
            "cell",
            "offset [x, z] m",
            "status",
            "cause",
            "IK (iterations)",
            "source",
            "t_h [s]",
            "speed at t_h [m/s]",
            "tightest margin",
            "solve",
            "PyBullet",
            "sim speed [m/s]",
            "sim sweet spot to target",
        ],
        rows,
    )


def _body(art: Artefact) -> str:
    grids = [m for _, m in art.read(GRID_TOPIC, PatternGridMessage)] if GRID_TOPIC in art.channels else []
    patterns = [m for _, m in art.read(PATTERN_TOPIC, Pattern)] if PATTERN_TOPIC in art.channels else []
    if not grids:
        return missing_note(GRID_TOPIC)
    g = grids[0]
    return (
        _grid_html(g, patterns)
        + figure_html(pattern_map_figure(g, patterns))
        + ("<h3>Patterns</h3>" + _table_html(patterns) if patterns else missing_note(PATTERN_TOPIC))
    )


def render_patterns(art: Artefact) -> Section:
    """The ``patterns`` section."""
    return Section(
        "patterns", "Patterns: the grid of precomputed swings (Sec. V)", guarded(GRID_TOPIC, lambda: _body(art), "swingopt.PatternGrid")
    )
