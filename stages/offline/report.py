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
* the solver's convergence (speed and worst violation per iteration).

Every part is drawn from its own channel; a missing channel gives a note and a
malformed one a note naming the problem, so one bad channel does not hide the
rest. An ``offline`` artefact holding none of these channels is shown as the
generic section.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from swingopt.reports import figures
from swingopt.reports.sections import Section
from swingopt.reports.sections.generic import DASH, MALFORMED, guarded, missing_note as _missing, num as _num, esc, fmt_sci, html_table, image_gallery, render_generic

if TYPE_CHECKING:
    from swingopt.pipeline.artefacts import Artefact

STAGE = "offline"
SPLINE_TOPIC = "/offline/spline"
SAMPLES_TOPIC = "/offline/samples"
MARGINS_TOPIC = "/offline/margins"
SOLVER_TOPIC = "/offline/solver"
SUMMARY_TOPIC = "/offline/summary"
SUPPORT_TOPIC = "/offline/support"
TOPICS = (SPLINE_TOPIC, SAMPLES_TOPIC, MARGINS_TOPIC, SOLVER_TOPIC, SUMMARY_TOPIC, SUPPORT_TOPIC)
STRIP_PNG = "swing_strip.png"
ARM_JOINTS: tuple[str, ...] = tuple(f"RARM_JOINT{i}" for i in range(8))
"""The joints of the paper's Fig. 5."""
PAPER: dict[str, float] = {"hit_time_s": 1.596, "peak_speed_m_s": 14.6}
"""The paper's figures, used where the summary carries none."""
SUMMARY_KEYS = ("hit_time_s", "speed_at_hit_m_s", "peak_speed_m_s")
"""Keys a summary must have to count as an offline summary."""

STYLE = (
    "<style>"
    "table.margins tr.violated td { background: var(--bad); color: #8a1c12; font-weight: 600; }"
    "table.margins td.ok { color: #1e7b34; } table.margins td.hard { font-weight: 600; }"
    "</style>"
)


# --------------------------------------------------------------------------- small helpers


def _guarded(topic: str, fn: Callable[[], str]) -> str:
    """Run one part's renderer; a malformed message gives a note instead of an exception."""
    return guarded(topic, fn, "offline")


def _first(art: Artefact, topic: str) -> dict | None:
    """The first message of ``topic``, or None when the topic is absent or empty."""
    if topic not in art.channels:
        return None
    msgs = art.messages(topic)
    return msgs[0][1] if msgs else None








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


# --------------------------------------------------------------------------- tables


def comparison_table_html(summary: Mapping[str, Any]) -> str:
    """Our t_h, peak normal speed (and its time) and speed at t_h against the paper's."""
    paper = {**PAPER, **(summary.get("paper") or {})}
    rows = [
        ["hitting time t_h [s]", _num(summary["hit_time_s"]), _num(paper.get("hit_time_s")),
         _diff(summary["hit_time_s"], paper.get("hit_time_s"), ".3f")],
        ["peak normal speed [m/s]", _num(summary["peak_speed_m_s"], ".2f"), _num(paper.get("peak_speed_m_s"), ".2f"),
         _diff(summary["peak_speed_m_s"], paper.get("peak_speed_m_s"), ".2f")],
        ["time of the peak [s]", _num(summary.get("peak_time_s")), _num(paper.get("peak_time_s")),
         _diff(summary.get("peak_time_s"), paper.get("peak_time_s"), ".3f")],
        ["normal speed at t_h [m/s]", _num(summary["speed_at_hit_m_s"], ".2f"),
         _num(paper.get("speed_at_hit_m_s"), ".2f"),
         _diff(summary["speed_at_hit_m_s"], paper.get("speed_at_hit_m_s"), ".2f")],
    ]
    table = html_table(["quantity", "this run", "paper", "difference"], rows, cls="data comparison")
    if paper.get("speed_at_hit_m_s") is None:
        table += ('<p class="note">The paper record gives one speed (the peak); no separate speed at t_h '
                  "is compared.</p>")
    return table


