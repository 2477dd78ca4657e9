"""Section renderer for the ``offline`` stage (the B-spline swing NLP of Sec. III).

Shows, for one offline artefact (one preset; a run may hold two, each gets its
own section):

* our hitting time, peak normal speed and speed at t_h against the paper's
  (t_h = 1.596 s, 14.6 m/s), the kinematic speed bound, the achieved/bound
  ratio, the constraints binding at t_h and the solve statistics;
* the snapshot strip of the swing (``swing_strip.png``, the paper's Fig. 4);
* the eight right-arm joint velocities with their limits (Fig. 5);
* the racket normal speed with t_h and the peak (Fig. 6);
* the ZMP path and the COM ground projection inside the support polygon;
* the worst margin of every constraint family (violated rows in red);
* the multi-start spread (``/offline/starts``: best / median / worst of the verified starts, one row per start);
* the solver's convergence (speed and worst violation per iteration).

Every part is drawn from its own channel; a missing channel gives a note and a
malformed one a note naming the problem, so one bad channel does not hide the
rest. An ``offline`` artefact holding none of these channels is shown as the
generic section.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
import torch

from swingopt.pipeline.errors import ArtefactError
from swingopt.reports import figures
from swingopt.reports.sections import Section
from swingopt.reports.sections.generic import DASH, esc, fmt_sci, guarded, html_table, image_gallery, render_generic
from swingopt.reports.sections.generic import missing_note as _missing
from swingopt.reports.sections.generic import num as _num
from swingopt.stages.keypose.messages import SupportPolygon
from swingopt.stages.offline.families.zmp import edge_distances, edge_half_planes
from swingopt.stages.offline.messages import (
    MARGINS_TOPIC,
    SAMPLES_TOPIC,
    SOLVER_TOPIC,
    SPLINE_TOPIC,
    STARTS_TOPIC,
    SUMMARY_TOPIC,
    SUPPORT_TOPIC,
    BSplineMessage,
    ConstraintMargins,
    OfflineSummary,
    SolverLog,
    StartsLog,
    SwingSample,
)

if TYPE_CHECKING:
    from swingopt.pipeline.artefacts import Artefact

T = TypeVar("T")

STAGE = "offline"
TOPICS = (SPLINE_TOPIC, SAMPLES_TOPIC, MARGINS_TOPIC, SOLVER_TOPIC, SUMMARY_TOPIC, SUPPORT_TOPIC)
STRIP_PNG = "swing_strip.png"
ARM_JOINTS: tuple[str, ...] = tuple(f"RARM_JOINT{i}" for i in range(8))
"""The joints of the paper's Fig. 5."""
PAPER: dict[str, float] = {"hit_time_s": 1.596, "peak_speed_m_s": 14.6}
"""The paper's figures, used where the summary carries none."""

STYLE = (
    "<style>"
    "table.margins tr.violated td { background: var(--bad); color: #8a1c12; font-weight: 600; }"
    "table.margins td.ok { color: #1e7b34; } table.margins td.hard { font-weight: 600; }"
    "</style>"
)


# --------------------------------------------------------------------------- reading


@dataclass(frozen=True)
class Channel:
    """One channel read as its message type.

    Attributes:
        value: the first message (None when the channel is missing, empty or malformed).
        note: "" when read; else a note saying why it is not.
    """

    value: Any
    note: str


def read_channel(art: Artefact, topic: str, cls: type[T]) -> Channel:
    """The first message of ``topic`` as ``cls`` (``art.read_first``), or a note when it is missing or malformed."""
    if topic not in art.channels or art.channels[topic].message_count == 0:
        return Channel(None, _missing(topic))
    try:
        return Channel(art.read_first(topic, cls), "")
    except ArtefactError as e:
        return Channel(None, f'<p class="note malformed">channel <code>{esc(topic)}</code> does not follow the offline schema '
                             f"({esc(e.problem)}); part left out</p>")


def read_summary(art: Artefact) -> OfflineSummary | None:
    """The artefact's offline summary, or None."""
    return read_channel(art, SUMMARY_TOPIC, OfflineSummary).value


def _guarded(topic: str, fn: Callable[[], str]) -> str:
    """Run one part's renderer; a malformed message gives a note instead of an exception."""
    return guarded(topic, fn, "offline")


def _diff(ours: Any, paper: Any, fmt: str) -> str:
    """``ours - paper`` with the relative difference, or ``–``."""
    try:
        o, p = float(ours), float(paper)
    except (TypeError, ValueError):
        return DASH
    d = o - p
    rel = f" ({100.0 * d / p:+.1f} %)" if p else ""
    return f"{d:+{fmt}}{rel}"


