"""Per-stage report sections and the registry that maps a stage name to its renderer.

A renderer takes a validated :class:`~swingopt.pipeline.artefacts.Artefact` and
returns a :class:`Section` whose ``html`` is the stage-specific body; the builder
adds the provenance block and the section frame. Stages without a registered
renderer get :func:`swingopt.reports.sections.generic.render_generic`.

Register a renderer with the :func:`register` decorator (or by assigning into
:data:`SECTION_RENDERERS`) in a module imported by :func:`load_renderers`.
"""

from __future__ import annotations

import importlib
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

SECTION_RENDERERS: dict[str, Renderer] = {}
"""Stage name to section renderer."""

RENDERER_MODULES: tuple[str, ...] = ("swingopt.reports.sections.model", "swingopt.reports.sections.keypose", "swingopt.reports.sections.offline",
                                   "swingopt.reports.sections.validate")
"""Modules that register renderers when imported (later stages append theirs)."""


def register(stage: str) -> Callable[[Renderer], Renderer]:
    """Decorator registering ``fn`` as the section renderer of ``stage``."""

    def deco(fn: Renderer) -> Renderer:
        SECTION_RENDERERS[stage] = fn
        return fn

    return deco


def load_renderers() -> dict[str, Renderer]:
    """Import every module in :data:`RENDERER_MODULES` and return the registry."""
    for name in RENDERER_MODULES:
        importlib.import_module(name)
    return SECTION_RENDERERS


def renderer_for(stage: str) -> Renderer:
    """Return the renderer registered for ``stage``, or the generic one."""
    from swingopt.reports.sections.generic import render_generic

    return load_renderers().get(stage, render_generic)
