"""``swingopt-aggregate SWEEP_DIR``: one table of a Hydra multirun's jobs, their artefacts' rows and their errors.

A multirun (``swingopt -m ...``, any launcher: basic, joblib, submitit, Ray) leaves one run dir
per job under the sweep dir, each with ``.hydra/overrides.yaml``, its artefacts and, when it
failed, ``error.txt``. This tool reads every job: its overrides, its status (``ok``, or
``failed`` with the error's first line, or ``missing`` for a job dir without artefacts), and
the rows each artefact's stage contributes (:meth:`~swingopt.pipeline.stage.Stage.table_rows`,
found through the registry). It writes

* ``<sweep>/aggregate.parquet``: the table (pandas, one row per case; job columns first);
* ``<sweep>/aggregate.mcap``: the same table as a typed artefact (stage ``aggregate``), so the
  HTML report is built from artefacts alone, like every other report;

and prints the path of each; ``swingopt-report SWEEP_DIR`` then builds the sweep's HTML report. A
failed job is a row with its error, never dropped.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

from swingopt.pipeline import __version__
from swingopt.pipeline.artefacts import ArtefactWriter, Provenance, read_artefact
from swingopt.pipeline.errors import EXIT_CODE, ArtefactError, SwingoptError
from swingopt.pipeline.messages import doc, message
from swingopt.pipeline.registry import Registry, load_registry

STAGE = "aggregate"
TABLE_TOPIC = "/aggregate/table"
JOB_COLUMNS = ("job", "overrides", "status", "error")


@message("swingopt.AggregateTable")
@dataclass
class AggregateTable:
    """The table of a sweep: one row per case of every job (a failed job is one row with its error)."""

    sweep_dir: str
    columns: list[str]
    rows: list[dict[str, Any]] = field(metadata=doc("column -> value (number, string, boolean or null)"))
    jobs: int
    failed_jobs: int


def _cell(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    return str(value)


def job_dirs(sweep_dir: Path) -> list[Path]:
    """Job folders of a sweep: those holding Hydra's ``.hydra/overrides.yaml``, in job-number order when numeric."""
    found = [p.parent.parent for p in Path(sweep_dir).glob("**/.hydra/overrides.yaml")]
    return sorted(found, key=lambda p: (0, int(p.name), "") if p.name.isdigit() else (1, 0, p.name))


def job_rows(job: Path, registry: Registry) -> list[dict[str, Any]]:
    """The rows of one job: its overrides and status, times each row its artefacts' stages contribute."""
    overrides = yaml.safe_load((job / ".hydra" / "overrides.yaml").read_text()) or []
    base: dict[str, Any] = {"job": job.name, "overrides": " ".join(map(str, overrides)), "status": "ok", "error": None}
    err = job / "error.txt"
    if err.is_file():
        lines = err.read_text(errors="replace").strip().splitlines()
        return [{**base, "status": "failed", "error": lines[0] if lines else "error"}]
    rows: list[dict[str, Any]] = []
    artefacts = sorted(job.glob("*.mcap"))
    for path in artefacts:
        try:
            art = read_artefact(path)
        except ArtefactError as e:
            rows.append({**base, "status": "failed", "error": str(e)})
            continue
        stage = registry.stages.get(art.stage)
        for row in stage.table_rows(art) if stage is not None else []:
            rows.append({**base, "stage": art.stage, **{k: _cell(v) for k, v in row.items()}})
    if not artefacts:
        return [{**base, "status": "missing", "error": "no artefact: the job did not finish (rerun the sweep into this dir)"}]
    return rows or [base]


def aggregate(sweep_dir: Path, registry: Registry | None = None) -> tuple[pd.DataFrame, Path, Path]:
    """Build the table of ``sweep_dir`` and write ``aggregate.parquet`` and ``aggregate.mcap`` there.

    Raises:
        ArtefactError: the folder holds no Hydra job.
    """
    registry = load_registry() if registry is None else registry
    sweep_dir = Path(sweep_dir)
    jobs = job_dirs(sweep_dir)
    if not jobs:
        raise ArtefactError(sweep_dir, "no multirun job here (no */.hydra/overrides.yaml); give the sweep dir of `swingopt -m`")
    rows = [row for job in jobs for row in job_rows(job, registry)]
    columns = list(JOB_COLUMNS) + sorted({k for r in rows for k in r} - set(JOB_COLUMNS))
    table = pd.DataFrame(rows, columns=columns)
    parquet = sweep_dir / "aggregate.parquet"
    table.to_parquet(parquet, index=False)
    failed = sum(1 for job in jobs if (job / "error.txt").is_file())
    mcap = sweep_dir / "aggregate.mcap"
    with ArtefactWriter(mcap, STAGE) as out:
        out.add_channel(TABLE_TOPIC, AggregateTable)
        cells = [{c: r.get(c) for c in columns} for r in rows]
        out.write(TABLE_TOPIC, AggregateTable(str(sweep_dir), columns, cells, len(jobs), failed), 0)
        out.attach("aggregate.parquet", parquet.read_bytes(), "application/vnd.apache.parquet")
        out.set_provenance(Provenance(
            stage=STAGE, fingerprint="", config_yaml=yaml.safe_dump({"jobs": [j.name for j in jobs]}), inputs={},
            package_version=__version__, wall_time_s=0.0,
            created_utc=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")))
    return table, parquet, mcap


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``swingopt-aggregate``: returns 0, or 2 on a swingopt error (one line on stderr)."""
    p = argparse.ArgumentParser(prog="swingopt-aggregate", description=__doc__.splitlines()[0] if __doc__ else None)
    p.add_argument("sweep_dir", type=Path, metavar="SWEEP_DIR", help="the sweep dir of `swingopt -m` (hydra.sweep.dir)")
    args = p.parse_args(argv)
    try:
        table, parquet, mcap = aggregate(args.sweep_dir)
        print(f"{len(table)} rows from {table['job'].nunique()} jobs ({int((table['status'] != 'ok').sum())} not ok)")
        print(parquet)
        print(mcap)
    except SwingoptError as exc:
        print(f"swingopt-aggregate: error: {exc}", file=sys.stderr)
        return EXIT_CODE
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