def _setting(value: Any) -> str:
    return value if isinstance(value, str) else json.dumps(value)


def paper_figures(summary: OfflineSummary | None) -> dict[str, float]:
    """The paper's figures: :data:`PAPER` updated by those the summary carries."""
    return {**PAPER, **(summary.paper if summary is not None else {})}


# --------------------------------------------------------------------------- tables


def comparison_table_html(summary: OfflineSummary) -> str:
    """Our t_h, peak normal speed (and its time) and speed at t_h against the paper's."""
    paper = paper_figures(summary)
    rows = []
    for label, ours, key, fmt in (("hitting time t_h [s]", summary.hit_time_s, "hit_time_s", ".3f"),
                                  ("peak normal speed [m/s]", summary.peak_speed_m_s, "peak_speed_m_s", ".2f"),
                                  ("time of the peak [s]", summary.peak_time_s, "peak_time_s", ".3f"),
                                  ("normal speed at t_h [m/s]", summary.speed_at_hit_m_s, "speed_at_hit_m_s", ".2f")):
        rows.append([label, _num(ours, fmt), _num(paper.get(key), fmt), _diff(ours, paper.get(key), fmt)])
    table = html_table(["quantity", "this run", "paper", "difference"], rows, cls="data comparison")
    if paper.get("speed_at_hit_m_s") is None:
        table += ('<p class="note">The paper record gives one speed (the peak); no separate speed at t_h '
                  "is compared.</p>")
    return table


def _summary_rows(summary: OfflineSummary) -> list[list[Any]]:
    binding = summary.binding_at_hit
    return [
        ["preset", esc(summary.preset)],
        ["kinematic speed bound at t_h", _num(summary.speed_bound_m_s, ".2f", "m/s")],
        ["achieved / bound", _num(100.0 * summary.speed_ratio_to_bound, ".1f", "%")],
        ["binding constraints at t_h", (", ".join(f"<code>{esc(b)}</code>" for b in binding) if binding else "none", "name")],
    ]


def _solver_rows(solver: SolverLog) -> list[list[Any]]:
    last = solver.runs[-1].solver if solver.runs else solver.solver
    status = (f"{esc(solver.status)} ({esc(last)}) "
              f'<span class="badge">{"success" if solver.success else "FAILED"}</span>', "name" if solver.success else "dev")
    wall = solver.wall_time_s
    parts = [("objective + constraints", solver.fun_time_s), ("Jacobians", solver.jac_time_s),
             ("other", wall - solver.fun_time_s - solver.jac_time_s)]
    split = ", ".join(f"{name} {v:.2f} s ({100.0 * v / wall:.0f} %)" if wall > 0 else f"{name} {v:.2f} s" for name, v in parts)
    rows = [
        ["solver", esc(solver.solver)],
        ["status", status],
        ["iterations", esc(solver.iterations)],
        ["solve wall time", _num(wall, ".2f", "s")],
        ["evaluations", f"{esc(solver.n_fun)} function, {esc(solver.n_jac)} Jacobian"],
        ["time split", split],
    ]
    if solver.warnings:
        rows.append(["warnings", ("<br>".join(esc(w) for w in solver.warnings), "dev")])
    return rows


def solve_table_html(summary: OfflineSummary | None, solver: SolverLog | None) -> str:
    """Speed bound, achieved/bound ratio, binding constraints, and the solve statistics."""
    rows = (_summary_rows(summary) if summary is not None else []) + (_solver_rows(solver) if solver is not None else [])
    # cells are already escaped: pass them as (html, class) tuples
    cells = [[r[0], r[1] if isinstance(r[1], tuple) else (r[1], "name")] for r in rows]
    return html_table(["quantity", "value"], cells, cls="data solve")