def solve_table_html(summary: Mapping[str, Any] | None, solver: Mapping[str, Any] | None) -> str:
    """Speed bound, achieved/bound ratio, binding constraints, and the solve statistics."""
    rows: list[list[Any]] = []
    if summary is not None:
        ratio = summary.get("speed_ratio_to_bound")
        if ratio is None and summary.get("speed_bound_m_s"):
            ratio = float(summary["speed_at_hit_m_s"]) / float(summary["speed_bound_m_s"])
        binding = summary.get("binding_at_hit") or []
        rows += [
            ["preset", esc(summary.get("preset", DASH))],
            ["kinematic speed bound at t_h", _num(summary.get("speed_bound_m_s"), ".2f", "m/s")],
            ["achieved / bound", _num(None if ratio is None else 100.0 * float(ratio), ".1f", "%")],
            ["binding constraints at t_h",
             (", ".join(f"<code>{esc(b)}</code>" for b in binding) if binding else "none", "name")],
        ]
    if solver is not None:
        ok = bool(solver.get("success"))
        status = (f"{esc(solver.get('status', DASH))} "
                  f'<span class="badge">{"success" if ok else "FAILED"}</span>', "name" if ok else "dev")
        wall = float(solver["wall_time_s"])
        fun, jac = solver.get("fun_time_s"), solver.get("jac_time_s")
        split = DASH
        if fun is not None and jac is not None:
            other = wall - float(fun) - float(jac)
            parts = [("objective + constraints", float(fun)), ("Jacobians", float(jac)), ("other", other)]
            split = ", ".join(f"{name} {v:.2f} s ({100.0 * v / wall:.0f} %)" if wall > 0 else f"{name} {v:.2f} s"
                              for name, v in parts)
        rows += [
            ["solver", esc(solver.get("solver", DASH))],
            ["status", status],
            ["iterations", esc(solver.get("iterations", DASH))],
            ["solve wall time", _num(wall, ".2f", "s")],
            ["evaluations", f"{esc(solver.get('n_fun', DASH))} function, {esc(solver.get('n_jac', DASH))} Jacobian"],
            ["time split", split],
        ]
    # cells are already escaped: pass them as (html, class) tuples
    cells = [[r[0], r[1] if isinstance(r[1], tuple) else (r[1], "name")] for r in rows]
    return html_table(["quantity", "value"], cells, cls="data solve")


def settings_html(summary: Mapping[str, Any]) -> str:
    """The solve settings (``summary.settings``) as a folded key/value table."""
    settings = summary.get("settings") or {}
    if not isinstance(settings, Mapping) or not settings:
        return ""
    rows = [[k, (esc(_setting(v)), "name")] for k, v in sorted(settings.items())]
    return (f"<details><summary>settings ({len(rows)})</summary>"
            + html_table(["setting", "value"], rows, cls="data settings") + "</details>")


def spline_note_html(spline: Mapping[str, Any]) -> str:
    """One line describing the B-spline (degree, control points, DOFs, duration)."""
    dofs = spline["dof_names"]
    return (f'<p class="note">B-spline: degree {esc(spline["degree"])}, {esc(spline["n_ctrl"])} control points '
            f"per DOF, {len(dofs)} DOFs, duration {_num(spline.get('duration_s'), '.2f', 's')}, "
            f"t_h {_num(spline.get('hit_time_s'), '.3f', 's')}; root: {esc(spline.get('root_convention', DASH))}.</p>")


