"""Section renderer for the ``online`` stage (online swing modification, Sec. IV-V, issue 9).

From ``online.mcap`` alone:

* the plan at t_h and the update schedule, the single case of each method (verdict, hit, speed, updates);
* the paper's Fig. 13 (planned normal speed around t_h after each successive update) and Fig. 14 (the planned
  sweet-spot z around t_h after each update, and its value at t_h following the target) for the single case;
* the feasible-rate table of every method beside the paper's (rates and displacements);
* the success map of every method over (Delta r_x, Delta r_z), each cell's status, cause, hit error and speed;
* the update latency histogram (IK, QP, reference update, whole update) and its p50 / p99 / max.

A missing or malformed channel gives a note instead of an exception.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from swingopt.reports.figures import TEMPLATE, figure_html
from swingopt.reports.sections import Section
from swingopt.reports.sections.generic import esc, guarded, html_table, missing_note, num
from swingopt.stages.online.messages import (
    CASES_TOPIC,
    PAPER_LAST_UPDATE_S,
    PAPER_PEAK_SPEED_M_S,
    PAPER_Z_SHIFT_M,
    SUMMARY_TOPIC,
    SWEEP_TOPIC,
    UPDATES_TOPIC,
    OnlineCase,
    OnlineSummary,
    OnlineSweep,
    OnlineUpdate,
)

if TYPE_CHECKING:
    from swingopt.pipeline.artefacts import Artefact

STATUS_CODE = {"success": 0, "hit_error": 1, "normal_error": 1, "validator": 2}
STATUS_COLORS = [[0.0, "#2ca02c"], [0.5, "#ffbf00"], [1.0, "#d62728"]]
DIRECTIONS = ("+x", "-x", "+z", "-z")


def _read(art: Artefact, topic: str, cls: type) -> list:
    return [m for _, m in art.read(topic, cls)] if topic in art.channels else []


def _summary_html(s: OnlineSummary) -> str:
    p = s.plan
    rows = [("offline preset", s.offline_preset), ("t_h (paper 1.596 s)", num(p.hit_time_s, ".4f", "s")),
            ("t_end = t_h - stop_before_hit_s", f"{num(s.last_update_s, '.3f', 's')} (t_h - {s.stop_before_hit_s:.3f} s; "
                                                f"paper 1.43 s = t_h - {s.paper_stop_before_hit_s:.3f} s)"),
            ("updates", f"{len(s.update_times_s)} every {1000 * s.update_period_s:.0f} ms"),
            ("r_0 (planned sweet spot at t_h)", ", ".join(num(x, ".4f") for x in p.sweet_spot_m) + " m"),
            ("face normal n_0 at t_h", ", ".join(num(x, ".3f") for x in p.normal)),
            ("planned normal speed at t_h", num(p.speed_at_hit_m_s, ".2f", "m/s")),
            ("methods", ", ".join(s.methods)), ("reference update", str(s.settings.get("reference_update", "?")))]
    return html_table(["", ""], rows, cls="data kv")


def _case_rows(cases: list[OnlineCase]) -> list[list[Any]]:
    out = []
    for c in cases:
        ball = c.ball_record
        ball_txt = "-" if ball is None else ("hit, exit " + num(ball.exit_speed_m_s, ".2f", "m/s") + f" at elevation "
                                              f"{num(ball.exit_elevation_deg, '.0f')} deg, azimuth {num(ball.exit_azimuth_deg, '.0f')} deg"
                                              if ball.hit else "miss")
        if ball is not None:
            ball_txt += f" (aimed {num(None if c.ball_aim_error_m is None else 100 * c.ball_aim_error_m, '.1f', 'cm')} from r(t_end))"
        impacts = ", ".join(f"{i.joint} {i.peak_rad_s:.1f} rad/s {1000 * i.duration_s:.0f} ms" for i in c.impacts) or "-"
        out.append([c.method, f"[{c.delta_r_m_s[0]:+.3f}, {c.delta_r_m_s[1]:+.3f}]", c.status, c.cause or "-",
                    num(None if c.hit_error_m is None else 100 * c.hit_error_m, ".1f", "cm"), num(c.normal_error_deg, ".1f", "deg"),
                    num(c.speed_at_hit_m_s, ".2f"), num(c.planned_speed_at_hit_m_s, ".2f"),
                    f"{c.updates} ({c.updates_flagged} flagged)", ball_txt, impacts, c.detail])
    return out


def _cases_html(cases: list[OnlineCase]) -> str:
    if not cases:
        return missing_note(CASES_TOPIC)
    return html_table(["method", "Delta r [x, z] m/s", "status", "cause", "hit error", "normal error", "speed at t_h [m/s]",
                       "planned [m/s]", "updates", "ball", "impact_overspeed", "detail"], _case_rows(cases))


def _rate_note(s: OnlineSummary, sweeps: list[OnlineSweep]) -> str:
    dx, dz = s.delta_r_m_s
    what = f"Delta r = [{dx:+.3f}, {dz:+.3f}] m/s"
    if abs(dx) < 1e-12 and abs(dz + 0.2) < 1e-9:
        return f"{what}: the paper's case."
    feasible = [b.largest_success_m_s for sw in sweeps for b in sw.bisections if b.direction == "-z"]
    if abs(dx) < 1e-12 and dz < 0 and feasible and abs(-dz - max(feasible)) < 1e-9:
        return f"{what}: the largest feasible -z rate of this sweep, below the paper's -0.2 m/s."
    return f"{what} (the paper's figures are for -0.2 m/s in z)."


def _fig13(updates: list[OnlineUpdate], s: OnlineSummary) -> go.Figure:
    fig = go.Figure()
    n = max(1, len(updates) - 1)
    for i, u in enumerate(updates):
        shade = int(200 - 170 * i / n)
        fig.add_trace(go.Scatter(x=s.figure_t_s, y=u.planned_normal_speed_m_s, mode="lines", name=f"after t_c = {u.current_time_s:.3f} s",
                                 line={"color": f"rgb({shade},{shade},255)", "width": 1.2}, showlegend=i in (0, len(updates) - 1)))
    fig.add_vline(x=s.plan.hit_time_s, line={"color": "#333", "dash": "dash"}, annotation_text="t_h")
    fig.add_hline(y=PAPER_PEAK_SPEED_M_S, line={"color": "#7f7f7f", "dash": "dot"}, annotation_text="paper's peak 15.6 m/s")
    fig.update_layout(title="Fig. 13: planned normal speed after each update", template=TEMPLATE, height=420,
                      xaxis={"title": {"text": "t [s]"}}, yaxis={"title": {"text": "n^T v [m/s]"}}, legend={"orientation": "h", "y": -0.2})
    return fig


def _fig14(updates: list[OnlineUpdate], s: OnlineSummary) -> go.Figure:
    fig = make_subplots(rows=1, cols=2, column_widths=[0.55, 0.45], horizontal_spacing=0.1,
                        subplot_titles=("planned z around t_h after each update", "planned z(t_h) after the update at t_c"))
    n = max(1, len(updates) - 1)
    for i, u in enumerate(updates):
        shade = int(200 - 170 * i / n)
        fig.add_trace(go.Scatter(x=s.figure_t_s, y=u.planned_sweet_spot_z_m, mode="lines",
                                 name=f"plan after t_c = {u.current_time_s:.3f} s",
                                 line={"color": f"rgb(255,{shade},{shade})", "width": 1.2}, showlegend=i in (0, len(updates) - 1)), 1, 1)
    fig.add_trace(go.Scatter(x=[s.plan.hit_time_s] * len(updates), y=[u.planned_sweet_spot_at_hit_m[2] for u in updates], mode="markers",
                             name="z at t_h after each update", marker={"color": "#d62728", "size": 6}), 1, 1)
    fig.add_trace(go.Scatter(x=[u.current_time_s for u in updates], y=[u.planned_sweet_spot_at_hit_m[2] for u in updates],
                             mode="lines+markers", name="planned z(t_h)", line={"color": "#9467bd"}), 1, 2)
    fig.add_trace(go.Scatter(x=[u.current_time_s for u in updates], y=[u.target_m[2] for u in updates], mode="lines",
                             name="target z(t_c)", line={"color": "#000", "dash": "dash"}), 1, 2)
    fig.add_vline(x=s.plan.hit_time_s, line={"color": "#333", "dash": "dash"}, row=1, col=1)
    fig.update_xaxes(title_text="t [s]", row=1, col=1)
    fig.update_xaxes(title_text="t_c [s]", row=1, col=2)
    fig.update_yaxes(title_text="sweet-spot z [m]", row=1, col=1)
    fig.update_layout(title="Fig. 14: the sweet spot's z at t_h follows the target", template=TEMPLATE, height=460,
                      legend={"orientation": "h", "y": -0.25})
    return fig


def _figures_html(updates: list[OnlineUpdate], s: OnlineSummary, sweeps: list[OnlineSweep]) -> str:
    if not updates:
        return missing_note(UPDATES_TOPIC)
    out = []
    for method in dict.fromkeys(u.method for u in updates):
        mine = [u for u in updates if u.method == method]
        dz = mine[-1].planned_sweet_spot_at_hit_m[2] - s.plan.sweet_spot_m[2]
        peak = max(max(u.planned_normal_speed_m_s) for u in mine)
        out.append(f"<h4>{esc(method)}: {esc(_rate_note(s, sweeps))}</h4><p>Planned sweet-spot z at t_h moved by {dz:+.3f} m "
                   f"(paper {PAPER_Z_SHIFT_M} m at -0.2 m/s over 1.43 s); the largest planned normal speed of any update's plan "
                   f"{peak:.2f} m/s (paper {PAPER_PEAK_SPEED_M_S} m/s). Offline preset {esc(s.offline_preset)}.</p>")
        out.append(figure_html(_fig13(mine, s)) + figure_html(_fig14(mine, s)))
    return "".join(out)


def _updates_html(updates: list[OnlineUpdate]) -> str:
    rows = [[u.method, num(u.current_time_s, ".3f"), u.status, u.ik_status, u.ik_iterations, u.qp_status,
             num(float(np.abs(u.delta_theta_h_rad).max()), ".4f"), num(100 * u.planned_error_m, ".2f"),
             num(u.planned_speed_at_hit_m_s, ".2f"), num(1e3 * u.ik_time_s, ".2f"), num(1e3 * u.qp_time_s, ".2f"),
             num(1e3 * u.reference_time_s, ".1f"), num(1e3 * u.total_time_s, ".1f")]
            for u in updates]
    return ("<details><summary>every update</summary>" + html_table(
        ["method", "t_c [s]", "status", "IK", "IK it.", "QP", "max |Delta theta_h| [rad]", "plan - target at t_h [cm]",
         "planned speed [m/s]", "IK [ms]", "QP [ms]", "reference [ms]", "update [ms]"], rows) + "</details>")


def _rates_html(sweeps: list[OnlineSweep], s: OnlineSummary) -> str:
    if not sweeps:
        return '<p class="note">no sweep in this artefact (online.sweep.enabled: false)</p>'
    head = ["", *[f"{d} [m/s]" for d in DIRECTIONS], *[f"{d} displacement [m]" for d in DIRECTIONS], "t_end [s]", "Delta t [ms]", "ball"]
    rows = [["paper (JAXON, Fig. 10)", *[num(s.paper_feasible_m_s[d], ".2f") for d in DIRECTIONS],
             *[num(s.paper_feasible_m_s[d] * PAPER_LAST_UPDATE_S, ".3f") for d in DIRECTIONS], num(PAPER_LAST_UPDATE_S, ".2f"), "65", "-"]]
    for sw in sweeps:
        got = {b.direction: b for b in sw.bisections}
        rate = [num(got[d].largest_success_m_s, ".2f") + ("" if got[d].first_failure_m_s is not None else " (whole range)")
                if d in got else "-" for d in DIRECTIONS]
        disp = [num(got[d].displacement_m, ".3f") if d in got else "-" for d in DIRECTIONS]
        rows.append([sw.method, *rate, *disp, num(sw.last_update_s, ".3f"), num(1e3 * sw.update_period_s, ".0f"),
                     "yes" if sw.ball else "no"])
    note = (f"<p>Largest successful rate per direction by bisection to {sweeps[0].resolution_m_s:.2f} m/s up to "
            f"{sweeps[0].max_rate_m_s:.2f} m/s; displacement = rate x t_end. Our t_h is {s.plan.hit_time_s:.3f} s against the "
            f"paper's 1.596 s, so the same rate moves the target less.</p>")
    return note + html_table(head, rows)


def _map_figure(sw: OnlineSweep) -> go.Figure:
    nx, nz = len(sw.map_x_m_s), len(sw.map_z_m_s)
    cases = sw.map_cases
    code = np.array([STATUS_CODE.get(c.status, 2) for c in cases], float).reshape(nz, nx)
    text = np.array([f"{c.status}{'' if c.cause is None else ': ' + c.cause}<br>hit error "
                     f"{num(None if c.hit_error_m is None else 100 * c.hit_error_m, '.1f', 'cm')}"
                     f"<br>speed {num(c.speed_at_hit_m_s, '.2f', 'm/s')}"
                     + ("" if c.ball_record is None else f"<br>ball {'hit' if c.ball_record.hit else 'miss'} "
                                                          f"{num(c.ball_record.exit_speed_m_s, '.1f', 'm/s')}")
                     for c in cases]).reshape(nz, nx)
    fig = go.Figure(go.Heatmap(x=sw.map_x_m_s, y=sw.map_z_m_s, z=code, text=text, hoverinfo="text+x+y", zmin=0, zmax=2,
                               colorscale=STATUS_COLORS, showscale=False, xgap=2, ygap=2))
    marks = [(c.delta_r_m_s[0], c.delta_r_m_s[1], "o" if c.success else "x") for c in cases]
    fig.add_trace(go.Scatter(x=[m[0] for m in marks], y=[m[1] for m in marks], mode="text", text=[m[2] for m in marks],
                             hoverinfo="skip", showlegend=False))
    fig.update_layout(title=f"Success map, {sw.method} (green success, amber missed the target, red validator failure)",
                      template=TEMPLATE, height=480, xaxis={"title": {"text": "Delta r_x [m/s]"}},
                      yaxis={"title": {"text": "Delta r_z [m/s]"}})
    return fig


def _maps_html(sweeps: list[OnlineSweep]) -> str:
    out = []
    for sw in sweeps:
        if not sw.map_cases:
            continue
        causes: dict[str, int] = {}
        for c in sw.map_cases:
            causes[c.cause or "success"] = causes.get(c.cause or "success", 0) + 1
        tally = ", ".join(f"{k} {v}" for k, v in sorted(causes.items(), key=lambda kv: -kv[1]))
        out.append(figure_html(_map_figure(sw)) + f"<p>{esc(sw.method)}: {sum(c.success for c in sw.map_cases)} of "
                   f"{len(sw.map_cases)} cells succeed ({esc(tally)}); sweep wall time {sw.wall_time_s:.0f} s with {sw.n_jobs} jobs.</p>")
    return "".join(out) or '<p class="note">no success map in this artefact</p>'


LOG_TICKS_MS = (0.01, 0.1, 1.0, 10.0, 100.0, 1000.0, 10000.0)


def _latency_figure(updates: list[OnlineUpdate]) -> go.Figure:
    """Histograms of log10 of each part's wall time (a log axis bins badly in plotly), ticks in ms."""
    fig = go.Figure()
    parts = {"IK": [u.ik_time_s for u in updates], "QP": [u.qp_time_s for u in updates],
             "IK + QP": [u.ik_time_s + u.qp_time_s for u in updates], "reference update": [u.reference_time_s for u in updates],
             "whole update": [u.total_time_s for u in updates], "whole update (CPU time)": [u.cpu_time_s for u in updates]}
    for name, values in parts.items():
        ms = np.array([1e3 * v for v in values if v > 0])
        fig.add_trace(go.Histogram(x=np.log10(ms) if len(ms) else [], name=name, opacity=0.6,
                                   xbins={"start": -2.0, "end": 4.0, "size": 0.05}))
    for ms, text, color in ((1.0, "1 ms: IK + QP target", "#2ca02c"), (5.0, "5 ms: whole update at 200 Hz", "#d62728")):
        fig.add_vline(x=float(np.log10(ms)), line={"color": color, "dash": "dot"}, annotation_text=text)
    fig.update_layout(title="Update latency (the single cases' updates: wall time, and the whole update's CPU time)", template=TEMPLATE,
                      barmode="overlay", height=420,
                      xaxis={"title": {"text": "time [ms]"}, "tickvals": [float(np.log10(t)) for t in LOG_TICKS_MS],
                             "ticktext": [f"{t:g}" for t in LOG_TICKS_MS]},
                      yaxis={"title": {"text": "updates"}}, legend={"orientation": "h", "y": -0.2})
    return fig


