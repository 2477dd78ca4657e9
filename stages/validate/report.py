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
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
import plotly.graph_objects as go

from swingopt.pipeline.errors import ArtefactError
from swingopt.reports import figures
from swingopt.reports.sections import Section
from swingopt.reports.sections.generic import DASH, esc, guarded, html_table, image_gallery, render_generic
from swingopt.reports.sections.generic import missing_note as _missing
from swingopt.reports.sections.generic import num as _num
from swingopt.stages.keypose.messages import SupportPolygon
from swingopt.stages.validate.messages import (
    COMPARE_TOPIC,
    ROBUSTNESS_TOPIC,
    RUNS_TOPIC,
    SAMPLES_TOPIC,
    SUMMARY_TOPIC,
    SUPPORT_TOPIC,
    FrictionCertificate,
    RobustnessTable,
    ValidateRun,
    ValidateSample,
    ValidateSeries,
    ValidateSummary,
    Verdict,
)

if TYPE_CHECKING:
    from swingopt.pipeline.artefacts import Artefact

T = TypeVar("T")
STAGE = "validate"
STRIP_PNG = "validate_strip.png"
GIF = "validate.gif"
ARM_JOINTS = tuple(f"RARM_JOINT{i}" for i in range(8))
STYLE = ("<style>.verdict-ok { color: #1e7b34; font-weight: 700; } .verdict-bad { color: #8a1c12; font-weight: 700; }"
         "table.robustness tr.failed td { background: var(--bad); }</style>")


def _guarded(topic: str, fn: Callable[[], str]) -> str:
    """Run one part's renderer; a malformed message gives a note instead of an exception."""
    return guarded(topic, fn, "validate")


def read_all(art: Artefact, topic: str, cls: type[T]) -> tuple[list[T], str]:
    """Every message of ``topic`` as ``cls`` (``art.read``) and "", or no message and a note saying why
    (the channel is missing or empty, or a message does not follow its schema)."""
    if topic not in art.channels or art.channels[topic].message_count == 0:
        return [], _missing(topic)
    try:
        return [m for _, m in art.read(topic, cls)], ""
    except ArtefactError as e:
        return [], (f'<p class="note malformed">channel <code>{esc(topic)}</code> does not follow the validate schema '
                    f"({esc(e.problem)}); part left out</p>")


def _x(value: Any, factor: float) -> float | None:
    """``factor * value``, or None when value is None (a non-finite figure stored as null)."""
    return None if value is None else factor * value


def verdict_text(verdict: Verdict) -> str:
    """One line: SUCCESS, or FAILURE with its cause and time."""
    if verdict.success:
        return '<span class="verdict-ok">SUCCESS</span>'
    return (f'<span class="verdict-bad">FAILURE: {esc(verdict.cause)}</span> at t = {_num(verdict.time_s)} s '
            f"&mdash; {esc(verdict.detail)}")


def _friction_text(fr: FrictionCertificate) -> str:
    peak = "beyond 3 (no friction holds it)" if fr.max_mu is None else _num(fr.max_mu, ".2f")
    if fr.first_above_s is None:
        return f"mu up to {peak} at {_num(fr.max_time_s)} s, within the floor's {_num(fr.floor_mu, '.2f')}"
    return (f"mu up to {peak} at {_num(fr.max_time_s)} s; above the floor's {_num(fr.floor_mu, '.2f')} for "
            f"{_num(fr.above_floor_s, '.2f')} s from {_num(fr.first_above_s)} s: the plan must slip or tip whatever tracks it")


def friction_html(fr: FrictionCertificate) -> str:
    """The friction coefficient the plan needs over time against the floor's."""
    t = np.array(fr.t, float)
    mu = np.array([np.nan if m is None else m for m in fr.mu], float)
    fig = _fig("Friction the plan needs (contact wrench cone of both soles)", "t [s]", "mu")
    fig.add_trace(go.Scatter(x=t, y=mu, mode="lines", name="least mu that holds the planned wrench"))
    fig.add_trace(go.Scatter(x=[t[0], t[-1]], y=[fr.floor_mu] * 2, mode="lines", name="floor mu", line={"dash": "dash"}))
    gaps = int(np.sum(~np.isfinite(mu)))
    note = f'<p class="note">{gaps} samples need more than mu = 3 or leave the soles (not drawn).</p>' if gaps else ""
    return figures.figure_html(fig) + note


