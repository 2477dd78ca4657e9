"""Section renderer for the ``validate`` stage (the swing in PyBullet with the ZMP stabiliser).

Shows the verdict of the nominal run and the figures of issue 4:

* the verdict, its cause and time, and the key figures (speed at t_h against the plan,
  racket error, ZMP margin, slip, lift-off, torque saturation, real-time factor);
* the runs side by side: nominal, stabiliser off, with the ball (and their verdicts);
* planned against measured ZMP inside the support polygon;
* joint torques against their limits (right arm, as in the paper's Fig. 9) and the
  largest torque ratio of every joint;
* sole slip and toe/heel lift-off over time;
* planned against simulated racket normal speed (all runs);
* the ball hit: exit speed and direction, and the balance with and without the ball;
* the robustness table (when the stage ran it);
* the snapshot strip of the executed swing (the paper's Fig. 8) and the optional GIF.

A missing or malformed channel gives a note instead of an exception.
"""

from __future__ import annotations

import base64
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import plotly.graph_objects as go

from swingopt.reports import figures
from swingopt.reports.sections import Section
from swingopt.reports.sections.generic import DASH, guarded, missing_note as _missing, num as _num, esc, html_table, image_gallery, render_generic

if TYPE_CHECKING:
    from swingopt.pipeline.artefacts import Artefact

STAGE = "validate"
SUMMARY_TOPIC = "/validate/summary"
SAMPLES_TOPIC = "/validate/samples"
RUNS_TOPIC = "/validate/runs"
COMPARE_TOPIC = "/validate/compare"
ROBUSTNESS_TOPIC = "/validate/robustness"
SUPPORT_TOPIC = "/validate/support"
STRIP_PNG = "validate_strip.png"
GIF = "validate.gif"
ARM_JOINTS = tuple(f"RARM_JOINT{i}" for i in range(8))
STYLE = ("<style>.verdict-ok { color: #1e7b34; font-weight: 700; } .verdict-bad { color: #8a1c12; font-weight: 700; }"
         "table.robustness tr.failed td { background: var(--bad); }</style>")

def _guarded(topic: str, fn: Callable[[], str]) -> str:
    """Run one part's renderer; a malformed message gives a note instead of an exception."""
    return guarded(topic, fn, "validate")


def _first(art: Artefact, topic: str) -> dict | None:
    if topic not in art.channels:
        return None
    msgs = art.messages(topic)
    return msgs[0][1] if msgs else None


def _all(art: Artefact, topic: str) -> list[dict]:
    return [m for _, m in art.messages(topic)] if topic in art.channels else []








def _x(value: Any, factor: float) -> float | None:
    """``factor * value``, or None when value is None (a non-finite figure stored as null)."""
    return None if value is None else factor * value


def verdict_text(verdict: Mapping[str, Any]) -> str:
    """One line: SUCCESS, or FAILURE with its cause and time."""
    if verdict["success"]:
        return '<span class="verdict-ok">SUCCESS</span>'
    return (f'<span class="verdict-bad">FAILURE: {esc(verdict["cause"])}</span> at t = {_num(verdict["time_s"])} s '
            f"&mdash; {esc(verdict['detail'])}")


def _friction_text(fr: Mapping[str, Any] | None) -> str:
    if not fr:
        return DASH
    peak = "beyond 3 (no friction holds it)" if fr.get("max_mu") is None else _num(fr["max_mu"], ".2f")
    if fr.get("first_above_s") is None:
        return f"mu up to {peak} at {_num(fr['max_time_s'])} s, within the floor's {_num(fr['floor_mu'], '.2f')}"
    return (f"mu up to {peak} at {_num(fr['max_time_s'])} s; above the floor's {_num(fr['floor_mu'], '.2f')} for "
            f"{_num(fr['above_floor_s'], '.2f')} s from {_num(fr['first_above_s'])} s: the plan must slip or tip whatever tracks it")


