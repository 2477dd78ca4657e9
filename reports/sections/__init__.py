"""Report sections: the :class:`Section` a renderer returns, the generic renderer, and the sections drawn from several artefacts.

Each stage declares the renderer of its own section (``Stage.report = "module:function"``,
a function ``(Artefact) -> Section`` in the stage's package, e.g.
``swingopt.stages.offline.report:render_offline``); the builder
(:mod:`swingopt.reports.builder`) finds it through the stage registry. Stages without
one get :func:`swingopt.reports.sections.generic.render_generic`. Sections drawn from
several artefacts (the offline presets side by side) live here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from swingopt.pipeline.artefacts import Artefact


@dataclass
class Section:
    """One rendered stage of the report.

    Attributes:
        stage: stage name (``keypose``, ``offline`` ...).
        title: human-readable heading.
        html: the section body (trusted HTML, already escaped where needed).
    """

    stage: str
    title: str
    html: str


Renderer = Callable[["Artefact"], Section]
