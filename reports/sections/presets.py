"""The "Offline presets side by side" section: several offline artefacts in one table.

When a report holds two or more offline artefacts with an offline summary (the
``paper`` and ``extended`` presets, or two runs of one preset), the builder adds
this section after the offline sections. One column per artefact, read from its
``/offline/summary``, ``/offline/solver`` and ``/offline/margins``:

* hit time t_h, normal speed at t_h, peak normal speed, the kinematic speed bound
  and the achieved/bound ratio;
* solve wall time and iterations;
* the worst margin of every constraint family present in any column (``off`` when
  the column's settings switch the family off, ``–`` when it is just not reported);

plus a reference column with the paper's reported figures, and one sentence per
column giving its speed at t_h minus the baseline's (the first ``paper`` column,
else the first column) in m/s and %.

Columns of the same preset are told apart by a suffix naming the artefact (file
name, else run folder / file name).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from swingopt.reports.sections import Section
from swingopt.reports.sections.generic import DASH, esc, html_table
from swingopt.reports.sections.generic import num as _num
from swingopt.stages.offline.messages import MARGINS_TOPIC, SOLVER_TOPIC, ConstraintMargins, FamilyMargin, OfflineSummary, SolverLog
from swingopt.stages.offline.report import STAGE, paper_figures, read_channel, read_summary

if TYPE_CHECKING:
    from swingopt.pipeline.artefacts import Artefact

PRESETS_AFTER = STAGE
"""The section follows the last section of this stage."""

SECTION_STAGE = "offline-presets"
"""``stage`` of the comparison section (its anchor is ``stage-offline-presets``)."""
TITLE = "Offline presets side by side"
BASELINE_PRESET = "paper"
FAMILY_ORDER: tuple[str, ...] = ("joint_position", "joint_velocity", "hit_pose", "sole_position", "sole_rotation",
                                 "zmp", "collision", "floor", "torque", "friction", "yaw_moment", "contact_wrench")
"""Display order of the margin families; other families follow in first-seen order."""
FAMILY_SWITCH: dict[str, tuple[str, Any]] = {
    "sole_position": ("soles", False), "sole_rotation": ("soles", False), "zmp": ("zmp", False),
    "collision": ("collision", False), "torque": ("torque_limit_fraction", None), "friction": ("friction_mu", None),
    "yaw_moment": ("yaw_moment", False), "contact_wrench": ("contact_wrench_mu", None), "floor": ("floor_clearance_m", None),
}
"""Family -> (setting, value that switches it off) in ``summary.settings``."""
EXTENSION_FAMILIES: tuple[str, ...] = ("floor", "torque", "friction", "yaw_moment", "contact_wrench")
"""Families beyond the paper (off unless a preset switches them on)."""
OFF = "off"
STYLE = "<style>table.presets td.off { color: var(--muted); font-style: italic; }</style>"


@dataclass
class PresetColumn:
    """One artefact's figures.

    Attributes:
        heading: column heading (the preset, with a suffix when presets repeat).
        preset: the summary's preset name.
        source: the artefact's path as shown.
        anchor: the anchor of the artefact's own section ("" when unknown).
        summary: ``/offline/summary``.
        solver: ``/offline/solver`` (None when missing or malformed).
        margins: family name -> its record of ``/offline/margins``.
    """

    heading: str
    preset: str
    source: str
    anchor: str
    summary: OfflineSummary
    solver: SolverLog | None
    margins: dict[str, FamilyMargin] = field(default_factory=dict)


def comparable(artefacts: Sequence[Artefact]) -> list[Artefact]:
    """The offline artefacts that carry an offline summary, in the given order."""
    return [a for a in artefacts if a.stage == STAGE and read_summary(a) is not None]


def _margin_families(art: Artefact) -> dict[str, FamilyMargin]:
    margins: ConstraintMargins | None = read_channel(art, MARGINS_TOPIC, ConstraintMargins).value
    return {f.name: f for f in margins.families} if margins is not None else {}


def _headings(presets: Sequence[str], sources: Sequence[Artefact]) -> list[str]:
    """Preset names, suffixed by file name (else run folder / file name, else a number) where they repeat."""
    headings = list(presets)
    for name in set(presets):
        idx = [i for i, p in enumerate(presets) if p == name]
        if len(idx) < 2:
            continue
        for label in (lambda a: a.path.name, lambda a: f"{a.path.parent.name}/{a.path.name}"):
            labels = [label(sources[i]) for i in idx]
            if len(set(labels)) == len(labels):
                break
        else:
            labels = [f"{label(sources[i])} #{k + 1}" for k, i in enumerate(idx)]
        for i, lab in zip(idx, labels):
            headings[i] = f"{name} ({lab})"
    return headings


def columns(artefacts: Sequence[Artefact], anchors: Sequence[str] = (),
            sources: Sequence[str] = ()) -> list[PresetColumn]:
    """Build one column per comparable artefact.

    Args:
        artefacts: artefacts that pass :func:`comparable`.
        anchors: the anchor of each artefact's section (same order; optional).
        sources: how each artefact's path is shown (default: the path).
    """
    summaries = [read_summary(a) for a in artefacts]
    presets = [(s.preset if s is not None else "") or "unnamed" for s in summaries]
    heads = _headings(presets, artefacts)
    out = []
    for i, (art, summary) in enumerate(zip(artefacts, summaries)):
        assert summary is not None, "columns() takes comparable artefacts"
        out.append(PresetColumn(
            heading=heads[i], preset=presets[i], source=sources[i] if i < len(sources) else str(art.path),
            anchor=anchors[i] if i < len(anchors) else "", summary=summary,
            solver=read_channel(art, SOLVER_TOPIC, SolverLog).value, margins=_margin_families(art),
        ))
    return out


def _family_names(cols: Sequence[PresetColumn]) -> list[str]:
    seen: list[str] = []
    for c in cols:
        seen += [n for n in c.margins if n not in seen]
    return [n for n in FAMILY_ORDER if n in seen] + [n for n in seen if n not in FAMILY_ORDER]


def _switched_off(col: PresetColumn, family: str) -> bool:
    """True when ``col``'s settings switch ``family`` off (without the setting: the extension families)."""
    settings = col.summary.settings
    if family in FAMILY_SWITCH:
        key, off_value = FAMILY_SWITCH[family]
        if key in settings:
            return settings[key] == off_value
    return family in EXTENSION_FAMILIES


