"""Provenance of an artefact: which stage wrote it, from which config and inputs, and a digest of its content.

The record is stored in the artefact as the MCAP metadata record
:data:`PROVENANCE_METADATA` (``str -> str``; layout version :data:`PROVENANCE_FORMAT`).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from swingopt.pipeline.errors import ArtefactError

PROVENANCE_METADATA = "swingopt.provenance"
"""Name of the MCAP metadata record that holds a file's :class:`Provenance`."""

PROVENANCE_FORMAT = "2"
"""Version of the provenance record layout (key ``format``); 2 added ``content_sha256``."""


@dataclass(frozen=True)
class Provenance:
    """Where an artefact came from.

    Attributes:
        stage: producing stage name, e.g. ``"keypose"``.
        fingerprint: hex digest of stage config + input digests + package version
            (computed by the runner; equal fingerprints mean the stage may be skipped).
        config_yaml: the resolved stage config as YAML text.
        inputs: input artefact file name -> sha256 hex digest of that file.
        package_version: swingopt version that wrote the file.
        wall_time_s: stage wall time [s].
        created_utc: creation time, ISO-8601 in UTC (e.g. ``2025-01-31T12:00:00Z``).
        content_sha256: sha256 hex digest of the file's content (channels, schemas, messages,
            attachments and metadata other than this record), filled in by the writer. A later
            stage's fingerprint uses it, so an upstream rerun with identical content (other
            timestamps) does not invalidate what follows.
    """

    stage: str
    fingerprint: str
    config_yaml: str
    inputs: dict[str, str]
    package_version: str
    wall_time_s: float
    created_utc: str
    content_sha256: str = ""

    _KEYS = ("stage", "fingerprint", "config_yaml", "inputs", "package_version", "wall_time_s", "created_utc",
             "content_sha256")

    def to_metadata(self) -> dict[str, str]:
        """Return the MCAP metadata values (all ``str``).

        ``inputs`` is JSON-encoded (keys sorted), ``wall_time_s`` is the JSON
        (shortest round-trip) form of the float; a ``format`` key records the layout version.
        """
        return {
            "format": PROVENANCE_FORMAT,
            "stage": self.stage,
            "fingerprint": self.fingerprint,
            "config_yaml": self.config_yaml,
            "inputs": json.dumps(dict(self.inputs), sort_keys=True),
            "package_version": self.package_version,
            "wall_time_s": json.dumps(float(self.wall_time_s)),
            "created_utc": self.created_utc,
            "content_sha256": self.content_sha256,
        }

    @classmethod
    def from_metadata(cls, md: dict[str, str]) -> Provenance:
        """Parse the values written by :meth:`to_metadata`.

        Raises:
            ValueError: a key is missing or a value does not parse (the message names it).
        """
        if md.get("format") != PROVENANCE_FORMAT:
            raise ValueError(f"provenance format {md.get('format')!r}, this swingopt reads {PROVENANCE_FORMAT!r} "
                             "(written by another swingopt version: rerun its stage)")
        missing = [k for k in cls._KEYS if k not in md]
        if missing:
            raise ValueError(f"provenance metadata misses key(s) {', '.join(missing)}")
        try:
            inputs = json.loads(md["inputs"])
        except json.JSONDecodeError as e:
            raise ValueError(f"provenance key 'inputs' is not JSON: {e}") from None
        if not isinstance(inputs, dict) or not all(
            isinstance(k, str) and isinstance(v, str) for k, v in inputs.items()
        ):
            raise ValueError("provenance key 'inputs' must be a JSON object of str -> str")
        try:
            wall = float(json.loads(md["wall_time_s"]))
        except (json.JSONDecodeError, TypeError, ValueError):
            raise ValueError(f"provenance key 'wall_time_s' is not a number: {md['wall_time_s']!r}") from None
        if not md["stage"]:
            raise ValueError("provenance key 'stage' is empty")
        return cls(
            stage=md["stage"],
            fingerprint=md["fingerprint"],
            config_yaml=md["config_yaml"],
            inputs=inputs,
            package_version=md["package_version"],
            wall_time_s=wall,
            created_utc=md["created_utc"],
            content_sha256=md["content_sha256"],
        )

    def config(self) -> dict[str, Any]:
        """The config groups the stage read, as plain data (parsed from :attr:`config_yaml`)."""
        data = yaml.safe_load(self.config_yaml) or {}
        return data if isinstance(data, dict) else {}


def file_digest(path: str | Path) -> str:
    """Return the sha256 hex digest of the bytes of ``path``.

    Raises:
        ArtefactError: the file cannot be read.
    """
    h = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
    except OSError as e:
        raise ArtefactError(path, f"cannot read file for digest ({e.strerror or e})") from None
    return h.hexdigest()
