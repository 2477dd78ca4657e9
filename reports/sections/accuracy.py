"""The accuracy report: the report's first section, the whole result on one screen, drawn from several artefacts.

Whatever artefacts the run has (a run with only offline + validate gets its part):

* the figures the project reproduces beside the paper's: the planned speed (14.6 m/s) and t_h (1.596 s) of
  ``offline.mcap``, the simulated speed and the verdict of ``validate.mcap``, the online feasible rates (x +0.05 / -0.02,
  z +0.06 / -0.20 m/s), the peak planned speed under Delta r = -0.2 m/s in z (15.6 m/s) and the racket's z shift
  (-0.286 m) of ``online.mcap``, the grid (0.05 x 0.17 m) of ``patterns.mcap`` and the measured required accuracy of
  ``accuracy.mcap``;
* the plots: the pattern map, the online feasible ranges against the paper's, the success-rate surface over the
  prediction error, the success against |e| per axis and against the lead time, each method beside the paper's grid.

The figure helpers (:func:`pattern_map_figure`, :func:`surface_figure`, :func:`versus_figure`, :func:`lead_figure`)
are shared with the patterns and accuracy stages' own sections. A missing artefact leaves its rows "not run"; a
malformed channel gives a note instead of an exception.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from swingopt.pipeline.errors import ArtefactError
from swingopt.reports.figures import TEMPLATE, figure_html
from swingopt.reports.sections import Section
from swingopt.reports.sections.generic import MALFORMED, esc, html_table, num
from swingopt.stages.accuracy.messages import RUNS_TOPIC as ACC_RUNS_TOPIC
from swingopt.stages.accuracy.messages import SUMMARY_TOPIC as ACC_SUMMARY_TOPIC
from swingopt.stages.accuracy.messages import AccuracyRun, AccuracySummary, Bin, MethodAccuracy
from swingopt.stages.offline.messages import SUMMARY_TOPIC as OFFLINE_SUMMARY_TOPIC
from swingopt.stages.offline.messages import OfflineSummary
from swingopt.stages.online.messages import (
    PAPER_FEASIBLE_M_S,
    PAPER_HIT_TIME_S,
    PAPER_PEAK_SPEED_M_S,
    PAPER_Z_SHIFT_M,
    OnlineSummary,
    OnlineSweep,
    OnlineUpdate,
)
from swingopt.stages.online.messages import SUMMARY_TOPIC as ONLINE_SUMMARY_TOPIC
from swingopt.stages.online.messages import SWEEP_TOPIC as ONLINE_SWEEP_TOPIC
from swingopt.stages.online.messages import UPDATES_TOPIC as ONLINE_UPDATES_TOPIC
from swingopt.stages.patterns.messages import GRID_TOPIC, PATTERN_TOPIC, Pattern, PatternGridMessage
from swingopt.stages.validate.messages import SUMMARY_TOPIC as VALIDATE_SUMMARY_TOPIC
from swingopt.stages.validate.messages import ValidateSummary

if TYPE_CHECKING:
    from swingopt.pipeline.artefacts import Artefact

SECTION_STAGE = "accuracy-report"
"""``stage`` of the section (its anchor is ``stage-accuracy-report``)."""
TITLE = "Accuracy report: the whole result"
PAPER_SPEED_M_S = 14.6
"""The paper's peak racket normal speed of the offline swing [m/s] (shared/paper/parameters.yaml)."""
PAPER_CELL_M = (0.05, 0.17)
"""The paper's grid and required prediction accuracy [x, z] [m]."""
NOT_RUN = "not run"
METHOD_COLORS = {"paper": "#1f77b4", "balance": "#d62728"}
STATUS_CODE = {"success": 0, "not_validated": 1, "validate_failed": 2, "solve_failed": 3, "infeasible": 3, "ik_failed": 4}
"""Map colour of each pattern status (0 green .. 4 dark red)."""
STATUS_COLORS = [[0.0, "#2ca02c"], [0.25, "#98df8a"], [0.5, "#ffbf00"], [0.75, "#d62728"], [1.0, "#7f0000"]]
GRID_STYLE = "display:grid;grid-template-columns:repeat(auto-fill,minmax(460px,1fr));gap:6px;"
"""auto-fill, not auto-fit: each figure is drawn as the page parses, and with auto-fit the first one, then alone in the
grid, took the whole width (1126 px, its second panel under the next figure), never resized as the others came."""
FIGURE_HEIGHT = 330


