"""Stage runner: order the stages, skip the ones that are up to date, record provenance.

A stage's *fingerprint* is the SHA-256 of its name, the package version, the
resolved config groups it declares (``Stage.config_keys``) and the content digests
of its input artefacts (:attr:`~swingopt.pipeline.provenance.Provenance.content_sha256`:
messages and attachments, not the file's bytes, so an upstream rerun that produces the
same content keeps everything downstream). The fingerprint is stored in the artefact's
provenance. When ``<run_dir>/<stage>.mcap`` exists, is valid, and carries the same
fingerprint, the stage is skipped; so rerunning a killed run in the same run dir
resumes it, and changing an override recomputes only the stages whose config or
inputs changed, i.e. that stage and the ones after it.

One run at a time works in a run dir (:class:`~swingopt.pipeline.rundir.RunDirLock`);
an artefact given with ``inputs.<stage>`` must have been made under the same config
groups as this run's, or the run stops naming the keys that differ.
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

import yaml

from swingopt.pipeline import __version__, interrupt
from swingopt.pipeline.artefacts import ArtefactWriter, Provenance, read_artefact, read_provenance
from swingopt.pipeline.errors import ArtefactError, StageError
from swingopt.pipeline.registry import Registry
from swingopt.pipeline.stage import Stage, StageContext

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


def _duration(seconds: float) -> str:
    """``0.5 s`` / ``12 s`` / ``2.5 min``."""
    return f"{seconds:.1f} s" if seconds < 10 else f"{seconds:.0f} s" if seconds < 90 else f"{seconds / 60:.1f} min"


def _typically(stages: dict, order: list[str], conf: Any) -> str:
    """``; typically 2.5 min on 2 cores`` from the stages' measured times (naming those with none)."""
    times = {name: stages[name].typical_s(conf) for name in order}
    known = [t for t in times.values() if t is not None]
    if not known:
        return ""
    unknown = [name for name, t in times.items() if t is None]
    rest = f" plus {', '.join(unknown)} (not measured for this config)" if unknown else ""
    return f"; typically {_duration(sum(known))} on 2 cores{rest}"


def plan(requested: list[str], registry: Registry, provided: tuple[str, ...] = ()) -> list[str]:
    """Requested stages plus everything they need, in data-flow order.

    Args:
        requested: stage names asked for.
        registry: the installed stages.
        provided: stages whose artefacts are given (``inputs``): not run, and their own inputs are not needed.

    Raises:
        StageError: an unknown stage (the message lists the installed ones).
    """
    needed: set[str] = set()

    def visit(name: str) -> None:
        if name in needed or name in provided:
            return
        if name not in registry.stages:
            raise StageError(name, "is not an installed stage", list(registry.order()))
        needed.add(name)
        for dep in registry.stages[name].requires:
            visit(dep)

    for name in requested:
        visit(name)
    return [name for name in registry.order() if name in needed]


def _section(conf_dict: dict[str, Any], key: str) -> Any:
    node: Any = conf_dict
    for part in key.split("."):
        node = node[part]
    return node


def _without(tree: Any, keys: frozenset[str], prefix: str) -> Any:
    """``tree`` (the config section at dotted ``prefix``) without the dotted ``keys``."""
    if not isinstance(tree, dict):
        return tree
    return {k: _without(v, keys, f"{prefix}{k}.") for k, v in tree.items() if f"{prefix}{k}" not in keys}