def margins_table_html(margins: Mapping[str, Any]) -> str:
    """The worst margin of every constraint family; rows with ``ok`` false get the class ``violated``."""
    families = list(margins["families"])
    rows, classes = [], []
    for f in families:
        ok, hard = bool(f["ok"]), bool(f.get("hard", True))
        t = f.get("time_s")
        rows.append([
            (esc(f["name"]), "name"),
            (esc(f.get("quantity", "")), "name"),
            (_num(f["worst_margin"], ".4g"), "num" if ok else "dev"),
            (esc(f.get("unit", "")), "name"),
            (fmt_sci(f.get("tolerance", DASH)), "num"),
            (esc(f.get("where", "")), "name"),
            (_num(t) if t is not None else DASH, "num"),
            ("hard" if hard else "soft", "hard" if hard else "soft"),
            ("ok" if ok else "VIOLATED", "ok" if ok else "dev"),
        ])
        classes.append("" if ok else "violated")
    bad = [f for f in families if not bool(f["ok"])]
    bad_hard = [f for f in bad if bool(f.get("hard", True))]
    if not bad:
        head = f'<p class="note">All {len(families)} constraint families within tolerance'
    else:
        names = ", ".join(f"<code>{esc(f['name'])}</code>" for f in bad)
        head = (f'<p class="note margin-alert"><strong>{len(bad)} of {len(families)} families violated</strong> '
                f"({len(bad_hard)} hard): {names}")
    head += (f"; margins checked on a {_num(margins.get('grid_rate_hz'), '.0f')} Hz grid "
             "(positive = inside the feasible set).</p>")
    table = html_table(
        ["family", "quantity", "worst margin", "unit", "tolerance", "where", "time [s]", "kind", "status"],
        rows, classes, cls="data margins",
    )
    return head + table


# --------------------------------------------------------------------------- figures


def _sample_msgs(art: Artefact) -> list[dict]:
    if SAMPLES_TOPIC not in art.channels:
        return []
    return sorted((m for _, m in art.messages(SAMPLES_TOPIC)), key=lambda m: float(m["t"]))


def arm_velocity_html(samples: Sequence[Mapping[str, Any]], spline: Mapping[str, Any], hit_time: float | None) -> str:
    """Fig. 5: the right-arm joint velocities with their ``±`` limits."""
    dofs = [str(n) for n in spline["dof_names"]]
    vlim = [float(v) for v in spline.get("velocity_limits_rad_s") or []]
    joint_names = dofs[len(dofs) - len(vlim):] if vlim else []
    limits = dict(zip(joint_names, vlim))
    present = [j for j in ARM_JOINTS if j in dofs]
    if not present:
        return f'<p class="note">none of {esc(", ".join(ARM_JOINTS))} is among the spline\'s DOFs</p>'
    qd = np.array([m["qd"] for m in samples], float)
    if qd.ndim != 2 or qd.shape[1] != len(dofs):
        raise ValueError(f"qd has shape {qd.shape}; expected ({len(samples)}, {len(dofs)}) (one entry per DOF)")
    t = [float(m["t"]) for m in samples]
    vel = {j: qd[:, dofs.index(j)] for j in present}
    fig = figures.joint_velocity_figure(t, vel, {j: limits[j] for j in present if j in limits}, hit_time_s=hit_time,
                                        title="Right-arm joint velocities and limits (cf. Fig. 5)")
    used = [(float(np.max(np.abs(vel[j]))) / abs(limits[j]), j) for j in present if limits.get(j)]
    note = ""
    if used:
        ratio, joint = max(used)
        note = (f'<p class="note">Highest use of a velocity limit: <code>{esc(joint)}</code> at '
                f"{100.0 * ratio:.1f} % of its limit.</p>")
    return figures.figure_html(fig) + note


def speed_html(samples: Sequence[Mapping[str, Any]], summary: Mapping[str, Any] | None,
               hit_time: float | None) -> str:
    """Fig. 6: the racket normal speed with t_h, the peak, the bound and the paper's point."""
    t = np.array([float(m["t"]) for m in samples])
    v = np.array([float(m["normal_speed"]) for m in samples])
    s = summary or {}
    if s.get("peak_time_s") is not None and s.get("peak_speed_m_s") is not None:
        peak = (float(s["peak_time_s"]), float(s["peak_speed_m_s"]))
    else:
        k = int(np.argmax(v))
        peak = (float(t[k]), float(v[k]))
    paper = {**PAPER, **(s.get("paper") or {})}
    fig = figures.normal_speed_figure(
        t, v, hit_time_s=hit_time, peak=peak, bound_m_s=s.get("speed_bound_m_s"),
        reference=(float(paper["hit_time_s"]), float(paper["peak_speed_m_s"]), "paper (t_h, speed)"),
        title="Racket normal speed (cf. Fig. 6)",
    )
    return figures.figure_html(fig)