def starts_html(starts: StartsLog) -> str:
    """The multi-start spread: best / median / worst objective and speed over the verified starts, one row per start."""
    ok = sorted((r for r in starts.runs if r.verified), key=lambda r: r.objective)
    head = (f"<p>{len(starts.runs)} start(s) (t_h within &plusmn;{starts.hit_time_spread_s:g} s, joint coefficients "
            f"&sigma; = {starts.sigma:g} of their range, seed {starts.seed}, {starts.jobs} process(es)"
            f"{', first from ' + esc(starts.from_swing) if starts.from_swing else ''}), {len(ok)} verified, "
            f"{starts.wall_time_s:.1f} s; start {starts.kept} written.")
    if ok:
        med = ok[(len(ok) - 1) // 2]
        head += " " + "; ".join(f"{tag} {r.objective:+.4f} ({r.speed_at_hit_m_s:.3f} m/s at t_h {r.hit_time_s:.3f} s)"
                                for tag, r in (("best", ok[0]), ("median", med), ("worst", ok[-1])))
    rows = [[r.index, _num(r.hit_time_start_s, ".3f", "s"), f"{r.objective:+.4f}", _num(r.speed_at_hit_m_s, ".3f", "m/s"),
             _num(r.hit_time_s, ".3f", "s"), _num(r.wall_time_s, ".1f", "s"), "yes" if r.verified else "NO",
             ("written" if r.index == starts.kept else "", "name")] for r in starts.runs]
    return head + "</p>" + html_table(["start", "t_h start", "objective", "speed at t_h", "t_h", "time", "verified", ""], rows,
                                      cls="data starts")


def settings_html(summary: OfflineSummary) -> str:
    """The solve settings (``summary.settings``) as a folded key/value table."""
    if not summary.settings:
        return ""
    rows = [[k, (esc(_setting(v)), "name")] for k, v in sorted(summary.settings.items())]
    return (f"<details><summary>settings ({len(rows)})</summary>"
            + html_table(["setting", "value"], rows, cls="data settings") + "</details>")


def spline_note_html(spline: BSplineMessage) -> str:
    """One line describing the B-spline (degree, control points, DOFs, duration)."""
    return (f'<p class="note">B-spline: degree {esc(spline.degree)}, {esc(spline.n_ctrl)} control points '
            f"per DOF, {len(spline.dof_names)} DOFs, duration {_num(spline.duration_s, '.2f', 's')}, "
            f"t_h {_num(spline.hit_time_s, '.3f', 's')}; root: {esc(spline.root_convention)}.</p>")


def margins_table_html(margins: ConstraintMargins) -> str:
    """The worst margin of every constraint family; rows with ``ok`` false get the class ``violated``."""
    families = margins.families
    rows, classes = [], []
    for f in families:
        rows.append([
            (esc(f.name), "name"), (esc(f.quantity), "name"), (_num(f.worst_margin, ".4g"), "num" if f.ok else "dev"),
            (esc(f.unit), "name"), (fmt_sci(f.tolerance), "num"), (esc(f.where), "name"),
            (_num(f.time_s) if f.time_s is not None else DASH, "num"),
            ("hard" if f.hard else "soft", "hard" if f.hard else "soft"), ("ok" if f.ok else "VIOLATED", "ok" if f.ok else "dev"),
        ])
        classes.append("" if f.ok else "violated")
    bad = [f for f in families if not f.ok]
    if not bad:
        head = f'<p class="note">All {len(families)} constraint families within tolerance'
    else:
        names = ", ".join(f"<code>{esc(f.name)}</code>" for f in bad)
        head = (f'<p class="note margin-alert"><strong>{len(bad)} of {len(families)} families violated</strong> '
                f"({len([f for f in bad if f.hard])} hard): {names}")
    head += (f"; margins checked on a {_num(margins.grid_rate_hz, '.0f')} Hz grid "
             "(positive = inside the feasible set).</p>")
    table = html_table(["family", "quantity", "worst margin", "unit", "tolerance", "where", "time [s]", "kind", "status"],
                       rows, classes, cls="data margins")
    return head + table


# --------------------------------------------------------------------------- figures


def arm_velocity_html(samples: Sequence[SwingSample], spline: BSplineMessage, hit_time: float | None) -> str:
    """Fig. 5: the right-arm joint velocities with their ``±`` limits."""
    dofs = list(spline.dof_names)
    vlim = list(spline.velocity_limits_rad_s)
    limits = dict(zip(dofs[len(dofs) - len(vlim):] if vlim else [], vlim))
    present = [j for j in ARM_JOINTS if j in dofs]
    if not present:
        return f'<p class="note">none of {esc(", ".join(ARM_JOINTS))} is among the spline\'s DOFs</p>'
    qd = np.array([m.qd for m in samples], float)
    if qd.ndim != 2 or qd.shape[1] != len(dofs):
        raise ValueError(f"qd has shape {qd.shape}; expected ({len(samples)}, {len(dofs)}) (one entry per DOF)")
    vel = {j: qd[:, dofs.index(j)] for j in present}
    fig = figures.joint_velocity_figure([m.t for m in samples], vel, {j: limits[j] for j in present if j in limits}, hit_time_s=hit_time,
                                        title="Right-arm joint velocities and limits (cf. Fig. 5)")
    used = [(float(np.max(np.abs(vel[j]))) / abs(limits[j]), j) for j in present if limits.get(j)]
    note = ""
    if used:
        ratio, joint = max(used)
        note = (f'<p class="note">Highest use of a velocity limit: <code>{esc(joint)}</code> at '
                f"{100.0 * ratio:.1f} % of its limit.</p>")
    return figures.figure_html(fig) + note


def speed_html(samples: Sequence[SwingSample], summary: OfflineSummary | None, hit_time: float | None) -> str:
    """Fig. 6: the racket normal speed with t_h, the peak, the bound and the paper's point."""
    t = np.array([m.t for m in samples])
    v = np.array([m.normal_speed for m in samples])
    if summary is not None:
        peak = (summary.peak_time_s, summary.peak_speed_m_s)
    else:
        k = int(np.argmax(v))
        peak = (float(t[k]), float(v[k]))
    paper = paper_figures(summary)
    fig = figures.normal_speed_figure(
        t, v, hit_time_s=hit_time, peak=peak, bound_m_s=summary.speed_bound_m_s if summary is not None else None,
        reference=(float(paper["hit_time_s"]), float(paper["peak_speed_m_s"]), "paper (t_h, speed)"),
        title="Racket normal speed (cf. Fig. 6)",
    )
    return figures.figure_html(fig)


def polygon_margin(points: np.ndarray, hull: np.ndarray) -> float:
    """Smallest inward edge distance of ``points`` (n, 2) to the convex polygon ``hull`` (> 0: inside): the ZMP
    family's formula (:func:`~swingopt.stages.offline.families.zmp.edge_distances`), the hull oriented counter-clockwise."""
    hull = np.asarray(hull, float)
    if np.sum(hull[:, 0] * np.roll(hull[:, 1], -1) - np.roll(hull[:, 0], -1) * hull[:, 1]) < 0:
        hull = hull[::-1]
    return float(edge_distances(torch.as_tensor(points, dtype=torch.float64), *edge_half_planes(hull)).min())


def zmp_html(samples: Sequence[SwingSample], support: SupportPolygon | None, support_note: str) -> str:
    """ZMP path and COM ground projection in the support polygon (top view)."""
    zmp = np.array([m.zmp for m in samples], float).reshape(len(samples), -1)[:, :2]
    com = np.array([m.com for m in samples], float).reshape(len(samples), -1)[:, :2]
    left: list = []
    right: list = []
    hull: list = []
    note = support_note
    if support is not None:
        left, right, hull = support.left_sole.corners_xy, support.right_sole.corners_xy, support.hull_xy
        if len(hull) >= 3:
            m = polygon_margin(zmp, np.asarray(hull, float))
            where = "every sample inside" if m >= 0 else "the path LEAVES the polygon"
            note = (f'<p class="note">Smallest distance of the sampled ZMP to the polygon edge: '
                    f"{1000.0 * m:.1f} mm ({where}).</p>")
    fig = figures.zmp_path_figure(left, right, hull, zmp.tolist(), com.tolist(),
                                  title="ZMP path and COM projection in the support polygon (top view)")
    return figures.figure_html(fig) + note


def convergence_html(solver: SolverLog) -> str:
    """Solver convergence: speed and worst violation per iteration."""
    hist = solver.history
    if not hist:
        return '<p class="note">the solver log has no iteration history</p>'
    if any(len(row) < 4 for row in hist):
        raise ValueError("history rows must be [iteration, objective, speed_m_s, worst_violation]")
    fig = figures.convergence_figure([r[0] for r in hist], [r[2] for r in hist], [r[3] for r in hist],
                                     title=f"Solver convergence ({solver.solver})")
    return figures.figure_html(fig)


# --------------------------------------------------------------------------- section


def read_samples(art: Artefact) -> tuple[list[SwingSample], str]:
    """The samples sorted by time, and a note when they are missing or malformed."""
    if SAMPLES_TOPIC not in art.channels or art.channels[SAMPLES_TOPIC].message_count == 0:
        return [], _missing(SAMPLES_TOPIC)
    try:
        return sorted((m for _, m in art.read(SAMPLES_TOPIC, SwingSample)), key=lambda m: m.t), ""
    except ArtefactError as e:
        return [], (f'<p class="note malformed">channel <code>{SAMPLES_TOPIC}</code> does not follow the offline '
                    f"schema ({esc(e.problem)}); the sample plots are left out</p>")


def _head_parts(summary: Channel, spline: Channel, solver: Channel) -> list[str]:
    """Result against the paper, speed bound and solve, settings, spline note."""
    parts = ["<h3>Result against the paper</h3>"]
    parts.append(_guarded(SUMMARY_TOPIC, lambda: comparison_table_html(summary.value)) if summary.value is not None else summary.note)
    if summary.value is not None or solver.value is not None:
        parts.append("<h3>Speed bound and solve</h3>")
        parts.append(_guarded(SOLVER_TOPIC, lambda: solve_table_html(summary.value, solver.value)))
    if solver.value is None and solver.note and summary.value is not None:
        parts.append(solver.note)
    if summary.value is not None:
        parts.append(_guarded(SUMMARY_TOPIC, lambda: settings_html(summary.value)))
    if spline.value is not None:
        parts.append(_guarded(SPLINE_TOPIC, lambda: spline_note_html(spline.value)))
    return parts


def _plot_parts(art: Artefact, summary: OfflineSummary | None, spline: Channel, support: Channel, hit_time: float | None) -> list[str]:
    """Snapshot strip, Fig. 5, Fig. 6 and the ZMP plot."""
    parts = ["<h3>Swing snapshots (cf. Fig. 4)</h3>"]
    if STRIP_PNG in art.attachments:
        parts.append(image_gallery([("swing snapshots", art.attachments[STRIP_PNG])]))
    else:
        parts.append(f'<p class="note">no <code>{STRIP_PNG}</code> attachment</p>')
    samples, samples_note = read_samples(art)
    parts.append("<h3>Right-arm joint velocities (cf. Fig. 5)</h3>")
    if not samples:
        parts.append(samples_note)
    elif spline.value is None:
        parts.append(spline.note + '<p class="note">the spline names the DOFs and their limits</p>')
    else:
        parts.append(_guarded(SAMPLES_TOPIC, lambda: arm_velocity_html(samples, spline.value, hit_time)))
    parts.append("<h3>Racket normal speed (cf. Fig. 6)</h3>")
    parts.append(_guarded(SAMPLES_TOPIC, lambda: speed_html(samples, summary, hit_time)) if samples else samples_note)
    parts.append("<h3>ZMP and COM</h3>")
    parts.append(_guarded(SAMPLES_TOPIC, lambda: zmp_html(samples, support.value, support.note)) if samples else samples_note)
    return parts


def render_offline(art: Artefact) -> Section:
    """Render one offline artefact (see the module docstring)."""
    summary, spline = read_channel(art, SUMMARY_TOPIC, OfflineSummary), read_channel(art, SPLINE_TOPIC, BSplineMessage)
    solver, margins = read_channel(art, SOLVER_TOPIC, SolverLog), read_channel(art, MARGINS_TOPIC, ConstraintMargins)
    support = read_channel(art, SUPPORT_TOPIC, SupportPolygon)
    has_samples = SAMPLES_TOPIC in art.channels and art.channels[SAMPLES_TOPIC].message_count > 0
    if not any(c.value is not None for c in (summary, spline, solver, margins)) and not has_samples:
        sec = render_generic(art)
        note = (f'<p class="note">This offline artefact holds none of the offline channels '
                f"({esc(', '.join(TOPICS))}) in the offline schema.</p>")
        return Section(stage=STAGE, title="Offline swing optimisation", html=note + sec.html)
    s: OfflineSummary | None = summary.value
    title = f"Offline swing optimisation ({s.preset} preset)" if s is not None and s.preset else "Offline swing optimisation"
    hit_time = s.hit_time_s if s is not None else spline.value.hit_time_s if spline.value is not None else None
    parts = [STYLE, '<div class="offline">', *_head_parts(summary, spline, solver), *_plot_parts(art, s, spline, support, hit_time)]
    starts = read_channel(art, STARTS_TOPIC, StartsLog)
    if starts.value is not None:  # artefacts from before the multi-start have no such channel
        parts.append("<h3>Starts</h3>")
        parts.append(_guarded(STARTS_TOPIC, lambda: starts_html(starts.value)))
    parts.append("<h3>Constraint margins</h3>")
    parts.append(_guarded(MARGINS_TOPIC, lambda: margins_table_html(margins.value)) if margins.value is not None else margins.note)
    parts.append("<h3>Solver convergence</h3>")
    parts.append(_guarded(SOLVER_TOPIC, lambda: convergence_html(solver.value)) if solver.value is not None else solver.note)
    parts.append("</div>")
    return Section(stage=STAGE, title=title, html="".join(parts))