def friction_html(fr: Mapping[str, Any]) -> str:
    """The friction coefficient the plan needs over time against the floor's."""
    t = np.array(fr["t"], float)
    mu = np.array([np.nan if m is None else m for m in fr["mu"]], float)
    fig = _fig("Friction the plan needs (contact wrench cone of both soles)", "t [s]", "mu")
    fig.add_trace(go.Scatter(x=t, y=mu, mode="lines", name="least mu that holds the planned wrench"))
    fig.add_trace(go.Scatter(x=[t[0], t[-1]], y=[fr["floor_mu"]] * 2, mode="lines", name="floor mu", line={"dash": "dash"}))
    gaps = int(np.sum(~np.isfinite(mu)))
    note = f'<p class="note">{gaps} samples need more than mu = 3 or leave the soles (not drawn).</p>' if gaps else ""
    return figures.figure_html(fig) + note


def verdict_html(summary: Mapping[str, Any]) -> str:
    """The verdict and the key figures of the nominal run."""
    s, plan = summary["summary"], summary["plan"]
    lift = s.get("lift_off", {})
    lifts = "; ".join(f"{side} {part}: " + (", ".join(f"{a:.2f}-{b:.2f} s" for a, b in iv) if iv else "none")
                      for side, parts in lift.items() for part, iv in parts.items())
    sat = s.get("saturated_steps") or {}
    rows = [
        ["verdict", (verdict_text(summary["verdict"]), "verdict")],
        ["normal speed at t_h: simulated / planned", f"{_num(s.get('speed_at_hit_m_s'), '.2f')} / {_num(plan['speed_at_hit_m_s'], '.2f')} m/s "
                                                    f"({_num(_x(s['speed_error_at_hit'], 100) if 'speed_error_at_hit' in s else None, '+.1f')} %)"],
        ["peak normal speed: simulated / planned", f"{_num(s.get('peak_speed_m_s'), '.2f')} m/s at {_num(s.get('peak_time_s'))} s / "
                                                  f"{_num(s.get('peak_speed_plan_m_s'), '.2f')} m/s at {_num(s.get('peak_time_plan_s'))} s"],
        ["racket (sweet spot) position error at t_h", _num(_x(s["racket_error_at_hit_m"], 1000) if "racket_error_at_hit_m" in s else None, ".1f", "mm")],
        ["smallest ZMP margin to the support polygon", f"{_num(_x(s['min_zmp_margin_m'], 1000), '.1f')} mm at t = {_num(s.get('min_zmp_margin_time_s'))} s"],
        ["ZMP tracking error (RMS / max)", f"{_num(_x(s['zmp_error_rms_m'], 1000), '.1f')} / {_num(_x(s['zmp_error_max_m'], 1000), '.1f')} mm"],
        ["largest sole slip (left / right)", f"{_num(_x(s['max_slip_m']['left'], 100), '.1f')} / {_num(_x(s['max_slip_m']['right'], 100), '.1f')} cm, "
                                             f"yaw {_num(s['max_slip_yaw_deg']['left'], '.1f')} / {_num(s['max_slip_yaw_deg']['right'], '.1f')} deg"],
        ["toe / heel lift-off", str(lifts) or DASH],
        ["torque saturation", f"{_num(_x(s['saturated_fraction'], 100), '.1f')} % of the steps; " + (str(", ".join(f"{k} {v} ms" for k, v in sat.items())) or "no joint")],
        ["self-collision contacts", str(", ".join(f"{c['pair'][0]}/{c['pair'][1]} at {c['time_s']:.3f} s" for c in summary["self_contacts"])) or "none"],
        ["non-sole floor contacts", str(", ".join(f"{c['link']} at {c['time_s']:.3f} s" for c in summary["non_sole_contacts"])) or "none"],
        ["self-collision pairs checked", f"{len(summary['kept_pairs'])} (touching in the initial pose, not checked: "
                                         f"{str(', '.join('/'.join(p) for p in summary['excluded_pairs'])) or 'none'})"],
        ["friction the plan needs (its ground wrench in the soles' contact wrench cone)", _friction_text(plan.get("friction"))],
        ["simulated swing / real-time factor", f"{_num(s['simulated_s'], '.2f')} s / {_num(summary['realtime_factor'], '.2f')}"],
    ]
    failures = summary.get("failures") or []
    table = html_table(["quantity", "nominal run"], rows, cls="data verdict")
    if failures:
        table += html_table(["cause", "time [s]", "detail"], [[str(f["cause"]), _num(f["time_s"]), str(f["detail"])] for f in failures],
                            cls="data failures")
    return table