def _latency_html(updates: list[OnlineUpdate]) -> str:
    if not updates:
        return missing_note(UPDATES_TOPIC)
    rows = []
    for name, key in (("IK", lambda u: u.ik_time_s), ("QP", lambda u: u.qp_time_s), ("IK + QP", lambda u: u.ik_time_s + u.qp_time_s),
                      ("reference update", lambda u: u.reference_time_s), ("whole update", lambda u: u.total_time_s),
                      ("whole update (CPU time)", lambda u: u.cpu_time_s)):
        v = 1e3 * np.array([key(u) for u in updates])
        rows.append([name, len(v), num(np.percentile(v, 50), ".2f"), num(np.percentile(v, 99), ".2f"), num(v.max(), ".2f")])
    return figure_html(_latency_figure(updates)) + html_table(["part", "updates", "p50 [ms]", "p99 [ms]", "max [ms]"], rows) + (
        '<p class="note">Over a whole sweep: benchmarks/online_update.py.</p>')


def render_online(art: Artefact) -> Section:
    """The online stage's section (see the module docstring)."""
    parts: list[tuple[str, str, Callable[[], str]]] = []
    summary = _read(art, SUMMARY_TOPIC, OnlineSummary)
    if not summary:
        return Section(stage="online", title="Online swing modification", html=missing_note(SUMMARY_TOPIC))
    s = summary[0]
    sweeps: list[OnlineSweep] = []
    updates: list[OnlineUpdate] = []
    parts.append(("Plan and schedule", SUMMARY_TOPIC, lambda: _summary_html(s)))
    parts.append(("The single case", CASES_TOPIC, lambda: _cases_html(_read(art, CASES_TOPIC, OnlineCase))))

    def load() -> str:
        sweeps.extend(_read(art, SWEEP_TOPIC, OnlineSweep))
        updates.extend(_read(art, UPDATES_TOPIC, OnlineUpdate))
        return ""

    parts.append(("", SWEEP_TOPIC, load))
    parts.append(("Figs. 13 and 14", UPDATES_TOPIC, lambda: _figures_html(updates, s, sweeps) + _updates_html(updates)))
    parts.append(("Feasible rates beside the paper's", SWEEP_TOPIC, lambda: _rates_html(sweeps, s)))
    parts.append(("Success maps", SWEEP_TOPIC, lambda: _maps_html(sweeps)))
    parts.append(("Update latency", UPDATES_TOPIC, lambda: _latency_html(updates)))
    html = "".join((f"<h3>{esc(title)}</h3>" if title else "") + guarded(topic, fn, "swingopt.Online*") for title, topic, fn in parts)
    return Section(stage="online", title="Online swing modification (Sec. IV-V)", html=html)