def _polygon_margin(points: np.ndarray, hull: np.ndarray) -> float:
    """Smallest signed distance of ``points`` to the edges of the convex polygon ``hull`` (> 0: inside)."""
    area = 0.5 * float(np.sum(hull[:, 0] * np.roll(hull[:, 1], -1) - np.roll(hull[:, 0], -1) * hull[:, 1]))
    if area < 0:
        hull = hull[::-1]
    a, b = hull, np.roll(hull, -1, axis=0)
    edge = b - a
    length = np.linalg.norm(edge, axis=1)
    keep = length > 0
    a, edge, length = a[keep], edge[keep], length[keep]
    rel = points[:, None, :] - a[None, :, :]
    cross = edge[None, :, 0] * rel[:, :, 1] - edge[None, :, 1] * rel[:, :, 0]
    return float(np.min(cross / length[None, :]))


def zmp_html(samples: Sequence[Mapping[str, Any]], support: Mapping[str, Any] | None) -> str:
    """ZMP path and COM ground projection in the support polygon (top view)."""
    zmp = np.array([m["zmp"] for m in samples], float).reshape(len(samples), -1)[:, :2]
    com = np.array([m["com"] for m in samples], float).reshape(len(samples), -1)[:, :2] \
        if all("com" in m for m in samples) else None
    if support is None:
        left, right, hull = [], [], []
        note = _missing(SUPPORT_TOPIC)
    else:
        left, right = support["left_sole"]["corners_xy"], support["right_sole"]["corners_xy"]
        hull = support["hull_xy"]
        note = ""
        if len(hull) >= 3:
            m = _polygon_margin(zmp, np.asarray(hull, float))
            where = "every sample inside" if m >= 0 else "the path LEAVES the polygon"
            note = (f'<p class="note">Smallest distance of the sampled ZMP to the polygon edge: '
                    f"{1000.0 * m:.1f} mm ({where}).</p>")
    fig = figures.zmp_path_figure(left, right, hull, zmp.tolist(), None if com is None else com.tolist(),
                                  title="ZMP path and COM projection in the support polygon (top view)")
    return figures.figure_html(fig) + note


def convergence_html(solver: Mapping[str, Any]) -> str:
    """Solver convergence: speed and worst violation per iteration."""
    hist = [list(map(float, row)) for row in solver["history"]]
    if not hist:
        return '<p class="note">the solver log has no iteration history</p>'
    if any(len(row) < 4 for row in hist):
        raise ValueError("history rows must be [iteration, objective, speed_m_s, worst_violation]")
    fig = figures.convergence_figure([r[0] for r in hist], [r[2] for r in hist], [r[3] for r in hist],
                                     title=f"Solver convergence ({solver.get('solver', 'solver')})")
    return figures.figure_html(fig)


# --------------------------------------------------------------------------- section


def _is_offline_summary(summary: Any) -> bool:
    return isinstance(summary, Mapping) and all(k in summary for k in SUMMARY_KEYS)