def runs_html(runs: Sequence[Mapping[str, Any]]) -> str:
    """The nominal run and the variants side by side."""
    rows = []
    for r in runs:
        if r["kind"] == "robustness":
            continue
        s = r["summary"]
        rows.append([str(r["label"]), "on" if r["stabiliser"] else "off", "yes" if r.get("ball") else "no", (verdict_text(r["verdict"]), "verdict"),
                     _num(s.get("speed_at_hit_m_s"), ".2f"), _num(_x(s["min_zmp_margin_m"], 1000), ".1f"),
                     _num(100 * max(s["max_slip_m"].values()), ".1f"), _num(r["realtime_factor"], ".2f")])
    return html_table(["run", "stabiliser", "ball", "verdict", "speed at t_h [m/s]", "min ZMP margin [mm]", "max slip [cm]", "RTF"],
                      rows, cls="data runs")


def _arr(samples: Sequence[Mapping[str, Any]], key: str) -> np.ndarray:
    return np.array([m[key] for m in samples], float)


def _fig(title: str, x: str, y: str) -> go.Figure:
    fig = go.Figure()
    fig.update_layout(template=figures.TEMPLATE, title=title, xaxis_title=x, yaxis_title=y, height=360,
                      margin=dict(l=60, r=20, t=50, b=50))
    return fig


def zmp_html(samples: Sequence[Mapping[str, Any]], support: Mapping[str, Any] | None) -> str:
    """Planned against measured ZMP inside the support polygon (top view) and over time."""
    valid = np.array([m.get("zmp_valid", True) for m in samples], bool)
    zmp, ref = _arr(samples, "zmp"), _arr(samples, "zmp_ref")
    fig = _fig("ZMP in the support polygon (top view)", "x [m]", "y [m]")
    if support is not None:
        for side in ("left_sole", "right_sole"):
            c = np.array(support[side]["corners_xy"], float)
            c = np.vstack([c, c[:1]])
            fig.add_trace(go.Scatter(x=c[:, 0], y=c[:, 1], mode="lines", name=side.replace("_", " "), line=dict(color="#888")))
        h = np.array(support["hull_xy"], float)
        h = np.vstack([h, h[:1]])
        fig.add_trace(go.Scatter(x=h[:, 0], y=h[:, 1], mode="lines", name="support polygon", line=dict(color="#444", dash="dot")))
    fig.add_trace(go.Scatter(x=ref[:, 0], y=ref[:, 1], mode="lines", name="planned ZMP"))
    fig.add_trace(go.Scatter(x=zmp[valid, 0], y=zmp[valid, 1], mode="lines", name="measured ZMP (sole forces)"))
    fig.update_yaxes(scaleanchor="x", scaleratio=1)
    t = _arr(samples, "t")
    fig2 = _fig("ZMP over time", "t [s]", "[m]")
    for i, axis in enumerate("xy"):
        fig2.add_trace(go.Scatter(x=t, y=ref[:, i], mode="lines", name=f"planned {axis}"))
        fig2.add_trace(go.Scatter(x=t[valid], y=zmp[valid, i], mode="lines", name=f"measured {axis}"))
    return figures.figure_html(fig) + figures.figure_html(fig2)