# --------------------------------------------------------------------------- reading


@dataclass(frozen=True)
class Inputs:
    """The messages the section reads, each None (or empty) when its artefact or channel is absent."""

    offline: OfflineSummary | None = None
    validate: ValidateSummary | None = None
    online: OnlineSummary | None = None
    sweeps: tuple[OnlineSweep, ...] = ()
    updates: tuple[OnlineUpdate, ...] = ()
    grid: PatternGridMessage | None = None
    patterns: tuple[Pattern, ...] = ()
    accuracy: AccuracySummary | None = None
    runs: tuple[AccuracyRun, ...] = ()
    notes: tuple[str, ...] = ()


def _all(art: Artefact, topic: str, cls: type) -> list[Any]:
    return [m for _, m in art.read(topic, cls)] if topic in art.channels else []


def _one(art: Artefact, topic: str, cls: type) -> Any:
    found = _all(art, topic, cls)
    return found[0] if found else None


READERS: dict[str, dict[str, tuple[str, type, bool]]] = {
    "offline": {"offline": (OFFLINE_SUMMARY_TOPIC, OfflineSummary, False)},
    "validate": {"validate": (VALIDATE_SUMMARY_TOPIC, ValidateSummary, False)},
    "online": {
        "online": (ONLINE_SUMMARY_TOPIC, OnlineSummary, False),
        "sweeps": (ONLINE_SWEEP_TOPIC, OnlineSweep, True),
        "updates": (ONLINE_UPDATES_TOPIC, OnlineUpdate, True),
    },
    "patterns": {"grid": (GRID_TOPIC, PatternGridMessage, False), "patterns": (PATTERN_TOPIC, Pattern, True)},
    "accuracy": {"accuracy": (ACC_SUMMARY_TOPIC, AccuracySummary, False), "runs": (ACC_RUNS_TOPIC, AccuracyRun, True)},
}
"""Stage -> field of :class:`Inputs` -> (topic, message class, all messages)."""

SECOND_HALF = ("online", "patterns", "accuracy")
"""Stages whose artefact makes the report open with this section."""


def read_inputs(artefacts: Sequence[Artefact]) -> Inputs:
    """The first artefact of each stage's messages (a malformed channel becomes a note)."""
    values: dict[str, Any] = {}
    notes = []
    for stage, fields in READERS.items():
        art = next((a for a in artefacts if a.stage == stage), None)
        if art is None:
            continue
        for name, (topic, cls, many) in fields.items():
            try:
                values[name] = tuple(_all(art, topic, cls)) if many else _one(art, topic, cls)
            except (*MALFORMED, ArtefactError) as e:  # another schema under the topic (an older or foreign file): a note
                notes.append(f"{art.path.name}: channel {topic} does not follow its schema ({type(e).__name__}: {e}); left out")
    return Inputs(**values, notes=tuple(notes))


# --------------------------------------------------------------------------- the paper's figures beside ours


def _rate(sweep: OnlineSweep, direction: str) -> float | None:
    return next((b.largest_success_m_s for b in sweep.bisections if b.direction == direction), None)


def _single_case_figures(inp: Inputs) -> tuple[float | None, float | None, str]:
    """The peak planned speed over the single case's updates (Fig. 13) and the planned z shift at t_h (Fig. 14), with
    the case they come from."""
    s = inp.online
    if s is None or not inp.updates:
        return None, None, NOT_RUN
    method = s.methods[0]
    mine = [u for u in inp.updates if u.method == method]
    peak = max((max(u.planned_normal_speed_m_s) for u in mine if u.planned_normal_speed_m_s), default=None)
    shift = mine[-1].planned_sweet_spot_at_hit_m[2] - s.plan.sweet_spot_m[2] if mine else None
    dx, dz = s.delta_r_m_s
    return (
        peak,
        shift,
        f"online.mcap, {method}, Delta r = [{dx:+.2f}, {dz:+.2f}] m/s" + ("" if (dx, dz) == (0.0, -0.2) else " (the paper's: [0, -0.2])"),
    )