def render_offline(art: Artefact) -> Section:
    """Render one offline artefact (see the module docstring)."""
    summary = _first(art, SUMMARY_TOPIC)
    if not _is_offline_summary(summary):
        summary = None
    spline, solver = _first(art, SPLINE_TOPIC), _first(art, SOLVER_TOPIC)
    margins, support = _first(art, MARGINS_TOPIC), _first(art, SUPPORT_TOPIC)
    has_samples = SAMPLES_TOPIC in art.channels and art.channels[SAMPLES_TOPIC].message_count > 0
    if summary is None and not any((spline, solver, margins, has_samples)):
        sec = render_generic(art)
        note = (f'<p class="note">This offline artefact holds none of the offline channels '
                f"({esc(', '.join(TOPICS))}) in the offline schema.</p>")
        return Section(stage=STAGE, title="Offline swing optimisation", html=note + sec.html)

    preset = str(summary.get("preset")) if summary is not None and summary.get("preset") else None
    title = f"Offline swing optimisation ({preset} preset)" if preset else "Offline swing optimisation"
    hit_time: float | None = None
    for src in (summary, spline):
        if src is not None and src.get("hit_time_s") is not None:
            try:
                hit_time = float(src["hit_time_s"])
                break
            except (TypeError, ValueError):
                pass

    parts: list[str] = [STYLE, '<div class="offline">']
    parts.append("<h3>Result against the paper</h3>")
    if summary is not None:
        parts.append(_guarded(SUMMARY_TOPIC, lambda: comparison_table_html(summary)))
    else:
        parts.append(_missing(SUMMARY_TOPIC))
    if summary is not None or solver is not None:
        parts.append("<h3>Speed bound and solve</h3>")
        parts.append(_guarded(SOLVER_TOPIC if summary is None else f"{SUMMARY_TOPIC} / {SOLVER_TOPIC}",
                              lambda: solve_table_html(summary, solver)))
    if summary is not None:
        parts.append(_guarded(SUMMARY_TOPIC, lambda: settings_html(summary)))
    if spline is not None:
        parts.append(_guarded(SPLINE_TOPIC, lambda: spline_note_html(spline)))

    parts.append("<h3>Swing snapshots (cf. Fig. 4)</h3>")
    if STRIP_PNG in art.attachments:
        parts.append(image_gallery([("swing snapshots", art.attachments[STRIP_PNG])]))
    else:
        parts.append(f'<p class="note">no <code>{STRIP_PNG}</code> attachment</p>')

    samples = _guarded_samples(art, parts)
    parts.append("<h3>Right-arm joint velocities (cf. Fig. 5)</h3>")
    if not samples:
        parts.append(_missing(SAMPLES_TOPIC))
    elif spline is None:
        parts.append(_missing(SPLINE_TOPIC) + '<p class="note">the spline names the DOFs and their limits</p>')
    else:
        parts.append(_guarded(SAMPLES_TOPIC, lambda: arm_velocity_html(samples, spline, hit_time)))

    parts.append("<h3>Racket normal speed (cf. Fig. 6)</h3>")
    parts.append(_guarded(SAMPLES_TOPIC, lambda: speed_html(samples, summary, hit_time))
                 if samples else _missing(SAMPLES_TOPIC))

    parts.append("<h3>ZMP and COM</h3>")
    parts.append(_guarded(SAMPLES_TOPIC, lambda: zmp_html(samples, support)) if samples else _missing(SAMPLES_TOPIC))

    parts.append("<h3>Constraint margins</h3>")
    parts.append(_guarded(MARGINS_TOPIC, lambda: margins_table_html(margins))
                 if margins is not None else _missing(MARGINS_TOPIC))

    parts.append("<h3>Solver convergence</h3>")
    parts.append(_guarded(SOLVER_TOPIC, lambda: convergence_html(solver))
                 if solver is not None else _missing(SOLVER_TOPIC))
    parts.append("</div>")
    return Section(stage=STAGE, title=title, html="".join(parts))


def _guarded_samples(art: Artefact, parts: list[str]) -> list[dict]:
    """The samples sorted by time; a note is appended to ``parts`` when they cannot be sorted."""
    try:
        return _sample_msgs(art)
    except MALFORMED as e:
        parts.append(f'<p class="note malformed">channel <code>{SAMPLES_TOPIC}</code> does not follow the offline '
                     f"schema ({esc(type(e).__name__)}: {esc(e)}); the sample plots are left out</p>")
        return []