def torque_html(samples: Sequence[Mapping[str, Any]], summary: Mapping[str, Any]) -> str:
    """Right-arm torques against their limits (cf. Fig. 9) and the largest ratio per joint."""
    names = list(summary["joint_names"])
    effort = np.array(summary["effort_nm"], float)
    t, tau = _arr(samples, "t"), _arr(samples, "tau")
    fig = _fig("Right-arm joint torques and their peak-torque limits (cf. Fig. 9)", "t [s]", "torque [N m]")
    for name in ARM_JOINTS:
        j = names.index(name)
        fig.add_trace(go.Scatter(x=t, y=tau[:, j], mode="lines", name=name))
    lim = effort[[names.index(n) for n in ARM_JOINTS]]
    for v in sorted(set(lim.round(1))):
        fig.add_hline(y=v, line=dict(color="#c33", dash="dash"))
        fig.add_hline(y=-v, line=dict(color="#c33", dash="dash"))
    ratio = summary["summary"]["max_torque_ratio"]
    order = sorted(ratio, key=lambda n: -ratio[n])
    bar = _fig("Largest |torque| / peak torque of every joint", "joint", "ratio")
    bar.add_trace(go.Bar(x=order, y=[ratio[n] for n in order], name="max ratio"))
    bar.add_hline(y=1.0, line=dict(color="#c33", dash="dash"))
    return figures.figure_html(fig) + figures.figure_html(bar)


def slip_html(samples: Sequence[Mapping[str, Any]], support: Mapping[str, Any] | None) -> str:
    """Sole slip (translation, yaw) and toe/heel heights over time."""
    t = _arr(samples, "t")
    xy, yaw = _arr(samples, "sole_xy"), _arr(samples, "sole_yaw")
    fig = _fig("Sole slip", "t [s]", "[cm] / [deg]")
    for i, side in enumerate(("left", "right")):
        fig.add_trace(go.Scatter(x=t, y=100 * np.linalg.norm(xy[:, i] - xy[0, i], axis=1), mode="lines", name=f"{side} translation [cm]"))
        fig.add_trace(go.Scatter(x=t, y=np.degrees(yaw[:, i] - yaw[0, i]), mode="lines", name=f"{side} yaw [deg]"))
    toe, heel = _arr(samples, "toe_height"), _arr(samples, "heel_height")
    fig2 = _fig("Toe and heel height (lift-off)", "t [s]", "height [mm]")
    for i, side in enumerate(("left", "right")):
        fig2.add_trace(go.Scatter(x=t, y=1000 * toe[:, i], mode="lines", name=f"{side} toe"))
        fig2.add_trace(go.Scatter(x=t, y=1000 * heel[:, i], mode="lines", name=f"{side} heel"))
    fz = _arr(samples, "foot_fz")
    fig3 = _fig("Sole normal forces", "t [s]", "[N]")
    for i, side in enumerate(("left", "right")):
        fig3.add_trace(go.Scatter(x=t, y=fz[:, i], mode="lines", name=side))
    return figures.figure_html(fig) + figures.figure_html(fig2) + figures.figure_html(fig3)


def speed_html(series: Sequence[Mapping[str, Any]], hit_time: float) -> str:
    """Planned against simulated racket normal speed, every run."""
    fig = _fig("Racket sweet-spot normal speed: planned and simulated", "t [s]", "n^T v [m/s]")
    if series:
        s0 = series[0]
        fig.add_trace(go.Scatter(x=s0["t"], y=s0["normal_speed_ref"], mode="lines", name="planned", line=dict(color="#000", dash="dash")))
    for s in series:
        fig.add_trace(go.Scatter(x=s["t"], y=s["normal_speed"], mode="lines", name=f"simulated: {s['label']}"))
    fig.add_vline(x=hit_time, line=dict(color="#888", dash="dot"))
    return figures.figure_html(fig)


def compare_html(series: Sequence[Mapping[str, Any]]) -> str:
    """ZMP error and slip of every run (what the stabiliser and the ball change)."""
    fig = _fig("ZMP tracking error per run", "t [s]", "|ZMP - planned| [mm]")
    fig2 = _fig("Largest sole slip per run", "t [s]", "[cm]")
    for s in series:
        e = np.linalg.norm(np.array(s["zmp"], float) - np.array(s["zmp_ref"], float), axis=1)
        fig.add_trace(go.Scatter(x=s["t"], y=1000 * e, mode="lines", name=s["label"]))
        fig2.add_trace(go.Scatter(x=s["t"], y=100 * np.maximum(s["slip_left_m"], s["slip_right_m"]), mode="lines", name=s["label"]))
    return figures.figure_html(fig) + figures.figure_html(fig2)


