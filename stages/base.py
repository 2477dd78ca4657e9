"""What a stage is: its name, the artefacts it reads, the config it depends on, and its run.

The runner (:mod:`swingopt.pipeline.runner`) gives each stage a
:class:`StageContext` and an open :class:`~swingopt.pipeline.artefacts.ArtefactWriter`
for ``<run_dir>/<name>.mcap``. A stage writes its channels and attachments; the
runner adds provenance and closes the file atomically.
"""

from __future__ import annotations

import logging
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

from swingopt.pipeline.artefacts import Artefact, ArtefactWriter, read_artefact
from swingopt.pipeline.config import SwingoptConf
from swingopt.pipeline.errors import StageError


@dataclass
class StageContext:
    """Everything a stage may use.

    Attributes:
        conf: validated configuration.
        run_dir: the Hydra run dir, where artefacts live.
        inputs: artefact path of each required stage.
        log: logger for progress messages.
    """

    conf: SwingoptConf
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
        name: stage name.
        requires: names of the stages whose artefacts it reads (``<stage>.mcap`` each).
        config_keys: top-level config sections its result depends on (part of its fingerprint).
    """

    name: ClassVar[str]
    requires: ClassVar[tuple[str, ...]] = ()
    config_keys: ClassVar[tuple[str, ...]] = ()

    @classmethod
    def produces(cls) -> str:
        """File name of the artefact the stage writes in the run dir."""
        return f"{cls.name}.mcap"

    def preflight(self, conf: SwingoptConf) -> None:
        """Check the stage's inputs from config before any stage runs (raise a SwingoptError)."""

    @abstractmethod
    def run(self, ctx: StageContext, out: ArtefactWriter) -> None:
        """Compute and write the stage's artefact into ``out``."""