def _mm(value: float | None) -> str:
    return _num(_x(value, 1000), ".1f")


def _cm(value: float | None) -> str:
    return _num(_x(value, 100), ".1f")


def verdict_html(summary: ValidateSummary) -> str:
    """The verdict and the key figures of the nominal run."""
    s, plan = summary.summary, summary.plan
    lifts = "; ".join(f"{side} {part}: " + (", ".join(f"{a:.2f}-{b:.2f} s" for a, b in iv) if iv else "none")
                      for side, parts in s.lift_off.items() for part, iv in parts.items())
    sat = s.saturated_steps
    rows = [
        ["verdict", (verdict_text(summary.verdict), "verdict")],
        ["normal speed at t_h: simulated / planned", f"{_num(s.speed_at_hit_m_s, '.2f')} / {_num(plan.speed_at_hit_m_s, '.2f')} m/s "
                                                    f"({_num(_x(s.speed_error_at_hit, 100), '+.1f')} %)"],
        ["peak normal speed: simulated / planned", f"{_num(s.peak_speed_m_s, '.2f')} m/s at {_num(s.peak_time_s)} s / "
                                                  f"{_num(s.peak_speed_plan_m_s, '.2f')} m/s at {_num(s.peak_time_plan_s)} s"],
        ["racket (sweet spot) position error at t_h", _num(_x(s.racket_error_at_hit_m, 1000), ".1f", "mm")],
        ["smallest ZMP margin to the support polygon", f"{_mm(s.min_zmp_margin_m)} mm at t = {_num(s.min_zmp_margin_time_s)} s"],
        ["ZMP tracking error (RMS / max)", f"{_mm(s.zmp_error_rms_m)} / {_mm(s.zmp_error_max_m)} mm"],
        ["largest sole slip (left / right)", f"{_cm(s.max_slip_m['left'])} / {_cm(s.max_slip_m['right'])} cm, yaw "
                                             f"{_num(s.max_slip_yaw_deg['left'], '.1f')} / {_num(s.max_slip_yaw_deg['right'], '.1f')} deg"],
        ["toe / heel lift-off", str(lifts) or DASH],
        ["torque saturation", f"{_num(_x(s.saturated_fraction, 100), '.1f')} % of the steps; "
                              + (str(", ".join(f"{k} {v} ms" for k, v in sat.items())) or "no joint")],
        ["self-collision contacts", str(", ".join(f"{c.pair[0]}/{c.pair[1]} at {c.time_s:.3f} s" for c in summary.self_contacts))
         or "none"],
        ["non-sole floor contacts", str(", ".join(f"{c.link} at {c.time_s:.3f} s" for c in summary.non_sole_contacts)) or "none"],
        ["self-collision pairs checked", f"{len(summary.kept_pairs)} (touching in the initial pose, not checked: "
                                         f"{str(', '.join('/'.join(p) for p in summary.excluded_pairs)) or 'none'})"],
        ["friction the plan needs (its ground wrench in the soles' contact wrench cone)", _friction_text(plan.friction)],
        ["simulated swing / real-time factor", f"{_num(s.simulated_s, '.2f')} s / {_num(summary.realtime_factor, '.2f')}"],
    ]
    table = html_table(["quantity", "nominal run"], rows, cls="data verdict")
    if summary.failures:
        table += html_table(["cause", "time [s]", "detail"], [[str(f.cause), _num(f.time_s), str(f.detail)] for f in summary.failures],
                            cls="data failures")
    return table


def runs_html(runs: Sequence[ValidateRun]) -> str:
    """The nominal run and the variants side by side."""
    rows = []
    for r in runs:
        if r.kind == "robustness":
            continue
        s = r.summary
        rows.append([str(r.label), "on" if r.stabiliser else "off", "yes" if r.ball else "no", (verdict_text(r.verdict), "verdict"),
                     _num(s.speed_at_hit_m_s, ".2f"), _mm(s.min_zmp_margin_m), _cm(max(s.max_slip_m.values())),
                     _num(r.realtime_factor, ".2f")])
    return html_table(["run", "stabiliser", "ball", "verdict", "speed at t_h [m/s]", "min ZMP margin [mm]", "max slip [cm]", "RTF"],
                      rows, cls="data runs")