def ball_html(runs: Sequence[Mapping[str, Any]]) -> str:
    """The ball hit: exit speed and direction, and the balance with and without the ball."""
    with_ball = [r for r in runs if r.get("ball")]
    if not with_ball:
        return '<p class="note">no run with the ball (validate.variants has no <code>ball</code>)</p>'
    nominal = next((r for r in runs if r["kind"] == "nominal"), None)
    rows = []
    for r in with_ball:
        b = r["ball"]
        rows += [["ball", f"{b['spec']['mass_kg'] * 1000:.0f} g, r = {b['spec']['radius_m'] * 1000:.0f} mm, e = {b['spec']['restitution']}, "
                          f"{b['spec']['speed_m_s']:.1f} m/s incoming"],
                 ["hit", "yes" if b["hit"] else "NO (the racket missed the ball)"],
                 ["contact", f"{_num(b.get('touched_at_s'))} s to {_num(b.get('left_at_s'))} s (planned t_h {_num(r['summary']['hit_time_s'])} s)"],
                 ["exit speed", _num(b.get("exit_speed_m_s"), ".2f", "m/s")],
                 ["exit direction (unit, world)", str(", ".join(f"{v:+.3f}" for v in b["exit_direction"])) if "exit_direction" in b else DASH],
                 ["exit elevation / azimuth", f"{_num(b.get('exit_elevation_deg'), '.1f')} / {_num(b.get('exit_azimuth_deg'), '.1f')} deg"],
                 ["verdict with the ball", (verdict_text(r["verdict"]), "verdict")]]
        if nominal is not None:
            sn, sb = nominal["summary"], r["summary"]
            rows += [["min ZMP margin: without / with the ball", f"{_num(_x(sn['min_zmp_margin_m'], 1000), '.1f')} / {_num(_x(sb['min_zmp_margin_m'], 1000), '.1f')} mm"],
                     ["ZMP error max: without / with", f"{_num(_x(sn['zmp_error_max_m'], 1000), '.1f')} / {_num(_x(sb['zmp_error_max_m'], 1000), '.1f')} mm"],
                     ["max slip: without / with", f"{_num(100 * max(sn['max_slip_m'].values()), '.1f')} / {_num(100 * max(sb['max_slip_m'].values()), '.1f')} cm"]]
            an, ab = sn.get("after_hit"), sb.get("after_hit")
            if an and ab:
                w = ab["window_s"]
                rows += [[f"after the hit ({w[0]:.2f}-{w[1]:.2f} s): max ZMP error without / with",
                          f"{_num(_x(an['zmp_error_max_m'], 1000), '.1f')} / {_num(_x(ab['zmp_error_max_m'], 1000), '.1f')} mm"],
                         ["after the hit: min ZMP margin without / with",
                          f"{_num(_x(an['min_zmp_margin_m'], 1000), '.1f')} / {_num(_x(ab['min_zmp_margin_m'], 1000), '.1f')} mm"],
                         ["after the hit: sole slip without / with (largest)",
                          f"{_num(100 * max(an['slip_m'].values()), '.2f')} / {_num(100 * max(ab['slip_m'].values()), '.2f')} cm"],
                         ["after the hit: root roll/pitch change without / with",
                          f"{_num(an['root_tilt_change_deg'], '.2f')} / {_num(ab['root_tilt_change_deg'], '.2f')} deg"]]
            else:
                rows.append(["after the hit", "a run ended before t_h + 0.3 s: no post-hit comparison"])
    return html_table(["quantity", "value"], rows, cls="data ball")


