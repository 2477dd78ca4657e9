"""Report section of a sweep's ``aggregate.mcap`` (``swingopt-aggregate``): the jobs, their status, the table."""

from __future__ import annotations

from collections import Counter
from typing import TYPE_CHECKING

from swingopt.pipeline.aggregate import STAGE, TABLE_TOPIC, AggregateTable
from swingopt.reports.sections import Section
from swingopt.reports.sections.generic import esc, html_table

if TYPE_CHECKING:
    from swingopt.pipeline.artefacts import Artefact

MAX_ROWS = 400
"""Rows shown in the page (the Parquet attachment holds them all)."""


def render_aggregate(art: Artefact) -> Section:
    """Status counts, the failed jobs with their error line, and the table (first :data:`MAX_ROWS` rows)."""
    t = art.read_first(TABLE_TOPIC, AggregateTable)
    counts = Counter(str(r.get("status")) for r in t.rows)
    failed = [r for r in t.rows if r.get("status") != "ok"]
    parts = [f"<p>{t.jobs} jobs in <code>{esc(t.sweep_dir)}</code>: {len(t.rows)} rows; "
             + ", ".join(f"{esc(k)} {v}" for k, v in sorted(counts.items())) + ". The full table is the attachment "
             "<code>aggregate.parquet</code> (<code>pandas.read_parquet</code>).</p>"]
    if failed:
        parts.append("<h3>Jobs that did not succeed</h3>" + html_table(
            ["job", "overrides", "status", "error"], [[r.get("job"), r.get("overrides"), r.get("status"), r.get("error")] for r in failed]))
    shown = t.rows[:MAX_ROWS]
    parts.append("<h3>Table</h3>" + html_table(t.columns, [["" if r.get(c) is None else r.get(c) for c in t.columns] for r in shown]))
    if len(t.rows) > MAX_ROWS:
        parts.append(f"<p>{len(t.rows) - MAX_ROWS} more rows in aggregate.parquet.</p>")
    return Section(STAGE, f"Sweep: {t.jobs} jobs", "\n".join(parts))
