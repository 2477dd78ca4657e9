"""The ``report`` config group's schema (defaults: ``conf/config.yaml``'s ``report`` block)."""

from __future__ import annotations

from dataclasses import dataclass

from swingopt.pipeline.errors import ConfigError
from swingopt.pipeline.schema import flag, text, texts


@dataclass
class ReportConf:
    """HTML report (``report``)."""

    enabled: bool = flag("build report.html after the stages")
    filename: str = text(doc="file name of the report in the run dir")
    include: list[str] = texts(doc="artefacts of other runs to add, e.g. [runs/ext/offline.mcap]")

    def check(self, prefix: str) -> None:
        """A plain ``.html`` file name, and ``.mcap`` include paths (their content is checked by the hook's preflight)."""
        if not self.filename.endswith(".html") or "/" in self.filename:
            raise ConfigError(f"{prefix}filename", self.filename, "a file name ending in .html (no folder)")
        for path in self.include:
            if not str(path).endswith(".mcap"):
                raise ConfigError(f"{prefix}include", path, "paths of existing .mcap artefact files", "not a .mcap file")