def _required(m: MethodAccuracy) -> str:
    boxes = {b.axis: b for b in m.boxes}
    parts = []
    for axis, k in (("x", 0), ("z", 1)):
        b = boxes.get(axis)
        if b is None or b.half_width_m is None:
            parts.append(f"{axis}: none at {NOT_RUN if b is None else 'the target rate'}")
            continue
        lo = "-" if b.low_m is None else f"{2 * b.low_m[k]:.3f}"
        hi = "-" if b.high_m is None else f"{2 * b.high_m[k]:.3f}"
        rate = b.rate
        parts.append(
            f"{axis} {2 * b.half_width_m[k]:.3f} m [{lo}, {hi}]"
            + ("+" if b.censored else "")
            + ("" if rate is None or rate.rate is None else f" ({100 * rate.rate:.0f} % of {rate.runs})")
        )
    return "; ".join(parts)


def paper_rows(inp: Inputs) -> list[list[Any]]:
    """[figure, paper, this project, from] rows of every reproduced figure."""
    off, val, grid, acc = inp.offline, inp.validate, inp.grid, inp.accuracy
    rows: list[list[Any]] = [
        [
            "planned speed at t_h",
            f"{PAPER_SPEED_M_S} m/s",
            NOT_RUN if off is None else f"{off.speed_at_hit_m_s:.2f} m/s (peak {off.peak_speed_m_s:.2f})",
            "offline.mcap" + ("" if off is None else f", {off.preset}"),
        ],
        ["t_h", f"{PAPER_HIT_TIME_S} s", NOT_RUN if off is None else f"{off.hit_time_s:.3f} s", "offline.mcap"],
        [
            "simulated speed at t_h",
            "real robot, not reported",
            NOT_RUN if val is None else num(val.summary.speed_at_hit_m_s, ".2f", "m/s"),
            "validate.mcap, nominal run",
        ],
        [
            "verdict",
            "no fall, no self-collision",
            NOT_RUN
            if val is None
            else ("SUCCESS" if val.verdict.success else f"FAILURE {val.verdict.cause} at {num(val.verdict.time_s, '.3f')} s"),
            "validate.mcap, nominal run",
        ],
    ]
    for sweep in inp.sweeps:
        rates = ", ".join(f"{d} {num(_rate(sweep, d), '.2f')}" for d in PAPER_FEASIBLE_M_S)
        rows.append(
            [
                f"online feasible rates ({sweep.method})",
                ", ".join(f"{d} {v:.2f}" for d, v in PAPER_FEASIBLE_M_S.items()) + " m/s",
                rates + " m/s",
                f"online.mcap, bisection to {sweep.resolution_m_s:.2f} m/s",
            ]
        )
    if not inp.sweeps:
        rows.append(
            [
                "online feasible rates",
                ", ".join(f"{d} {v:.2f}" for d, v in PAPER_FEASIBLE_M_S.items()) + " m/s",
                NOT_RUN,
                "online.mcap (online.sweep.enabled)",
            ]
        )
    peak, shift, where = _single_case_figures(inp)
    rows.append(
        ["peak planned speed, Delta r = -0.2 m/s z", f"{PAPER_PEAK_SPEED_M_S} m/s", num(peak, ".2f", "m/s") if peak else NOT_RUN, where]
    )
    rows.append(
        ["racket z shift at t_h, Delta r = -0.2 m/s z", f"{PAPER_Z_SHIFT_M} m", num(shift, "+.3f", "m") if shift else NOT_RUN, where]
    )
    rows.append(
        [
            "pattern grid",
            f"{PAPER_CELL_M[0]} x {PAPER_CELL_M[1]} m",
            NOT_RUN
            if grid is None
            else f"{grid.cell_m[0]:.3f} x {grid.cell_m[1]:.3f} m, {sum(p.success for p in inp.patterns)} of {len(inp.patterns)} patterns "
            "succeed",
            "patterns.mcap" + ("" if grid is None else f" ({grid.cell_source})"),
        ]
    )
    for m in acc.methods if acc is not None else []:
        rows.append(
            [
                f"required accuracy ({m.method})",
                f"{PAPER_CELL_M[0]} x {PAPER_CELL_M[1]} m",
                _required(m),
                f"accuracy.mcap, {m.runs} runs, >= {100 * acc.settings.get('target_success', 0.95):.0f} % success, [surely, plausibly]",
            ]
        )
    if acc is None:
        rows.append(["required accuracy", f"{PAPER_CELL_M[0]} x {PAPER_CELL_M[1]} m", NOT_RUN, "accuracy.mcap"])
    return rows