def _arr(samples: Sequence[ValidateSample], key: str) -> np.ndarray:
    return np.array([getattr(m, key) for m in samples], float)


def _fig(title: str, x: str, y: str) -> go.Figure:
    fig = go.Figure()
    fig.update_layout(template=figures.TEMPLATE, title=title, xaxis_title=x, yaxis_title=y, height=360,
                      margin=dict(l=60, r=20, t=50, b=50))
    return fig


def _closed(points: list[list[float]]) -> np.ndarray:
    c = np.array(points, float)
    return np.vstack([c, c[:1]])


def zmp_html(samples: Sequence[ValidateSample], support: SupportPolygon | None) -> str:
    """Planned against measured ZMP inside the support polygon (top view) and over time."""
    valid = np.array([m.zmp_valid for m in samples], bool)
    zmp, ref = _arr(samples, "zmp"), _arr(samples, "zmp_ref")
    fig = _fig("ZMP in the support polygon (top view)", "x [m]", "y [m]")
    if support is not None:
        for name, sole in (("left sole", support.left_sole), ("right sole", support.right_sole)):
            c = _closed(sole.corners_xy)
            fig.add_trace(go.Scatter(x=c[:, 0], y=c[:, 1], mode="lines", name=name, line=dict(color="#888")))
        h = _closed(support.hull_xy)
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


def torque_html(samples: Sequence[ValidateSample], summary: ValidateSummary) -> str:
    """Right-arm torques against their limits (cf. Fig. 9) and the largest ratio per joint."""
    names = list(summary.joint_names)
    effort = np.array(summary.effort_nm, float)
    t, tau = _arr(samples, "t"), _arr(samples, "tau")
    fig = _fig("Right-arm joint torques and their peak-torque limits (cf. Fig. 9)", "t [s]", "torque [N m]")
    for name in ARM_JOINTS:
        j = names.index(name)
        fig.add_trace(go.Scatter(x=t, y=tau[:, j], mode="lines", name=name))
    lim = effort[[names.index(n) for n in ARM_JOINTS]]
    for v in sorted(set(lim.round(1))):
        fig.add_hline(y=v, line=dict(color="#c33", dash="dash"))
        fig.add_hline(y=-v, line=dict(color="#c33", dash="dash"))
    ratio = summary.summary.max_torque_ratio
    order = sorted(ratio, key=lambda n: -ratio[n])
    bar = _fig("Largest |torque| / peak torque of every joint", "joint", "ratio")
    bar.add_trace(go.Bar(x=order, y=[ratio[n] for n in order], name="max ratio"))
    bar.add_hline(y=1.0, line=dict(color="#c33", dash="dash"))
    return figures.figure_html(fig) + figures.figure_html(bar)


def slip_html(samples: Sequence[ValidateSample]) -> str:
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


def speed_html(series: Sequence[ValidateSeries], hit_time: float) -> str:
    """Planned against simulated racket normal speed, every run."""
    fig = _fig("Racket sweet-spot normal speed: planned and simulated", "t [s]", "n^T v [m/s]")
    if series:
        s0 = series[0]
        fig.add_trace(go.Scatter(x=s0.t, y=s0.normal_speed_ref, mode="lines", name="planned", line=dict(color="#000", dash="dash")))
    for s in series:
        fig.add_trace(go.Scatter(x=s.t, y=s.normal_speed, mode="lines", name=f"simulated: {s.label}"))
    fig.add_vline(x=hit_time, line=dict(color="#888", dash="dot"))
    return figures.figure_html(fig)


def compare_html(series: Sequence[ValidateSeries]) -> str:
    """ZMP error and slip of every run (what the stabiliser and the ball change)."""
    fig = _fig("ZMP tracking error per run", "t [s]", "|ZMP - planned| [mm]")
    fig2 = _fig("Largest sole slip per run", "t [s]", "[cm]")
    for s in series:
        e = np.linalg.norm(np.array(s.zmp, float) - np.array(s.zmp_ref, float), axis=1)
        fig.add_trace(go.Scatter(x=s.t, y=1000 * e, mode="lines", name=s.label))
        fig2.add_trace(go.Scatter(x=s.t, y=100 * np.maximum(s.slip_left_m, s.slip_right_m), mode="lines", name=s.label))
    return figures.figure_html(fig) + figures.figure_html(fig2)


