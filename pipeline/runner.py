"""Stage runner: order the stages, skip the ones that are up to date, record provenance.

A stage's *fingerprint* is the SHA-256 of its name, the package version, the
resolved config sections it declares (``Stage.config_keys``) and the SHA-256 digests
of its input artefacts. The fingerprint is stored in the artefact's provenance
metadata. When ``<run_dir>/<stage>.mcap`` exists, is valid, and carries the same
fingerprint, the stage is skipped; so rerunning a killed run in the same run dir
resumes it, and changing an override recomputes only the stages whose config or
inputs changed, i.e. that stage and the ones after it.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from swingopt.pipeline import __version__
from swingopt.pipeline.artefacts import ArtefactWriter, Provenance, file_digest, read_artefact, read_provenance
from swingopt.pipeline.atomic import remove_stale_tmp
from swingopt.pipeline.config import PIPELINE_STAGES, SwingoptConf
from swingopt.pipeline.errors import StageError

log = logging.getLogger("swingopt")


@dataclass(frozen=True)
class StageRecord:
    """What happened to one stage.

    Attributes:
        name: stage name.
        path: its artefact.
        status: ``"ran"`` or ``"skipped"`` (up to date).
        wall_time_s: wall time of the stage [s] (0 when skipped).
        fingerprint: the stage's fingerprint.
    """

    name: str
    path: Path
    status: str
    wall_time_s: float
    fingerprint: str


@dataclass(frozen=True)
class RunResult:
    """Outcome of :func:`run_stages`."""

    run_dir: Path
    records: list[StageRecord]


def plan(requested: list[str], registry: dict[str, type], provided: tuple[str, ...] = ()) -> list[str]:
    """Requested stages plus everything they need, in dependency order.

    Args:
        requested: stage names asked for.
        registry: stage classes by name.
        provided: stages whose artefacts are given (``inputs``): not run, and their own inputs are not needed.

    Raises:
        StageError: an unknown or not yet implemented stage, or a dependency cycle.
    """
    order: list[str] = []
    visiting: set[str] = set()

    def visit(name: str) -> None:
        if name in order or name in provided:
            return
        if name not in registry:
            problem = "is not implemented yet" if name in PIPELINE_STAGES else "is unknown"
            raise StageError(name, problem, sorted(registry))
        if name in visiting:
            raise StageError(name, "is part of a dependency cycle")
        visiting.add(name)
        for dep in registry[name].requires:
            visit(dep)
        visiting.discard(name)
        order.append(name)

    for name in requested:
        visit(name)
    return order


def _section(conf_dict: dict[str, Any], key: str) -> Any:
    node: Any = conf_dict
    for part in key.split("."):
        node = node[part]
    return node


def fingerprint(stage: str, conf_dict: dict[str, Any], config_keys: tuple[str, ...], inputs: dict[str, str]) -> str:
    """SHA-256 (hex) of the stage name, package version, its config sections and input digests."""
    payload = {
        "stage": stage,
        "version": __version__,
        "config": {k: _section(conf_dict, k) for k in config_keys},
        "inputs": dict(sorted(inputs.items())),
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()


def _config_yaml(conf_dict: dict[str, Any], keys: tuple[str, ...]) -> str:
    import yaml

    return yaml.safe_dump({k: _section(conf_dict, k) for k in keys}, sort_keys=False)


def run_stages(conf: SwingoptConf, conf_dict: dict[str, Any], run_dir: Path, registry: dict[str, type] | None = None) -> RunResult:
    """Run the configured stages in ``run_dir``.

    Args:
        conf: validated config.
        conf_dict: the same config as plain containers (resolved), for fingerprints.
        run_dir: folder of the artefacts (the Hydra run dir).
        registry: stage classes by name (default: :data:`swingopt.stages.STAGES`).
    """
    from swingopt.stages import STAGES, StageContext

    registry = STAGES if registry is None else registry
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    for stale in remove_stale_tmp(run_dir):
        log.warning("removed %s, left by an interrupted run", stale.name)
    provided = {}
    for name, given in conf.inputs.given().items():
        art = read_artefact(given, expected_stage=name)  # raises ArtefactError: truncated, foreign, wrong stage
        provided[name] = art.path.resolve()
        log.info("input %s: %s (given, not recomputed)", name, provided[name])
    order = plan(list(conf.stages), registry, tuple(provided))
    stages = {name: registry[name]() for name in order}
    for name in order:  # check every stage's config before any artefact is written
        stages[name].preflight(conf)
    log.info("stages: %s (run dir %s)", " -> ".join(order), run_dir)
    records = []
    for k, name in enumerate(order, 1):
        stage = stages[name]
        inputs = {dep: provided.get(dep, run_dir / registry[dep].produces()) for dep in stage.requires}
        digests = {dep: file_digest(p) for dep, p in inputs.items()}
        fp = fingerprint(name, conf_dict, stage.config_keys, digests)
        path = run_dir / stage.produces()
        prov = read_provenance(path)
        if prov is not None and prov.fingerprint == fp and not conf.force:
            log.info("[%d/%d] %s: up to date, skipped (%s)", k, len(order), name, path.name)
            records.append(StageRecord(name, path, "skipped", 0.0, fp))
            continue
        log.info("[%d/%d] %s: running", k, len(order), name)
        t0 = time.perf_counter()
        with ArtefactWriter(path, name) as out:
            stage.run(StageContext(conf, run_dir, inputs, log), out)
            wall = time.perf_counter() - t0
            out.set_provenance(Provenance(
                stage=name, fingerprint=fp, config_yaml=_config_yaml(conf_dict, stage.config_keys), inputs=digests,
                package_version=__version__, wall_time_s=wall,
                created_utc=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            ))
        log.info("[%d/%d] %s: done in %.2f s -> %s", k, len(order), name, wall, path)
        records.append(StageRecord(name, path, "ran", wall, fp))
    return RunResult(run_dir, records)
