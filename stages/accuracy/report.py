"""Section renderer for the ``accuracy`` stage: the Monte Carlo's details, from ``accuracy.mcap`` alone.

The headline (the required accuracy beside the paper's, the plots) is the accuracy report at the top of the page
(:mod:`swingopt.reports.sections.accuracy`, whose figure helpers this section shares); here: per method and set the
largest box with its interval and the rate in the paper's box, the success against |e| and against the lead time in
numbers, and the runs' failure causes.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from swingopt.reports.figures import figure_html
from swingopt.reports.sections import Section
from swingopt.reports.sections.accuracy import lead_figure, surface_figure, versus_figure
from swingopt.reports.sections.generic import guarded, html_table, missing_note
from swingopt.stages.accuracy.messages import RUNS_TOPIC, SUMMARY_TOPIC, AccuracyRun, AccuracySummary, Bin, Rate

if TYPE_CHECKING:
    from swingopt.pipeline.artefacts import Artefact


def _pct(r: Rate | None) -> str:
    if r is None or r.rate is None:
        return "-"
    return f"{100 * r.rate:.0f} % [{100 * r.low:.0f}, {100 * r.high:.0f}] ({r.successes}/{r.runs})"


def _width(half: list[float] | None) -> str:
    return "-" if half is None else f"{2 * half[0]:.3f} x {2 * half[1]:.3f}"


def _boxes_html(s: AccuracySummary) -> str:
    rows: list[list[Any]] = []
    for m in s.methods:
        for b in m.boxes:
            rows.append(
                [
                    m.method,
                    b.axis,
                    _width(b.half_width_m) + (" (at least)" if b.censored else ""),
                    _width(b.low_m),
                    _width(b.high_m),
                    _pct(b.rate),
                    _pct(b.paper_rate),
                ]
            )
    return html_table(
        [
            "method",
            "set",
            "largest box, full widths x x z [m]",
            "surely (interval above)",
            "plausibly (interval reaches)",
            "rate in it",
            "rate in the paper's box",
        ],
        rows,
    )


def _bins_html(s: AccuracySummary) -> str:
    rows = []
    for m in s.methods:
        for name, bins in (("|e_x| [m]", m.versus_x), ("|e_z| [m]", m.versus_z)):
            rows += [[m.method, name, f"{b.low:.3f} - {b.high:.3f}", _pct(b.rate)] for b in bins]
        rows += [[m.method, "lead time [s]", f"{b.low:.3f}", _pct(b.rate)] for b in m.versus_lead]
    return html_table(["method", "against", "bin", "success"], rows)


def _body(art: Artefact) -> str:
    if SUMMARY_TOPIC not in art.channels:
        return missing_note(SUMMARY_TOPIC)
    s = art.read_first(SUMMARY_TOPIC, AccuracySummary)
    runs = [r for _, r in art.read(RUNS_TOPIC, AccuracyRun)] if RUNS_TOPIC in art.channels else []
    target = float(s.settings.get("target_success", 0.95))
    figs = [surface_figure(runs, s.methods, s.paper_cell_m)] if any(r.set == "box" for r in runs) else []
    if any(m.versus_x or m.versus_z for m in s.methods):
        figs.append(versus_figure(s.methods, s.paper_cell_m, target))
    if any(m.versus_lead for m in s.methods):
        figs.append(lead_figure(s.methods, s.last_update_s, s.hit_time_s, target))
    causes = html_table(
        ["method", "runs", "successes", "failures by cause"],
        [[m.method, m.runs, m.successes, ", ".join(f"{k}: {v}" for k, v in m.causes.items()) or "-"] for m in s.methods],
    )
    return (
        f"<p>{s.runs} runs on {s.patterns_usable} usable patterns of cells {s.cell_m[0]:.3f} x {s.cell_m[1]:.3f} m, "
        f"{s.wall_time_s / 60:.1f} min with {s.n_jobs} jobs; t_h {s.hit_time_s:.3f} s, t_end {s.last_update_s:.3f} s.</p>"
        + _boxes_html(s)
        + causes
        + "".join(figure_html(f) for f in figs)
        + "<h3>Success per bin</h3>"
        + _bins_html(s)
    )


def render_accuracy_stage(art: Artefact) -> Section:
    """The ``accuracy`` stage's section."""
    return Section(
        "accuracy",
        "Accuracy: the Monte Carlo over the prediction error",
        guarded(SUMMARY_TOPIC, lambda: _body(art), "swingopt.AccuracySummary"),
    )


__all__ = ["Bin", "render_accuracy_stage"]
