"""Build the self-contained HTML report of a run folder from its MCAP artefacts alone.

Usage::

    from swingopt.reports.builder import build_report
    path = build_report(Path("runs/2024-01-01_000000"))
    # with artefacts of other runs, e.g. the extended offline preset beside the paper's:
    path = build_report(Path("runs/paper"), include=[Path("runs/ext/offline.mcap")])

With two or more offline artefacts the report adds the "Offline presets side by
side" section (:mod:`swingopt.reports.sections.presets`) after the offline sections.

The page inlines plotly.js once, its CSS and every image (``data:`` URIs), so it
opens offline and references no external URL.
"""

from __future__ import annotations

import html
import importlib
import re
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import jinja2
import plotly.offline
import yaml

from swingopt.pipeline import __version__
from swingopt.pipeline.aggregate import STAGE as AGGREGATE_STAGE
from swingopt.pipeline.artefacts import Artefact, read_artefact
from swingopt.pipeline.atomic import atomic_write_text
from swingopt.pipeline.errors import ArtefactError
from swingopt.pipeline.registry import Registry, load_registry
from swingopt.pipeline.runner import differing_keys
from swingopt.reports.sections import Renderer, Section
from swingopt.reports.sections.accuracy import render_accuracy_report
from swingopt.reports.sections.generic import provenance_html, render_generic
from swingopt.reports.sections.presets import PRESETS_AFTER, render_presets

REPORT_NAME = "report.html"
TEMPLATE_NAME = "report.html.j2"
FIGURE_MARK = 'class="plotly-graph-div"'


@dataclass(frozen=True)
class RenderedSection:
    """A section ready for the template.

    Attributes:
        stage: stage name.
        title: heading.
        anchor: unique element id, ``stage-<name>``.
        file: the artefact's file name (its path for an included artefact; "" for a
            section drawn from several artefacts).
        html: the renderer's body.
        provenance: the provenance block ("" for a section drawn from several artefacts).
    """

    stage: str
    title: str
    anchor: str
    file: str
    html: str
    provenance: str


def stage_sort_key(art: Artefact, registry: Registry | None = None) -> tuple[int, str, str]:
    """Sort key: installed stages in data-flow order, then unknown ones by name, then file name."""
    order = (load_registry() if registry is None else registry).order()
    rank = order.index(art.stage) if art.stage in order else len(order)
    return rank, art.stage, art.path.name


FRAMEWORK_RENDERERS = {AGGREGATE_STAGE: "swingopt.reports.sections.aggregate:render_aggregate"}
"""Renderers of artefacts the framework's tools write (not a stage's): ``swingopt-aggregate``'s table."""


def renderer_for(stage: str, registry: Registry | None = None) -> Renderer:
    """The renderer the stage declares (``Stage.report``), a framework artefact's, or the generic one."""
    registry = load_registry() if registry is None else registry
    spec = registry.stages[stage].report if stage in registry.stages else FRAMEWORK_RENDERERS.get(stage)
    if spec is None:
        return render_generic
    module, _, name = spec.partition(":")
    return getattr(importlib.import_module(module), name)


def load_artefacts(run_dir: Path) -> list[Artefact]:
    """Read and order every ``*.mcap`` artefact of ``run_dir``.

    Raises:
        ArtefactError: the folder does not exist, holds no artefact, or one is invalid.
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ArtefactError(run_dir, "run folder does not exist or is not a folder")
    paths = sorted(run_dir.glob("*.mcap"))
    if not paths:
        raise ArtefactError(run_dir, "no *.mcap artefacts found")
    return sorted((read_artefact(p) for p in paths), key=stage_sort_key)


def load_included(paths: Sequence[Path], have: Sequence[Artefact] = ()) -> list[Artefact]:
    """Read the extra artefact files ``paths`` (artefacts of other runs).

    A file that is the same as one in ``have`` or an earlier entry of ``paths``
    (same resolved path) is read once.

    Raises:
        ArtefactError: naming the first file that is missing, truncated, corrupt or foreign.
    """
    seen = {a.path.resolve() for a in have}
    out = []
    for p in paths:
        art = read_artefact(Path(p))
        if art.path.resolve() not in seen:
            seen.add(art.path.resolve())
            out.append(art)
    return out


def _anchor(stage: str, used: set[str]) -> str:
    """A unique element id ``stage-<name>``; repeats get ``-2``, ``-3`` ... (``used`` is updated)."""
    base = "stage-" + (re.sub(r"[^A-Za-z0-9_-]+", "-", stage).strip("-") or "unnamed")
    anchor, n = base, 2
    while anchor in used:
        anchor, n = f"{base}-{n}", n + 1
    used.add(anchor)
    return anchor


def stale_keys(art: Artefact, run_config: dict[str, Any] | None) -> list[str]:
    """Config keys whose value in the artefact's provenance differs from the run's (the groups its stage read)."""
    if run_config is None:
        return []
    made = art.provenance.config()
    return [k for group, value in made.items() for k in differing_keys(value, _group(run_config, group), f"{group}.")]


def _group(tree: dict[str, Any], key: str) -> Any:
    for part in key.split("."):
        if not isinstance(tree, dict) or part not in tree:
            return "<absent>"
        tree = tree[part]
    return tree


def stale_note(keys: list[str], included: bool) -> str:
    """The banner of a section whose artefact was made under another config than the run's."""
    if not keys:
        return ""
    shown = ", ".join(f"<code>{html.escape(k)}</code>" for k in keys[:8]) + (f" and {len(keys) - 8} more" if len(keys) > 8 else "")
    what = "Included from another run" if included else "Stale"
    return (f'<p class="stale"><b>{what}:</b> this artefact was made under other values of {shown} '
            "than this run's config (.hydra/config.yaml); its figures do not describe this run's settings.</p>")