def _ball_rows(r: ValidateRun) -> list[list[Any]]:
    """The hit of one ball run: the ball, the contact, the exit and the joints it back-drove."""
    b = r.ball
    assert b is not None
    impacts = "; ".join(f"{i.joint}: {i.peak_rad_s:.2f} rad/s at {i.peak_time_s:.3f} s (limit {i.limit_rad_s:.1f}), "
                        f"{1000 * i.duration_s:.0f} ms above it" for i in r.impacts)
    return [["ball", f"{b.spec.mass_kg * 1000:.0f} g, r = {b.spec.radius_m * 1000:.0f} mm, e = {b.spec.restitution}, "
                     f"{b.spec.speed_m_s:.1f} m/s incoming"],
            ["hit", "yes" if b.hit else "NO (the racket missed the ball)"],
            ["contact", f"{_num(b.touched_at_s)} s to {_num(b.left_at_s)} s (planned t_h {_num(r.summary.hit_time_s)} s)"],
            ["exit speed", _num(b.exit_speed_m_s, ".2f", "m/s")],
            ["exit direction (unit, world)", str(", ".join(f"{v:+.3f}" for v in b.exit_direction)) if b.exit_direction else DASH],
            ["exit elevation / azimuth", f"{_num(b.exit_elevation_deg, '.1f')} / {_num(b.exit_azimuth_deg, '.1f')} deg"],
            ["joints back-driven by the impact (impact_overspeed, not a failure)", impacts or "none"],
            ["verdict with the ball", (verdict_text(r.verdict), "verdict")]]


def _balance_rows(nominal: ValidateRun, r: ValidateRun) -> list[list[Any]]:
    """The balance without and with the ball, over the run and after the hit."""
    sn, sb = nominal.summary, r.summary
    rows: list[list[Any]] = [
        ["min ZMP margin: without / with the ball", f"{_mm(sn.min_zmp_margin_m)} / {_mm(sb.min_zmp_margin_m)} mm"],
        ["ZMP error max: without / with", f"{_mm(sn.zmp_error_max_m)} / {_mm(sb.zmp_error_max_m)} mm"],
        ["max slip: without / with", f"{_cm(max(sn.max_slip_m.values()))} / {_cm(max(sb.max_slip_m.values()))} cm"]]
    an, ab = sn.after_hit, sb.after_hit
    if an is None or ab is None:
        return rows + [["after the hit", "a run ended before t_h + 0.3 s: no post-hit comparison"]]
    w = ab.window_s
    return rows + [[f"after the hit ({w[0]:.2f}-{w[1]:.2f} s): max ZMP error without / with",
                    f"{_mm(an.zmp_error_max_m)} / {_mm(ab.zmp_error_max_m)} mm"],
                   ["after the hit: min ZMP margin without / with", f"{_mm(an.min_zmp_margin_m)} / {_mm(ab.min_zmp_margin_m)} mm"],
                   ["after the hit: sole slip without / with (largest)",
                    f"{_num(100 * max(an.slip_m.values()), '.2f')} / {_num(100 * max(ab.slip_m.values()), '.2f')} cm"],
                   ["after the hit: root roll/pitch change without / with",
                    f"{_num(an.root_tilt_change_deg, '.2f')} / {_num(ab.root_tilt_change_deg, '.2f')} deg"]]


def ball_html(runs: Sequence[ValidateRun]) -> str:
    """The ball hit: exit speed and direction, the back-driven joints, and the balance with and without the ball."""
    with_ball = [r for r in runs if r.ball is not None]
    if not with_ball:
        return '<p class="note">no run with the ball (validate.variants has no <code>ball</code>)</p>'
    nominal = next((r for r in runs if r.kind == "nominal"), None)
    rows = []
    for r in with_ball:
        rows += _ball_rows(r) + ([] if nominal is None else _balance_rows(nominal, r))
    return html_table(["quantity", "value"], rows, cls="data ball")


