"""The report as a hook after the stages (entry point ``swingopt.hooks: report``): checked up front, built at the end."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any, ClassVar

from swingopt.pipeline.artefacts import read_artefact, read_provenance
from swingopt.pipeline.config import to_plain
from swingopt.pipeline.errors import ArtefactError, ConfigError
from swingopt.pipeline.registry import load_registry
from swingopt.pipeline.stage import Hook
from swingopt.reports.config import ReportConf


class ReportHook(Hook):
    """Build ``report.html`` from the run dir's artefacts (and ``report.include``)."""

    name: ClassVar[str] = "report"
    config_group: ClassVar[str | None] = "report"
    config_schema: ClassVar[type | None] = ReportConf

    def preflight(self, conf: Any, run_dir: Path) -> None:
        """Before any stage runs: the included artefacts, stray artefacts in the run dir, the report's path.

        Raises:
            ConfigError: an included file is missing, truncated, corrupt or foreign (naming ``report.include``), or
                ``report.filename`` exists as a folder.
            ArtefactError: a stray ``.mcap`` file in the run dir is not a valid artefact.
        """
        rep = conf.report
        if not rep.enabled:
            return
        for path in rep.include:
            try:
                read_artefact(Path(path))
            except ArtefactError as e:
                raise ConfigError("report.include", path, "paths of existing swingopt artefact files (.mcap)", e.problem) from None
        own = {cls.produces() for cls in load_registry().stages.values()}
        for path in sorted(Path(run_dir).glob("*.mcap")):
            if path.name not in own and read_provenance(path) is None:
                read_artefact(path)  # raises, naming the problem
                raise ArtefactError(path, "not a valid swingopt artefact")  # pragma: no cover - read_artefact raised
        dest = Path(run_dir) / rep.filename
        if dest.is_dir():
            raise ConfigError("report.filename", rep.filename, "a file name that is not a folder in the run dir", f"{dest} is a folder")

    def after_stages(self, conf: Any, run_dir: Path, log: logging.Logger) -> dict[str, str]:
        """Build the report; return ``{"report": path}``."""
        if not conf.report.enabled:
            return {}
        # lazy: the builder imports every section (torch, matplotlib, plotly: 2.4 s), which bad input must not wait for
        from swingopt.reports.builder import build_report

        path = build_report(Path(run_dir), Path(run_dir) / conf.report.filename, include=[Path(p) for p in conf.report.include],
                            run_config=to_plain(conf))
        log.info("report: %s", path)
        return {"report": str(path)}