def fingerprint(stage: str, conf_dict: dict[str, Any], config_keys: tuple[str, ...], inputs: dict[str, str],
                display: frozenset[str] = frozenset()) -> str:
    """SHA-256 (hex) of the stage name, package version, its config sections (less the ``display`` keys, which change
    only what a run shows: :meth:`~swingopt.pipeline.registry.Registry.display_keys`) and input content digests."""
    payload = {
        "stage": stage,
        "version": __version__,
        "config": {k: _without(_section(conf_dict, k), display, f"{k}.") for k in config_keys},
        "inputs": dict(sorted(inputs.items())),
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()


def _config_yaml(conf_dict: dict[str, Any], keys: tuple[str, ...]) -> str:
    return yaml.safe_dump({k: _section(conf_dict, k) for k in keys}, sort_keys=False)


def differing_keys(a: Any, b: Any, prefix: str = "") -> list[str]:
    """Dotted keys whose values differ between two plain config trees (a key only one side has counts)."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b), key=str):
            out += differing_keys(a.get(k, "<absent>"), b.get(k, "<absent>"), f"{prefix}{k}.")
        return out
    return [] if a == b else [prefix.rstrip(".")]


def check_given_input(stage: type[Stage], prov: Provenance, conf_dict: dict[str, Any], path: Path,
                      display: frozenset[str] = frozenset()) -> None:
    """Refuse an ``inputs.<stage>`` artefact made under other values of the config groups its stage reads (the
    ``display`` keys, such as progress bars, may differ).

    Raises:
        ArtefactError: naming the keys that differ (at most 8), their values in the file and in this run.
    """
    made = prov.config()
    diff = [k for group in stage.config_keys for k in differing_keys(made.get(group, "<absent>"), _section(conf_dict, group), f"{group}.")
            if k not in display]
    if diff:
        shown = ", ".join(f"{k} (file {_lookup(made, k, stage.config_keys)!r}, run {_lookup(conf_dict, k)!r})" for k in diff[:8])
        more = f" and {len(diff) - 8} more" if len(diff) > 8 else ""
        raise ArtefactError(path, f"made under another config than this run's for stage '{stage.name}': {shown}{more}; "
                                  "run with the same values, or let the stage recompute (drop inputs."
                                  f"{stage.name})")


def _lookup(tree: Any, key: str, flat: tuple[str, ...] = ()) -> Any:
    """The value at dotted ``key``; ``flat`` lists keys stored whole (provenance records ``{"groups.b": ...}``)."""
    for head in flat:
        if key == head or key.startswith(head + "."):
            tree, key = tree.get(head, "<absent>"), key[len(head) + 1:]
            if not key:
                return tree
    for part in key.split("."):
        if not isinstance(tree, dict) or part not in tree:
            return "<absent>"
        tree = tree[part]
    return tree


def _given_inputs(conf: Any, conf_dict: dict[str, Any], registry: Registry) -> dict[str, tuple[Path, str]]:
    """The artefacts given with ``inputs.<stage>``: validated, of that stage, made under this run's config."""
    provided = {}
    for name, given in conf.inputs.given().items():
        art = read_artefact(given, expected_stage=name)  # raises ArtefactError: truncated, foreign, wrong stage
        check_given_input(registry.stages[name], art.provenance, conf_dict, art.path, registry.display_keys())
        provided[name] = (art.path.resolve(), art.provenance.content_sha256)
        log.info("input %s: %s (given, not recomputed)", name, provided[name][0])
    return provided


def run_stages(conf: Any, conf_dict: dict[str, Any], run_dir: Path, registry: Registry) -> RunResult:
    """Run the configured stages in ``run_dir`` (the caller holds the run dir's lock).

    Args:
        conf: validated config.
        conf_dict: the same config as plain containers (resolved), for fingerprints.
        run_dir: folder of the artefacts (the Hydra run dir).
        registry: the stages.

    Raises:
        SwingoptError: a stage's preflight or run fails, or an input artefact is invalid.
    """
    run_dir = Path(run_dir)
    provided = _given_inputs(conf, conf_dict, registry)
    order = plan(list(conf.stages), registry, tuple(provided))
    stages = {name: registry.stages[name]() for name in order}
    for name in order:  # check every stage's config before any artefact is written
        stages[name].preflight(conf)
    log.info("stages: %s (run dir %s)%s", " -> ".join(order), run_dir, _typically(stages, order, conf))
    display = registry.display_keys()
    records = []
    for k, name in enumerate(order, 1):
        stage = stages[name]
        inputs, digests = {}, {}
        for dep in stage.requires:
            if dep in provided:
                inputs[dep], digests[dep] = provided[dep]
            else:
                inputs[dep] = run_dir / registry.stages[dep].produces()
                prov = read_provenance(inputs[dep])
                if prov is None:
                    raise ArtefactError(inputs[dep], f"input of stage '{name}' is missing or invalid")
                digests[dep] = prov.content_sha256
        fp = fingerprint(name, conf_dict, stage.config_keys, digests, display)
        path = run_dir / stage.produces()
        prov = read_provenance(path)
        if prov is not None and prov.fingerprint == fp and not conf.force:
            log.info("[%d/%d] %s: up to date, skipped (%s)", k, len(order), name, path.name)
            records.append(StageRecord(name, path, "skipped", 0.0, fp))
            continue
        typical = stage.typical_s(conf)
        log.info("[%d/%d] %s: running%s", k, len(order), name, "" if typical is None else f" (typically {_duration(typical)} on 2 cores)")
        t0 = time.perf_counter()
        with ArtefactWriter(path, name) as out:
            stage.run(StageContext(conf, run_dir, inputs, log), out)
            interrupt.check()  # a solver may have swallowed Ctrl-C: nothing is written then
            wall = time.perf_counter() - t0
            out.set_provenance(Provenance(
                stage=name, fingerprint=fp, config_yaml=_config_yaml(conf_dict, stage.config_keys), inputs=digests,
                package_version=__version__, wall_time_s=wall,
                created_utc=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            ))
        log.info("[%d/%d] %s: done in %.2f s -> %s", k, len(order), name, wall, path)
        records.append(StageRecord(name, path, "ran", wall, fp))
    return RunResult(run_dir, records)