# --------------------------------------------------------------------------- figures


def pattern_map_figure(grid: PatternGridMessage, patterns: Sequence[Pattern], title: str = "pattern map on the hitting plane") -> go.Figure:
    """The cells on the hitting plane (world x, z), coloured by status, labelled with the planned speed at t_h."""
    nx, nz = grid.shape
    code = np.full((nz, nx), np.nan)
    text = np.full((nz, nx), "", dtype=object)
    for p in patterns:
        code[p.iz, p.ix] = STATUS_CODE.get(p.status, 4)
        speed = "-" if p.speed_at_hit_m_s is None else f"{p.speed_at_hit_m_s:.1f} m/s"
        text[p.iz, p.ix] = f"#{p.index} {p.status}<br>{speed}<br>{p.source}" + ("" if p.start_from is None else f" from #{p.start_from}")
    xs = [grid.origin_m[0] + (i - nx // 2) * grid.cell_m[0] for i in range(nx)]
    zs = [grid.origin_m[2] + (j - nz // 2) * grid.cell_m[1] for j in range(nz)]
    fig = go.Figure(
        go.Heatmap(
            x=xs,
            y=zs,
            z=code,
            text=text,
            texttemplate="%{text}",
            colorscale=STATUS_COLORS,
            zmin=0,
            zmax=4,
            showscale=False,
            hovertemplate="x %{x:.3f} m, z %{y:.3f} m<br>%{text}<extra></extra>",
            xgap=2,
            ygap=2,
        )
    )
    fig.add_trace(
        go.Scatter(
            x=[grid.origin_m[0]],
            y=[grid.origin_m[2]],
            mode="markers",
            name="r_0 (base swing at t_h)",
            marker={"symbol": "x", "size": 10, "color": "#000"},
        )
    )
    fig.update_layout(
        title=title,
        template=TEMPLATE,
        height=max(FIGURE_HEIGHT, 80 * nz),
        xaxis={"title": {"text": "world x [m]"}},
        yaxis={"title": {"text": "world z [m]"}},
        showlegend=False,
        margin={"t": 50, "b": 40},
    )
    return fig


def feasible_figure(sweeps: Sequence[OnlineSweep]) -> go.Figure:
    """The largest feasible rate per direction of each method's sweep, beside the paper's."""
    dirs = list(PAPER_FEASIBLE_M_S)
    fig = go.Figure(go.Bar(x=dirs, y=[PAPER_FEASIBLE_M_S[d] for d in dirs], name="paper", marker={"color": "#7f7f7f"}))
    for s in sweeps:
        fig.add_trace(go.Bar(x=dirs, y=[_rate(s, d) for d in dirs], name=s.method, marker={"color": METHOD_COLORS.get(s.method)}))
    fig.update_layout(
        title="online feasible rates |Delta r| per direction",
        template=TEMPLATE,
        height=FIGURE_HEIGHT,
        barmode="group",
        yaxis={"title": {"text": "largest feasible rate [m/s]"}},
        margin={"t": 50, "b": 40},
        legend={"orientation": "h", "y": -0.2},
    )
    return fig


def _box_trace(half: Sequence[float], name: str, color: str, dash: str) -> go.Scatter:
    hx, hz = half
    return go.Scatter(x=[-hx, hx, hx, -hx, -hx], y=[-hz, -hz, hz, hz, -hz], mode="lines", name=name, line={"color": color, "dash": dash})


def surface_figure(
    runs: Sequence[AccuracyRun], methods: Sequence[MethodAccuracy], paper_cell_m: Sequence[float], bins: int = 6
) -> go.Figure:
    """Success rate over the prediction error (e_x, e_z) of the box set, one panel per method, with the paper's box and
    the measured one."""
    names = [m.method for m in methods]
    fig = make_subplots(rows=1, cols=max(1, len(names)), subplot_titles=list(names) or [""])
    box = [r for r in runs if r.set == "box"]
    span = np.max(np.abs([r.error_m for r in box]), axis=0) if box else np.array(paper_cell_m, float)
    edges = [np.linspace(-s, s, bins + 1) for s in span]
    for c, m in enumerate(methods, 1):
        e = np.array([r.error_m for r in box if r.method == m.method], float).reshape(-1, 2)
        ok = np.array([r.success for r in box if r.method == m.method], float)
        n, _, _ = np.histogram2d(e[:, 0], e[:, 1], bins=edges) if len(e) else (np.zeros((bins, bins)), None, None)
        k, _, _ = np.histogram2d(e[:, 0], e[:, 1], bins=edges, weights=ok) if len(e) else (np.zeros((bins, bins)), None, None)
        rate = np.where(n > 0, k / np.maximum(n, 1), np.nan).T
        centres = [0.5 * (ed[1:] + ed[:-1]) for ed in edges]
        fig.add_trace(
            go.Heatmap(
                x=centres[0],
                y=centres[1],
                z=rate,
                zmin=0,
                zmax=1,
                colorscale="RdYlGn",
                showscale=c == len(methods),
                colorbar={"title": {"text": "success"}},
                customdata=n.T,
                hovertemplate="e_x %{x:.3f} m, e_z %{y:.3f} m: %{z:.2f} of %{customdata} runs<extra></extra>",
            ),
            1,
            c,
        )
        fig.add_trace(_box_trace(0.5 * np.asarray(paper_cell_m), "paper's grid", "#000", "dash"), 1, c)
        measured = next((b for b in m.boxes if b.axis == "box"), None)
        if measured is not None and measured.half_width_m is not None:
            fig.add_trace(_box_trace(measured.half_width_m, f"{m.method}: >= target", METHOD_COLORS.get(m.method, "#333"), "solid"), 1, c)
        fig.update_xaxes(title_text="e_x [m]", row=1, col=c)
        fig.update_yaxes(title_text="e_z [m]" if c == 1 else None, row=1, col=c)  # one title: a second sat on the first panel
    fig.update_layout(template=TEMPLATE, height=FIGURE_HEIGHT + 30, margin={"t": 70, "b": 40}, showlegend=False,
                      title={"text": "success over the error e (box set; dashed: the paper's cell)", "font": {"size": 13}})
    return fig


def _rate_trace(bins_: Sequence[Bin], name: str, color: str | None, x_of=lambda b: 0.5 * (b.low + b.high)) -> go.Scatter:
    pts = [b for b in bins_ if b.rate.rate is not None]
    return go.Scatter(
        x=[x_of(b) for b in pts],
        y=[b.rate.rate for b in pts],
        mode="lines+markers",
        name=name,
        line={"color": color},
        error_y={
            "type": "data",
            "symmetric": False,
            "array": [b.rate.high - b.rate.rate for b in pts],
            "arrayminus": [b.rate.rate - b.rate.low for b in pts],
        },
        customdata=[[b.rate.successes, b.rate.runs] for b in pts],
        hovertemplate="%{x:.3f}: %{y:.2f} (%{customdata[0]} of %{customdata[1]})<extra>" + name + "</extra>",
    )


def versus_figure(methods: Sequence[MethodAccuracy], paper_cell_m: Sequence[float], target: float) -> go.Figure:
    """Success against |e_x| and against |e_z| (one-axis sets), each method with its Wilson intervals."""
    fig = make_subplots(rows=1, cols=2, subplot_titles=("x set", "z set"))
    for m in methods:
        color = METHOD_COLORS.get(m.method)
        fig.add_trace(_rate_trace(m.versus_x, m.method, color), 1, 1)
        fig.add_trace(_rate_trace(m.versus_z, m.method, color).update(showlegend=False), 1, 2)  # one legend entry per method
    for c, half in ((1, 0.5 * paper_cell_m[0]), (2, 0.5 * paper_cell_m[1])):
        fig.add_vline(x=half, line={"color": "#000", "dash": "dash"}, row=1, col=c)
        fig.add_hline(y=target, line={"color": "#7f7f7f", "dash": "dot"}, row=1, col=c)
        fig.update_xaxes(title_text=f"|e_{'xz'[c - 1]}| [m]", row=1, col=c)
    fig.update_yaxes(title_text="success rate", range=[-0.02, 1.02], row=1, col=1)
    fig.update_layout(template=TEMPLATE, height=FIGURE_HEIGHT, margin={"t": 70, "b": 40}, legend={"orientation": "h", "y": -0.25},
                      title={"text": "success against |e| per axis (dashed: half the paper's cell)", "font": {"size": 13}})
    return fig


def lead_figure(methods: Sequence[MethodAccuracy], last_update_s: float, hit_time_s: float, target: float) -> go.Figure:
    """Success against the lead time (the error within the paper's grid), each method with its Wilson intervals."""
    fig = go.Figure()
    for m in methods:
        fig.add_trace(_rate_trace(m.versus_lead, m.method, METHOD_COLORS.get(m.method), x_of=lambda b: b.low))
    fig.add_vline(x=hit_time_s - last_update_s, line={"color": "#000", "dash": "dash"}, annotation_text="t_h - t_end")
    fig.add_hline(y=target, line={"color": "#7f7f7f", "dash": "dot"})
    fig.update_layout(
        title="success against the lead time (e within the paper's grid)",
        template=TEMPLATE,
        height=FIGURE_HEIGHT,
        xaxis={"title": {"text": "lead time: the error is 0 from t_h - lead [s]"}},
        yaxis={"title": {"text": "success rate"}, "range": [-0.02, 1.02]},
        margin={"t": 50, "b": 40},
        legend={"orientation": "h", "y": -0.25},
    )
    return fig


def handover_rows(acc: AccuracySummary) -> list[list[Any]]:
    """The cell handover: success of truths near a border against near a centre, per method."""

    def pct(r) -> str:
        return "-" if r.rate is None else f"{100 * r.rate:.0f} % [{100 * r.low:.0f}, {100 * r.high:.0f}] of {r.runs}"

    return [
        [
            m.method,
            pct(m.centre),
            pct(m.border),
            "-" if m.gaussian is None else pct(m.gaussian),
            ", ".join(f"{k} {v}" for k, v in list(m.causes.items())[:4]) or "-",
        ]
        for m in acc.methods
    ]


def figures(inp: Inputs) -> list[go.Figure]:
    """The section's plots, from what the run has."""
    out = []
    if inp.grid is not None:
        out.append(pattern_map_figure(inp.grid, inp.patterns))
    if inp.sweeps:
        out.append(feasible_figure(inp.sweeps))
    acc = inp.accuracy
    if acc is not None and acc.methods:
        target = float(acc.settings.get("target_success", 0.95))
        if any(r.set == "box" for r in inp.runs):
            out.append(surface_figure(inp.runs, acc.methods, acc.paper_cell_m))
        if any(m.versus_x or m.versus_z for m in acc.methods):
            out.append(versus_figure(acc.methods, acc.paper_cell_m, target))
        if any(m.versus_lead for m in acc.methods):
            out.append(lead_figure(acc.methods, acc.last_update_s, acc.hit_time_s, target))
    return out


def render_accuracy_report(artefacts: Sequence[Artefact]) -> Section | None:
    """The accuracy report section, or None when the run has none of the paper's second half (online, patterns or
    accuracy artefacts: a model / key-pose / offline / validate report keeps its per-stage sections only)."""
    if not any(a.stage in SECOND_HALF for a in artefacts):
        return None
    inp = read_inputs(artefacts)
    body = html_table(["figure", "paper", "this project", "from"], paper_rows(inp), cls="data accuracy")
    if inp.accuracy is not None:
        body += (
            "<h3>Cell handover and error sets</h3>"
            + html_table(
                ["method", "truth near a cell centre", "truth near a cell border", "Gaussian errors", "failures (most frequent)"],
                handover_rows(inp.accuracy),
            )
            + f'<p class="note">{inp.accuracy.runs} runs in {inp.accuracy.wall_time_s / 60:.1f} min '
            f"({inp.accuracy.n_jobs} jobs); intervals: Wilson {100 * inp.accuracy.settings.get('confidence', 0.95):.0f} %; the box "
            "sizes are full widths [surely, plausibly]; + : the whole range drawn succeeds.</p>"
        )
    figs = figures(inp)
    if figs:
        body += f'<div class="accuracy-grid" style="{GRID_STYLE}">' + "".join(f"<div>{figure_html(f)}</div>" for f in figs) + "</div>"
    body += "".join(f'<p class="note malformed">{esc(n)}</p>' for n in inp.notes)
    return Section(SECTION_STAGE, TITLE, body)