def render_sections(artefacts: list[Artefact], included: Sequence[Artefact] = (), run_config: dict[str, Any] | None = None,
                    ) -> list[RenderedSection]:
    """Render each artefact with its stage's renderer and attach its provenance.

    Args:
        artefacts: the ordered artefacts.
        included: those of ``artefacts`` that come from outside the run folder; their
            sections show the path as given instead of the file name.
        run_config: the run's config as plain data: every section whose artefact was made under other
            values of the groups its stage read carries a visible stale note (None: not checked).

    Returns:
        The accuracy report first (:mod:`swingopt.reports.sections.accuracy`: the whole result on one screen, when the
        run has any artefact it draws from), then one section per artefact, plus the "Offline presets side by side"
        section after the last offline section when two or more offline artefacts carry a summary.
    """
    used: set[str] = set()
    extra = {id(a) for a in included}
    out = []
    for art in artefacts:
        sec: Section = renderer_for(art.stage)(art)
        note = stale_note(stale_keys(art, run_config), id(art) in extra)
        out.append(
            RenderedSection(
                stage=art.stage, title=sec.title, anchor=_anchor(art.stage, used),
                file=str(art.path) if id(art) in extra else art.path.name,
                html=note + sec.html, provenance=provenance_html(art.provenance),
            )
        )
    comparison = render_presets(artefacts, [s.anchor for s in out], [s.file for s in out])
    if comparison is not None:
        last = max(i for i, a in enumerate(artefacts) if a.stage == PRESETS_AFTER)
        out.insert(last + 1, RenderedSection(
            stage=comparison.stage, title=comparison.title, anchor=_anchor(comparison.stage, used), file="",
            html=comparison.html, provenance="",
        ))
    headline = render_accuracy_report(artefacts)
    if headline is not None:  # the accuracy report: first, above the per-stage sections
        out.insert(0, RenderedSection(stage=headline.stage, title=headline.title, anchor=_anchor(headline.stage, used), file="",
                                      html=headline.html, provenance=""))
    return out


def _environment() -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.PackageLoader("swingopt.reports", "templates"),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
    )


def render_html(run_dir: Path, sections: list[RenderedSection], created: str | None = None,
                included: Sequence[Path] = ()) -> str:
    """Render the full page for already-rendered sections.

    Args:
        run_dir: shown in the header.
        sections: the ordered sections.
        created: header timestamp (default: now, UTC).
        included: artefact files from outside ``run_dir``, listed in the header.
    """
    created = created or datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")
    n_figures = sum(s.html.count(FIGURE_MARK) for s in sections)
    return _environment().get_template(TEMPLATE_NAME).render(
        run_dir=str(run_dir), run_name=Path(run_dir).name, created=created, version=__version__,
        sections=sections, n_artefacts=sum(1 for s in sections if s.file), included=[str(p) for p in included],
        n_figures=n_figures, plotly_js=plotly.offline.get_plotlyjs(),
    )


def run_config_of(run_dir: Path) -> dict[str, Any] | None:
    """The run's composed config as Hydra saved it (``<run_dir>/.hydra/config.yaml``), or None."""
    path = Path(run_dir) / ".hydra" / "config.yaml"
    if not path.is_file():
        return None
    data = yaml.safe_load(path.read_text())
    return data if isinstance(data, dict) else None


def build_report(run_dir: Path, out: Path | None = None, include: Sequence[Path] = (),
                 run_config: dict[str, Any] | None = None) -> Path:
    """Build the HTML report of ``run_dir`` and write it atomically.

    Args:
        run_dir: the run folder holding one ``<stage>.mcap`` per finished stage.
        out: destination file (default: ``run_dir/report.html``).
        include: extra artefact files (e.g. ``runs/ext/offline.mcap`` of another run),
            validated like the run folder's and shown after them within their stage.
        run_config: the run's config as plain data, for the stale notes (default: the run dir's
            ``.hydra/config.yaml`` when there is one).

    Returns:
        The path written.

    Raises:
        ArtefactError: no artefact in ``run_dir``, or one of its or ``include``'s files is
            missing, truncated, corrupt or foreign (nothing is written then).
    """
    run_dir = Path(run_dir)
    dest = Path(out) if out is not None else run_dir / REPORT_NAME
    if dest.is_dir():
        raise ArtefactError(dest, "is a folder: the report needs a file path (e.g. --out report.html)")
    own = load_artefacts(run_dir)
    extra = load_included(include, own)
    artefacts = sorted(own + extra, key=stage_sort_key)  # stable: the run folder's first on ties
    sections = render_sections(artefacts, extra, run_config if run_config is not None else run_config_of(run_dir))
    text = render_html(run_dir.resolve(), sections, included=[a.path for a in extra])
    atomic_write_text(dest, text)
    return dest