def _margin_cell(col: PresetColumn, family: str) -> tuple[str, str]:
    rec = col.margins.get(family)
    if rec is None:
        return (OFF, "off") if _switched_off(col, family) else (DASH, "num")
    return esc(_num(rec.worst_margin, ".4g")), "num" if rec.ok else "dev"


def table_html(cols: Sequence[PresetColumn], paper: Mapping[str, Any]) -> str:
    """The side-by-side table: one row per figure, one column per preset and the paper's reference."""
    def row(label: str, values: Sequence[str], ref: str = DASH) -> list[Any]:
        return [label, *[(esc(v), "num") for v in values], (esc(ref), "num")]

    rows: list[list[Any]] = [
        ["section", *[(f'<a href="#{esc(c.anchor)}">{esc(c.heading)}</a>' if c.anchor else esc(c.heading), "name")
                      for c in cols], (DASH, "name")],
        ["artefact", *[(f"<code>{esc(c.source)}</code>", "name") for c in cols], (DASH, "name")],
        row("hit time t_h [s]", [_num(c.summary.hit_time_s, ".3f") for c in cols], _num(paper.get("hit_time_s"), ".3f")),
        row("normal speed at t_h [m/s]", [_num(c.summary.speed_at_hit_m_s, ".2f") for c in cols],
            _num(paper.get("speed_at_hit_m_s"), ".2f")),
        row("peak normal speed [m/s]", [_num(c.summary.peak_speed_m_s, ".2f") for c in cols], _num(paper.get("peak_speed_m_s"), ".2f")),
        row("kinematic speed bound at t_h [m/s]", [_num(c.summary.speed_bound_m_s, ".2f") for c in cols]),
        row("achieved / bound [%]", [_num(100.0 * c.summary.speed_ratio_to_bound, ".1f") for c in cols]),
        row("solve wall time [s]", [_num(c.solver.wall_time_s, ".1f") if c.solver else DASH for c in cols]),
        row("iterations", [esc(c.solver.iterations) if c.solver else DASH for c in cols]),
    ]
    for fam in _family_names(cols):
        unit = next((c.margins[fam].unit for c in cols if fam in c.margins), "")
        label = f"worst margin: {fam}" + (f" [{unit}]" if unit else "")
        rows.append([label, *[_margin_cell(c, fam) for c in cols], (DASH, "num")])
    headers = ["quantity", *[c.heading for c in cols], "paper (reported)"]
    return html_table(headers, rows, cls="data presets")


def baseline_index(cols: Sequence[PresetColumn]) -> int:
    """Index of the first ``paper`` column, else 0."""
    return next((i for i, c in enumerate(cols) if c.preset == BASELINE_PRESET), 0)


def difference_sentence(col: PresetColumn, base: PresetColumn) -> str:
    """``col``'s speed at t_h minus ``base``'s, in m/s and % of ``base``'s (escaped HTML)."""
    v, b = col.summary.speed_at_hit_m_s, base.summary.speed_at_hit_m_s
    d = v - b
    rel = f" ({100.0 * d / b:+.1f} %)" if b else ""
    return (f"Speed at t_h: {esc(col.heading)} {v:.2f} m/s against {esc(base.heading)} {b:.2f} m/s, "
            f"a difference ({esc(col.heading)} − {esc(base.heading)}) of {d:+.2f} m/s{rel}.")


def render_presets(artefacts: Sequence[Artefact], anchors: Sequence[str] = (),
                   sources: Sequence[str] = ()) -> Section | None:
    """Render the comparison of the comparable artefacts, or None when fewer than two.

    Args:
        artefacts: every artefact of the report (non-comparable ones are left out).
        anchors: the section anchor of each artefact in ``artefacts`` (same order; optional).
        sources: how each artefact's path is shown (same order; optional).
    """
    keep = [i for i, a in enumerate(artefacts) if comparable([a])]
    if len(keep) < 2:
        return None
    cols = columns([artefacts[i] for i in keep], [anchors[i] for i in keep if i < len(anchors)],
                   [sources[i] for i in keep if i < len(sources)])
    paper = paper_figures(cols[0].summary)
    base = baseline_index(cols)
    sentences = [difference_sentence(c, cols[base]) for i, c in enumerate(cols) if i != base]
    html = (STYLE + '<div class="presets">'
            + f'<p class="note">{len(cols)} offline artefacts; margins are worst margins (positive = inside the '
            "feasible set, red = violated); <em>off</em>: the preset does not impose the family; "
            f"{DASH}: not reported.</p>"
            + table_html(cols, paper)
            + "".join(f'<p class="speed-diff">{s}</p>' for s in sentences)
            + "</div>")
    return Section(stage=SECTION_STAGE, title=TITLE, html=html)
