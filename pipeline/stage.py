"""The stage contract: what a stage declares, what it is given, and what it writes.

A stage is a class with class attributes the framework reads (its name, the stages
whose artefacts it reads, its config group and schema, its channels and its report
section) and two methods: :meth:`Stage.preflight` (check the config before any stage
runs) and :meth:`Stage.run` (compute and write ``<run_dir>/<name>.mcap``). The runner
(:mod:`swingopt.pipeline.runner`) gives each stage a :class:`StageContext` and an open
:class:`~swingopt.pipeline.artefacts.ArtefactWriter`; the stage writes its channels and
attachments, the runner adds provenance and closes the file atomically.

Stages are found through the ``swingopt.stages`` entry-point group
(:mod:`swingopt.pipeline.registry`); the framework names none of them.
"""

from __future__ import annotations

import importlib
import logging
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from swingopt.pipeline.artefacts import Artefact, ArtefactWriter, read_artefact
from swingopt.pipeline.errors import StageError


@dataclass
class StageContext:
    """Everything a stage may use.

    Attributes:
        conf: the validated configuration (every group; ``conf.<group>`` is the group's schema object).
        run_dir: the Hydra run dir, where artefacts live.
        inputs: artefact path of each required stage.
        log: logger for progress messages.
    """

    conf: Any
    run_dir: Path
    inputs: dict[str, Path] = field(default_factory=dict)
    log: logging.Logger = field(default_factory=lambda: logging.getLogger("swingopt"))

    def artefact(self, stage: str) -> Artefact:
        """Read the artefact of a required stage (validated, with the expected stage)."""
        if stage not in self.inputs:
            raise StageError(stage, "is not an input of this stage", sorted(self.inputs))
        return read_artefact(self.inputs[stage], expected_stage=stage)


class Stage(ABC):
    """A pipeline stage.

    Class attributes:
        name: stage name; its artefact is ``<name>.mcap``.
        requires: names of the stages whose artefacts it reads.
        after: names of stages it runs after when both are in one run (order only: they are neither pulled into the
            run nor read; a name that is not installed is ignored), e.g. ``validate`` after ``patterns``.
        config_group: its config group (``conf/<group>/``; ``conf.<group>`` at run time), or None.
        config_schema: the dataclass of that group (fields carry their checks, no defaults:
            :mod:`swingopt.pipeline.schema`).
        config_keys: config groups its result depends on (part of its fingerprint).
        channels: topic -> message dataclass (:mod:`swingopt.pipeline.messages`) of its own channels.
        report: ``"module:function"`` rendering its report section from its artefact (None: generic).
        work: the module doing the work, with ``preflight(conf)`` (optional) and ``run(ctx, out)`` functions; imported
            only when the stage checks or runs, so that a declaration stays light (the registry imports every
            declaration when a command starts). None: the class overrides :meth:`preflight` / :meth:`run` itself.
        rows: ``"module:function"`` giving :meth:`table_rows` (None: no rows).
        summary: one line for the stage table of ``swingopt --help``-like listings.
        typical_wall_s: the stage's measured wall time on this project's reference machine (2 cores) with the
            default config, for the log's "typically" (None: not measured); :meth:`typical_s` may refine it by config.
    """

    name: ClassVar[str]
    requires: ClassVar[tuple[str, ...]] = ()
    after: ClassVar[tuple[str, ...]] = ()
    config_group: ClassVar[str | None] = None
    config_schema: ClassVar[type | None] = None
    config_keys: ClassVar[tuple[str, ...]] = ()
    channels: ClassVar[dict[str, type]] = {}
    report: ClassVar[str | None] = None
    work: ClassVar[str | None] = None
    rows: ClassVar[str | None] = None
    summary: ClassVar[str] = ""
    typical_wall_s: ClassVar[float | None] = None

    def typical_s(self, conf: Any) -> float | None:
        """How long the stage typically takes with ``conf`` on 2 cores [s], measured (None: unknown for this config)."""
        return self.typical_wall_s

    @classmethod
    def produces(cls) -> str:
        """File name of the artefact the stage writes in the run dir."""
        return f"{cls.name}.mcap"

    def preflight(self, conf: Any) -> None:
        """Check the stage's inputs from config before any stage runs (raise a SwingoptError): ``work``'s
        ``preflight(conf)`` where it has one."""
        check = getattr(self._work(), "preflight", None) if self.work else None
        if check is not None:
            check(conf)

    def run(self, ctx: StageContext, out: ArtefactWriter) -> None:
        """Compute and write the stage's artefact into ``out``: ``work``'s ``run(ctx, out)``."""
        if not self.work:
            raise NotImplementedError(f"stage {self.name!r} declares no work module and does not override run()")
        self._work().run(ctx, out)

    @classmethod
    def _work(cls) -> Any:
        assert cls.work is not None
        return importlib.import_module(cls.work)

    @classmethod
    def table_rows(cls, art: Artefact) -> list[dict[str, Any]]:
        """Rows this stage's artefact adds to a sweep's table (``swingopt-aggregate``): flat ``{column: value}``
        dicts of numbers, strings or booleans, one per case the artefact holds (``rows``; default: none)."""
        if not cls.rows:
            return []
        module, function = cls.rows.split(":")
        rows: list[dict[str, Any]] = getattr(importlib.import_module(module), function)(art)
        return rows


class Hook(ABC):
    """A step after the stages (the HTML report, an aggregation): found through ``swingopt.hooks``.

    Class attributes:
        name: hook name.
        config_group, config_schema: as for :class:`Stage`.
    """

    name: ClassVar[str]
    config_group: ClassVar[str | None] = None
    config_schema: ClassVar[type | None] = None

    def preflight(self, conf: Any, run_dir: Path) -> None:  # noqa: B027 - optional hook
        """Check the hook's config before any stage runs (raise a SwingoptError)."""

    @abstractmethod
    def after_stages(self, conf: Any, run_dir: Path, log: logging.Logger) -> dict[str, str]:
        """Run after the stages; return lines for the command's summary (name -> path or figure)."""