def robustness_html(table: Mapping[str, Any]) -> str:
    """How many perturbed runs succeed, per family and per run."""
    fam = [[str(k), f"{v['successes']} / {v['runs']}"] for k, v in table["families"].items()]
    head = html_table(["perturbation", "successes / runs"], fam + [["all", f"{table['successes']} / {table['runs']}"]], cls="data robustness")
    rows = [[str(r["label"]), "success" if r["success"] else str(r["cause"]), _num(r["time_s"]), str(r["detail"]),
             _num(r.get("speed_at_hit_m_s"), ".2f"), _num(_x(r["max_slip_m"], 100), ".1f"), _num(_x(r["min_zmp_margin_m"], 1000), ".1f")]
            for r in table["rows"]]
    return head + html_table(["run", "verdict", "time [s]", "detail", "speed at t_h [m/s]", "max slip [cm]", "min ZMP margin [mm]"],
                             rows, cls="data robustness")


def render_validate(art: Artefact) -> Section:
    """Render one validate artefact (see the module docstring)."""
    summary = _first(art, SUMMARY_TOPIC)
    if summary is None:
        sec = render_generic(art)
        return Section(stage=STAGE, title="PyBullet validation", html=_missing(SUMMARY_TOPIC) + sec.html)
    parts = [STYLE, '<div class="validate">', "<h3>Verdict</h3>", _guarded(SUMMARY_TOPIC, lambda: verdict_html(summary))]
    runs = _all(art, RUNS_TOPIC)
    series = _all(art, COMPARE_TOPIC)
    parts += ["<h3>With and without the stabiliser and the ball</h3>",
              _guarded(RUNS_TOPIC, lambda: runs_html(runs)) if runs else _missing(RUNS_TOPIC)]
    if series:
        parts.append(_guarded(COMPARE_TOPIC, lambda: compare_html(series)))
    parts.append("<h3>Executed swing (cf. Fig. 8)</h3>")
    parts.append(image_gallery([("executed swing", art.attachments[STRIP_PNG])]) if STRIP_PNG in art.attachments
                 else f'<p class="note">no <code>{STRIP_PNG}</code> attachment</p>')
    if GIF in art.attachments:
        uri = "data:image/gif;base64," + base64.b64encode(art.attachments[GIF]).decode()
        parts.append(f'<p><img alt="animation of the run" src="{uri}"></p>')
    samples = _all(art, SAMPLES_TOPIC)
    support = _first(art, SUPPORT_TOPIC)
    if samples:
        parts += ["<h3>ZMP: planned and measured</h3>", _guarded(SAMPLES_TOPIC, lambda: zmp_html(samples, support)),
                  "<h3>Joint torques against the limits</h3>", _guarded(SAMPLES_TOPIC, lambda: torque_html(samples, summary)),
                  "<h3>Slip and lift-off</h3>", _guarded(SAMPLES_TOPIC, lambda: slip_html(samples, support))]
    else:
        parts.append(_missing(SAMPLES_TOPIC))
    fr = summary["plan"].get("friction")
    if fr:
        parts += ["<h3>Friction the plan needs</h3>", _guarded(SUMMARY_TOPIC, lambda: friction_html(fr))]
    parts += ["<h3>Racket speed: planned and simulated</h3>",
              _guarded(COMPARE_TOPIC, lambda: speed_html(series, float(summary["plan"]["hit_time_s"]))) if series else _missing(COMPARE_TOPIC),
              "<h3>Ball contact (cf. Fig. 12)</h3>", _guarded(RUNS_TOPIC, lambda: ball_html(runs))]
    rob = _first(art, ROBUSTNESS_TOPIC)
    parts.append("<h3>Robustness</h3>")
    parts.append(_guarded(ROBUSTNESS_TOPIC, lambda: robustness_html(rob)) if rob is not None
                 else '<p class="note">robustness runs were not requested (<code>validate.robustness.enabled=true</code>)</p>')
    parts.append("</div>")
    v = summary["verdict"]
    title = "PyBullet validation: " + ("success" if v["success"] else f"failure ({v['cause']})")
    return Section(stage=STAGE, title=title, html="".join(parts))