def robustness_html(table: RobustnessTable) -> str:
    """How many perturbed runs succeed, per family and per run."""
    fam = [[str(k), f"{v.successes} / {v.runs}"] for k, v in table.families.items()]
    head = html_table(["perturbation", "successes / runs"], fam + [["all", f"{table.successes} / {table.runs}"]], cls="data robustness")
    rows = [[str(r.label), "success" if r.success else str(r.cause), _num(r.time_s), str(r.detail), _num(r.speed_at_hit_m_s, ".2f"),
             _cm(r.max_slip_m), _mm(r.min_zmp_margin_m)] for r in table.rows]
    return head + html_table(["run", "verdict", "time [s]", "detail", "speed at t_h [m/s]", "max slip [cm]", "min ZMP margin [mm]"],
                             rows, cls="data robustness")


def _pictures(art: Artefact) -> list[str]:
    parts = ["<h3>Executed swing (cf. Fig. 8)</h3>",
             image_gallery([("executed swing", art.attachments[STRIP_PNG])]) if STRIP_PNG in art.attachments
             else f'<p class="note">no <code>{STRIP_PNG}</code> attachment</p>']
    if GIF in art.attachments:
        uri = "data:image/gif;base64," + base64.b64encode(art.attachments[GIF]).decode()
        parts.append(f'<p><img alt="animation of the run" src="{uri}"></p>')
    return parts


def render_validate(art: Artefact) -> Section:
    """Render one validate artefact (see the module docstring)."""
    summaries, note = read_all(art, SUMMARY_TOPIC, ValidateSummary)
    if not summaries:
        sec = render_generic(art)
        return Section(stage=STAGE, title="PyBullet validation", html=note + sec.html)
    summary = summaries[0]
    runs, runs_note = read_all(art, RUNS_TOPIC, ValidateRun)
    series, series_note = read_all(art, COMPARE_TOPIC, ValidateSeries)
    samples, samples_note = read_all(art, SAMPLES_TOPIC, ValidateSample)
    supports, _ = read_all(art, SUPPORT_TOPIC, SupportPolygon)
    support = supports[0] if supports else None
    parts = [STYLE, '<div class="validate">', "<h3>Verdict</h3>", _guarded(SUMMARY_TOPIC, lambda: verdict_html(summary)),
             "<h3>With and without the stabiliser and the ball</h3>", _guarded(RUNS_TOPIC, lambda: runs_html(runs)) if runs else runs_note]
    if series:
        parts.append(_guarded(COMPARE_TOPIC, lambda: compare_html(series)))
    parts += _pictures(art)
    if samples:
        parts += ["<h3>ZMP: planned and measured</h3>", _guarded(SAMPLES_TOPIC, lambda: zmp_html(samples, support)),
                  "<h3>Joint torques against the limits</h3>", _guarded(SAMPLES_TOPIC, lambda: torque_html(samples, summary)),
                  "<h3>Slip and lift-off</h3>", _guarded(SAMPLES_TOPIC, lambda: slip_html(samples))]
    else:
        parts.append(samples_note)
    parts += ["<h3>Friction the plan needs</h3>", _guarded(SUMMARY_TOPIC, lambda: friction_html(summary.plan.friction)),
              "<h3>Racket speed: planned and simulated</h3>",
              _guarded(COMPARE_TOPIC, lambda: speed_html(series, summary.plan.hit_time_s)) if series else series_note,
              "<h3>Ball contact (cf. Fig. 12)</h3>", _guarded(RUNS_TOPIC, lambda: ball_html(runs)) if runs else runs_note]
    parts.append("<h3>Robustness</h3>")
    if ROBUSTNESS_TOPIC in art.channels:
        tables, rob_note = read_all(art, ROBUSTNESS_TOPIC, RobustnessTable)
        parts.append(_guarded(ROBUSTNESS_TOPIC, lambda: robustness_html(tables[0])) if tables else rob_note)
    else:
        parts.append('<p class="note">robustness runs were not requested (<code>validate.robustness.enabled=true</code>)</p>')
    parts.append("</div>")
    v = summary.verdict
    title = "PyBullet validation: " + ("success" if v.success else f"failure ({v.cause})")
    return Section(stage=STAGE, title=title, html="".join(parts))
