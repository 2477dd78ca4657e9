"""Hydra callbacks of the ``swingopt`` command (configured in ``conf/config.yaml`` under ``hydra.callbacks``).

:class:`MultirunStatus`: a failing multirun job writes ``error.txt`` into its job folder and
returns, so that the other jobs go on (on every launcher: basic, joblib, submitit, Ray);
when the sweep ends this callback lists the failed jobs, each with its one-line error, and
makes the command exit 2.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from swingopt.pipeline.errors import EXIT_CODE

log = logging.getLogger("swingopt")


def failed_jobs(sweep_dir: Path) -> list[tuple[Path, str]]:
    """Job folders of ``sweep_dir`` holding an ``error.txt``, with the error's first line."""
    out = []
    for err in sorted(Path(sweep_dir).glob("**/error.txt")):
        first = err.read_text(errors="replace").strip().splitlines()
        out.append((err.parent, first[0] if first else "error"))
    return out


class MultirunStatus(Callback):
    """After a multirun: list the failed jobs and exit 2 if there are any."""

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        sweep_dir = Path(config.hydra.sweep.dir)
        failed = failed_jobs(sweep_dir)
        if not failed:
            return
        for job, line in failed:
            print(f"swingopt: job {job.name} failed: {line}", file=sys.stderr)
        print(f"swingopt: {len(failed)} multirun job(s) failed in {sweep_dir}", file=sys.stderr)
        raise SystemExit(EXIT_CODE)
