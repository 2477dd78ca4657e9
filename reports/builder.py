"""Build the self-contained HTML report of a run folder from its MCAP artefacts alone.

Usage::

    from swingopt.reports.builder import build_report
    path = build_report(Path("runs/2024-01-01_000000"))

The page inlines plotly.js once, its CSS and every image (``data:`` URIs), so it
opens offline and references no external URL.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import jinja2
import plotly.offline

from swingopt.pipeline import __version__
from swingopt.pipeline.artefacts import Artefact, read_artefact
from swingopt.pipeline.atomic import atomic_write_text
from swingopt.pipeline.errors import ArtefactError
from swingopt.reports.sections import Section, renderer_for
from swingopt.reports.sections.generic import provenance_html

STAGE_ORDER: tuple[str, ...] = ("model", "keypose", "offline", "patterns", "validate", "online")
"""Pipeline order of the stages; unknown stages follow, alphabetically."""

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
        file: the artefact's file name.
        html: the renderer's body.
        provenance: the provenance block.
    """

    stage: str
    title: str
    anchor: str
    file: str
    html: str
    provenance: str


def stage_sort_key(art: Artefact) -> tuple[int, str, str]:
    """Sort key: known stages in pipeline order, then unknown ones by name, then file name."""
    rank = STAGE_ORDER.index(art.stage) if art.stage in STAGE_ORDER else len(STAGE_ORDER)
    return rank, art.stage, art.path.name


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


def _anchor(stage: str, used: set[str]) -> str:
    base = "stage-" + (re.sub(r"[^A-Za-z0-9_-]+", "-", stage).strip("-") or "unnamed")
    anchor, n = base, 2
    while anchor in used:
        anchor, n = f"{base}-{n}", n + 1
    used.add(anchor)
    return anchor


def render_sections(artefacts: list[Artefact]) -> list[RenderedSection]:
    """Render each artefact with its stage's renderer and attach its provenance."""
    used: set[str] = set()
    out = []
    for art in artefacts:
        sec: Section = renderer_for(art.stage)(art)
        out.append(
            RenderedSection(
                stage=art.stage, title=sec.title, anchor=_anchor(art.stage, used), file=art.path.name,
                html=sec.html, provenance=provenance_html(art.provenance),
            )
        )
    return out


def _environment() -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.PackageLoader("swingopt.reports", "templates"),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
    )


def render_html(run_dir: Path, sections: list[RenderedSection], created: str | None = None) -> str:
    """Render the full page for already-rendered sections.

    Args:
        run_dir: shown in the header.
        sections: the ordered sections.
        created: header timestamp (default: now, UTC).
    """
    created = created or datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")
    n_figures = sum(s.html.count(FIGURE_MARK) for s in sections)
    return _environment().get_template(TEMPLATE_NAME).render(
        run_dir=str(run_dir), run_name=Path(run_dir).name, created=created, version=__version__,
        sections=sections, n_figures=n_figures, plotly_js=plotly.offline.get_plotlyjs(),
    )


def build_report(run_dir: Path, out: Path | None = None) -> Path:
    """Build the HTML report of ``run_dir`` and write it atomically.

    Args:
        run_dir: the run folder holding one ``<stage>.mcap`` per finished stage.
        out: destination file (default: ``run_dir/report.html``).

    Returns:
        The path written.

    Raises:
        ArtefactError: no artefact in ``run_dir``, or one is truncated, corrupt or foreign
            (nothing is written then).
    """
    run_dir = Path(run_dir)
    sections = render_sections(load_artefacts(run_dir))
    text = render_html(run_dir.resolve(), sections)
    dest = Path(out) if out is not None else run_dir / REPORT_NAME
    atomic_write_text(dest, text)
    return dest
