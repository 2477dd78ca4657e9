"""MCAP artefacts: the files that carry data from one stage to the next.

Every stage writes exactly one MCAP file with :class:`ArtefactWriter` and every
consumer opens it with :func:`read_artefact`. A swingopt artefact is a plain
MCAP file (zstd-compressed chunks) with:

* JSON channels (schema encoding ``jsonschema``, message encoding ``json``), so
  Foxglove can display them;
* attachments (raw bytes with a media type), e.g. a URDF or a ``.npz`` array file;
* metadata records (``name -> {str: str}``), one of which, named
  :data:`PROVENANCE_METADATA`, records which stage wrote the file and from what.

The writer enables every CRC MCAP has (chunk, data section, summary, attachment)
and writes via :func:`swingopt.pipeline.atomic.atomic_open`, so a crashed stage
never leaves a file under the final name. The reader checks the start and end
magic, all CRCs, the record structure and the summary statistics, and reports
every problem as :class:`~swingopt.pipeline.errors.ArtefactError` naming the file.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import struct
import sys
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np
from mcap.records import Attachment, Channel, DataEnd, Message, Metadata, Schema, Statistics
from mcap.stream_reader import CRCValidationError, StreamReader
from mcap.writer import CompressionType, Writer

from .atomic import atomic_open
from .errors import ArtefactError

PROVENANCE_METADATA = "swingopt.provenance"
"""Name of the MCAP metadata record that holds a file's :class:`Provenance`."""

PROVENANCE_FORMAT = "1"
"""Version of the provenance record layout (key ``format``)."""

MCAP_MAGIC = b"\x89MCAP0\r\n"
"""The 8 bytes an MCAP file starts and ends with."""

SCHEMA_ENCODING = "jsonschema"
MESSAGE_ENCODING = "json"

_OP_FOOTER = 0x02
_OP_CHUNK = 0x06
_OP_ATTACHMENT = 0x09
_OP_DATA_END = 0x0F
_FOOTER_RECORD_LEN = 1 + 8 + 8 + 8 + 4  # opcode, length, summary_start, summary_offset_start, crc


def _package_version() -> str:
    try:
        from . import __version__

        return str(__version__)
    except ImportError:  # pragma: no cover
        return "unknown"


# --------------------------------------------------------------------------- provenance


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
    """

    stage: str
    fingerprint: str
    config_yaml: str
    inputs: dict[str, str]
    package_version: str
    wall_time_s: float
    created_utc: str

    _KEYS = ("stage", "fingerprint", "config_yaml", "inputs", "package_version", "wall_time_s", "created_utc")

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
        }

    @classmethod
    def from_metadata(cls, md: dict[str, str]) -> Provenance:
        """Parse the values written by :meth:`to_metadata`.

        Raises:
            ValueError: a key is missing or a value does not parse (the message names it).
        """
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
        )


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


# --------------------------------------------------------------------------- writer


def _json_default(obj: Any) -> Any:
    """``json.dumps`` hook: numpy arrays and torch tensors -> nested lists, numpy scalars -> Python scalars."""
    if type(obj).__module__ == "torch" and hasattr(obj, "detach"):  # torch.Tensor, without importing torch here
        return obj.detach().cpu().numpy().tolist()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"object of type {type(obj).__name__} is not JSON serialisable")


def encode_json(message: Any) -> bytes:
    """Encode ``message`` as strict UTF-8 JSON (NaN/inf rejected, numpy converted).

    Raises:
        ValueError: the message holds NaN/inf or an object JSON cannot encode.
    """
    try:
        return json.dumps(message, default=_json_default, allow_nan=False, separators=(",", ":")).encode()
    except TypeError as e:
        raise ValueError(str(e)) from None


class ArtefactWriter:
    """Write one stage artefact; use as a context manager.

    Inside ``with`` the MCAP is written to a temporary sibling of ``path``; on a
    clean exit the provenance record is added, the MCAP is finished (summary,
    footer, end magic) and the file is renamed to ``path``. On an exception (or a
    clean exit without :meth:`set_provenance`) nothing appears under ``path`` and
    the temporary file is removed.

    Example::

        with ArtefactWriter(out / "keypose.mcap", "keypose") as w:
            w.add_channel("/keypose/angles", "swingopt.KeyPose", schema)
            w.write("/keypose/angles", {"q": q}, log_time_ns=0)
            w.set_provenance(prov)

    Args:
        path: final file name.
        stage: producing stage name; the provenance's ``stage`` must equal it.
    """

    def __init__(self, path: str | Path, stage: str) -> None:
        if not stage:
            raise ValueError("ArtefactWriter: stage name must not be empty")
        self.path = Path(path)
        self.stage = stage
        self._stack: contextlib.ExitStack | None = None
        self._writer: Writer | None = None
        self._channels: dict[str, int] = {}
        self._sequence: dict[str, int] = {}
        self._attachments: set[str] = set()
        self._metadata: set[str] = set()
        self._provenance: Provenance | None = None
        self._closed = False

    # context management -------------------------------------------------
    def __enter__(self) -> ArtefactWriter:
        if self._stack is not None or self._closed:
            raise RuntimeError("ArtefactWriter can be entered only once")
        stack = contextlib.ExitStack()
        f: IO[bytes] = stack.enter_context(atomic_open(self.path, "wb"))
        try:
            self._writer = Writer(
                f,
                compression=CompressionType.ZSTD,
                enable_crcs=True,
                enable_data_crcs=True,
            )
            self._writer.start(profile="", library=f"swingopt {_package_version()}")
        except BaseException:
            stack.__exit__(*sys.exc_info())
            raise
        self._stack = stack
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        stack = self._stack
        if stack is None:
            return
        try:
            if exc_type is not None:
                stack.__exit__(exc_type, exc, tb)  # removes the temporary file
                return
            try:
                self._finish()
            except BaseException:
                stack.__exit__(*sys.exc_info())
                raise
            stack.close()  # flush, fsync, rename
        finally:
            self._stack = self._writer = None
            self._closed = True

    def _finish(self) -> None:
        if self._provenance is None:
            raise ValueError(
                f"ArtefactWriter('{self.path}'): set_provenance() was not called; no file was written"
            )
        w = self._live()
        w.add_metadata(PROVENANCE_METADATA, self._provenance.to_metadata())
        w.finish()

    def _live(self) -> Writer:
        if self._writer is None or self._stack is None:
            raise RuntimeError("ArtefactWriter must be used inside a 'with' block")
        return self._writer

    # content ------------------------------------------------------------
    def add_channel(self, topic: str, schema_name: str, json_schema: dict) -> None:
        """Register a JSON channel.

        Args:
            topic: channel topic, e.g. ``"/tf"``; must be unique in the file.
            schema_name: schema name, e.g. ``"foxglove.FrameTransforms"`` (Foxglove
                recognises its own schemas by this exact name).
            json_schema: the JSON Schema of the messages (a dict).

        Raises:
            ValueError: the topic is already registered or a name is empty.
        """
        w = self._live()
        if not topic or not schema_name:
            raise ValueError("add_channel: topic and schema_name must be non-empty")
        if topic in self._channels:
            raise ValueError(f"add_channel: topic {topic!r} is already registered")
        schema_id = w.register_schema(
            name=schema_name, encoding=SCHEMA_ENCODING, data=json.dumps(json_schema).encode()
        )
        self._channels[topic] = w.register_channel(
            topic=topic, message_encoding=MESSAGE_ENCODING, schema_id=schema_id
        )
        self._sequence[topic] = 0

    def write(self, topic: str, message: dict, log_time_ns: int) -> None:
        """Write one JSON message.

        Args:
            topic: a topic registered with :meth:`add_channel`.
            message: JSON-serialisable dict; numpy arrays become (nested) lists and
                numpy scalars Python numbers. NaN and inf are rejected (not JSON).
            log_time_ns: message time [ns], >= 0 (also used as publish time).

        Raises:
            ValueError: unregistered topic, negative time, or a message JSON cannot encode.
        """
        w = self._live()
        if topic not in self._channels:
            raise ValueError(
                f"write: topic {topic!r} is not registered; registered: {', '.join(sorted(self._channels)) or 'none'}"
            )
        t = int(log_time_ns)
        if t < 0:
            raise ValueError(f"write: log_time_ns must be >= 0, got {log_time_ns}")
        try:
            data = encode_json(message)
        except ValueError as e:
            raise ValueError(f"write: message on {topic!r} cannot be JSON-encoded: {e}") from None
        seq = self._sequence[topic]
        self._sequence[topic] = seq + 1
        w.add_message(channel_id=self._channels[topic], log_time=t, data=data, publish_time=t, sequence=seq)

    def attach(self, name: str, data: bytes, media_type: str) -> None:
        """Add an attachment (e.g. a URDF, ``.npz`` arrays).

        Args:
            name: attachment name, unique in the file.
            data: the bytes.
            media_type: MIME type, e.g. ``"application/octet-stream"``.

        Raises:
            ValueError: duplicate or empty name.
        """
        w = self._live()
        if not name:
            raise ValueError("attach: name must not be empty")
        if name in self._attachments:
            raise ValueError(f"attach: attachment {name!r} already exists")
        self._attachments.add(name)
        w.add_attachment(create_time=0, log_time=0, name=name, media_type=media_type, data=bytes(data))

    def add_metadata(self, name: str, values: dict[str, str]) -> None:
        """Add a metadata record (``str -> str``).

        Raises:
            ValueError: the name is reserved (:data:`PROVENANCE_METADATA`) or
                duplicate, or a key/value is not a ``str``.
        """
        w = self._live()
        if name == PROVENANCE_METADATA:
            raise ValueError(f"add_metadata: {name!r} is reserved; use set_provenance()")
        if not name or name in self._metadata:
            raise ValueError(f"add_metadata: metadata name {name!r} is empty or already used")
        bad = [k for k, v in values.items() if not isinstance(k, str) or not isinstance(v, str)]
        if bad:
            raise ValueError(f"add_metadata: values must be str -> str; offending keys: {bad}")
        self._metadata.add(name)
        w.add_metadata(name, dict(values))

    def set_provenance(self, prov: Provenance) -> None:
        """Set the provenance; written when the ``with`` block exits cleanly.

        May be called again to replace it (e.g. to update the wall time).

        Raises:
            ValueError: ``prov.stage`` differs from the writer's stage.
        """
        if prov.stage != self.stage:
            raise ValueError(f"set_provenance: provenance stage {prov.stage!r} != writer stage {self.stage!r}")
        self._provenance = prov


# --------------------------------------------------------------------------- reader


@dataclass(frozen=True)
class ChannelInfo:
    """One channel of an artefact.

    Attributes:
        topic: channel topic.
        schema_name: schema name (e.g. ``foxglove.FrameTransforms``).
        message_count: number of messages on the channel.
    """

    topic: str
    schema_name: str
    message_count: int


@dataclass
class Artefact:
    """A validated, fully loaded artefact.

    Attributes:
        path: the file.
        stage: producing stage (``provenance.stage``).
        provenance: the file's provenance.
        channels: topic -> channel info.
        attachments: attachment name -> bytes.
        metadata: metadata record name -> values; includes the raw
            :data:`PROVENANCE_METADATA` record.
    """

    path: Path
    stage: str
    provenance: Provenance
    channels: dict[str, ChannelInfo]
    attachments: dict[str, bytes]
    metadata: dict[str, dict[str, str]]
    _messages: dict[str, list[tuple[int, dict]]] = field(default_factory=dict, repr=False)

    def messages(self, topic: str) -> list[tuple[int, dict]]:
        """Return ``(log_time_ns, decoded JSON)`` pairs of ``topic`` in log-time order.

        Messages with equal log time keep their order in the file.

        Raises:
            ArtefactError: the topic does not exist (the message lists the topics that do).
        """
        if topic not in self.channels:
            avail = ", ".join(sorted(self.channels)) or "none"
            raise ArtefactError(self.path, f"no topic {topic!r}; available topics: {avail}")
        return list(self._messages.get(topic, []))

    def first(self, topic: str) -> dict:
        """Return the first (earliest) message of ``topic``.

        Raises:
            ArtefactError: unknown topic or a topic without messages.
        """
        msgs = self.messages(topic)
        if not msgs:
            raise ArtefactError(self.path, f"topic {topic!r} has no messages")
        return msgs[0][1]


@dataclass
class _Scan:
    """Records of a structurally valid MCAP file whose CRCs all matched."""

    records: list[Any]
    missing_crcs: list[str]
    has_summary: bool


def _record_kind(record: Any) -> str:
    if isinstance(record, DataEnd):
        return "data section"
    name = type(record).__name__
    return "chunk" if name == "Chunk" else name.lower()


def _scan(path: Path) -> _Scan:
    """Read ``path`` and check magic, structure and every CRC; return its records.

    Raises:
        ArtefactError: for every problem.
    """
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise ArtefactError(path, "file not found") from None
    except IsADirectoryError:
        raise ArtefactError(path, "is a directory, not an MCAP file") from None
    except OSError as e:
        raise ArtefactError(path, f"cannot read file ({e.strerror or e})") from None

    n = len(data)
    if n < len(MCAP_MAGIC):
        if n > 0 and MCAP_MAGIC.startswith(data):
            raise ArtefactError(path, f"truncated: only {n} bytes, start magic incomplete")
        raise ArtefactError(path, f"not an MCAP file ({'empty' if n == 0 else 'bad start magic'})")
    if data[:8] != MCAP_MAGIC:
        raise ArtefactError(path, "not an MCAP file (bad start magic)")
    if n < 8 + _FOOTER_RECORD_LEN + 8 or data[-8:] != MCAP_MAGIC:
        raise ArtefactError(path, f"truncated: end magic missing ({n} bytes)")

    # Footer: the last record before the end magic.
    foot = n - 8 - _FOOTER_RECORD_LEN
    opcode, length, summary_start, _summary_offset_start, summary_crc = struct.unpack_from("<BQQQI", data, foot)
    if opcode != _OP_FOOTER or length != _FOOTER_RECORD_LEN - 9:
        raise ArtefactError(path, "corrupt: no footer record before the end magic")
    if summary_start > foot:
        raise ArtefactError(path, f"corrupt: footer points to summary at {summary_start} past the footer")
    missing: list[str] = []
    if summary_crc == 0:
        missing.append("summary")
    else:
        crc_from = summary_start if summary_start else foot
        if zlib.crc32(data[crc_from : n - 8 - 4]) != summary_crc:
            raise ArtefactError(path, "CRC mismatch in summary section")

    # Walk the data section record by record (no decoding) up to DataEnd; check the
    # data-section CRC and attachment CRCs before anything gets decompressed.
    pos = 8
    data_end_at = -1
    while pos < foot:
        if pos + 9 > foot:
            raise ArtefactError(path, f"corrupt: record header at offset {pos} runs into the footer")
        op, rlen = struct.unpack_from("<BQ", data, pos)
        body = pos + 9
        if body + rlen > foot:
            raise ArtefactError(path, f"corrupt: record at offset {pos} (opcode {op:#04x}) runs past the data section")
        if op == _OP_ATTACHMENT and rlen >= 4:
            (acrc,) = struct.unpack_from("<I", data, body + rlen - 4)
            if acrc == 0:
                missing.append(f"attachment at offset {pos}")
            elif zlib.crc32(data[body : body + rlen - 4]) != acrc:
                raise ArtefactError(path, f"CRC mismatch in attachment at offset {pos}")
        if op == _OP_CHUNK and rlen >= 28:
            (ccrc,) = struct.unpack_from("<I", data, body + 24)  # after start/end time, uncompressed size
            if ccrc == 0:
                missing.append(f"chunk at offset {pos}")
        if op == _OP_DATA_END:
            data_end_at = pos
            break
        pos = body + rlen
    if data_end_at < 0:
        raise ArtefactError(path, "corrupt: no DataEnd record")
    if rlen < 4:
        raise ArtefactError(path, "corrupt: DataEnd record too short")
    (data_crc,) = struct.unpack_from("<I", data, data_end_at + 9)
    data_crc_ok = True
    if data_crc == 0:
        missing.append("data section")
    else:
        data_crc_ok = zlib.crc32(data[:data_end_at]) == data_crc

    # Decode everything with the library, chunk CRCs validated.
    try:
        records = list(StreamReader(io.BytesIO(data), validate_crcs=True).records)
    except CRCValidationError as e:
        raise ArtefactError(path, f"CRC mismatch in {_record_kind(e.record)}") from None
    except Exception as e:  # McapError, struct.error, zstd/lz4 errors, ...: all mean a corrupt file
        if not data_crc_ok:
            raise ArtefactError(
                path, f"CRC mismatch in data section (decoding then failed: {type(e).__name__}: {e})"
            ) from None
        raise ArtefactError(path, f"corrupt: cannot decode records ({type(e).__name__}: {e})") from None
    if not data_crc_ok:
        raise ArtefactError(path, "CRC mismatch in data section")
    return _Scan(records=records, missing_crcs=missing, has_summary=summary_start != 0)


def _provenance_of(path: Path, scan: _Scan) -> Provenance:
    recs = [r for r in scan.records if isinstance(r, Metadata) and r.name == PROVENANCE_METADATA]
    if not recs:
        raise ArtefactError(path, f"no swingopt provenance metadata (foreign file): no '{PROVENANCE_METADATA}' record")
    if len(recs) > 1:
        raise ArtefactError(path, f"corrupt: {len(recs)} '{PROVENANCE_METADATA}' records, expected one")
    try:
        return Provenance.from_metadata(dict(recs[0].metadata))
    except ValueError as e:
        raise ArtefactError(path, f"malformed provenance metadata: {e}") from None


def _check_stage(path: Path, prov: Provenance, expected_stage: str | None) -> None:
    if expected_stage is not None and prov.stage != expected_stage:
        raise ArtefactError(path, f"written by stage '{prov.stage}', expected '{expected_stage}'")


def _check_crcs_present(path: Path, scan: _Scan) -> None:
    if scan.missing_crcs:
        raise ArtefactError(
            path, f"CRC missing in {', '.join(scan.missing_crcs)} (swingopt writes every CRC; file was altered)"
        )
    if not scan.has_summary:
        raise ArtefactError(path, "summary section missing")


def read_artefact(path: str | Path, expected_stage: str | None = None) -> Artefact:
    """Open, validate and fully load an artefact.

    Checks, in order: the file exists; start magic; end magic (truncation); footer
    and summary CRC; record structure, attachment CRCs and data-section CRC;
    decoding with chunk CRCs; provenance metadata present and well formed; the
    stage; that every CRC is present; summary statistics equal the decoded counts;
    channels are ``jsonschema``/``json``; every message is valid JSON.

    Args:
        path: the ``.mcap`` file.
        expected_stage: if given, the stage that must have written the file.

    Returns:
        The loaded :class:`Artefact`.

    Raises:
        ArtefactError: missing, truncated, corrupt, foreign or wrong-stage file.
    """
    path = Path(path)
    scan = _scan(path)
    prov = _provenance_of(path, scan)
    _check_stage(path, prov, expected_stage)
    _check_crcs_present(path, scan)

    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    attachments: dict[str, bytes] = {}
    metadata: dict[str, dict[str, str]] = {}
    messages: dict[int, list[tuple[int, int, dict]]] = {}
    stats: Statistics | None = None
    for i, rec in enumerate(scan.records):
        if isinstance(rec, Schema):
            schemas[rec.id] = rec
        elif isinstance(rec, Channel):
            channels.setdefault(rec.id, rec)
        elif isinstance(rec, Message):
            if rec.channel_id not in channels:
                raise ArtefactError(path, f"corrupt: message on unknown channel id {rec.channel_id}")
            try:
                decoded = json.loads(rec.data)
            except (json.JSONDecodeError, UnicodeDecodeError) as e:
                topic = channels[rec.channel_id].topic
                problem = f"corrupt: message on {topic!r} at {rec.log_time} ns is not JSON ({e})"
                raise ArtefactError(path, problem) from None
            messages.setdefault(rec.channel_id, []).append((rec.log_time, i, decoded))
        elif isinstance(rec, Attachment):
            if rec.name in attachments:
                raise ArtefactError(path, f"corrupt: duplicate attachment {rec.name!r}")
            attachments[rec.name] = bytes(rec.data)
        elif isinstance(rec, Metadata):
            if rec.name in metadata:
                raise ArtefactError(path, f"corrupt: duplicate metadata record {rec.name!r}")
            metadata[rec.name] = dict(rec.metadata)
        elif isinstance(rec, Statistics):
            stats = rec

    infos: dict[str, ChannelInfo] = {}
    by_topic: dict[str, list[tuple[int, dict]]] = {}
    for cid, ch in channels.items():
        schema = schemas.get(ch.schema_id)
        if ch.message_encoding != MESSAGE_ENCODING or schema is None or schema.encoding != SCHEMA_ENCODING:
            raise ArtefactError(
                path,
                f"channel {ch.topic!r} is not a JSON channel (message encoding {ch.message_encoding!r}, "
                f"schema encoding {schema.encoding if schema else None!r}); expected 'json'/'jsonschema'",
            )
        if ch.topic in infos:
            raise ArtefactError(path, f"corrupt: topic {ch.topic!r} appears on two channels")
        msgs = sorted(messages.get(cid, []), key=lambda m: (m[0], m[1]))
        by_topic[ch.topic] = [(t, d) for t, _, d in msgs]
        infos[ch.topic] = ChannelInfo(topic=ch.topic, schema_name=schema.name, message_count=len(msgs))

    if stats is None:
        raise ArtefactError(path, "summary has no statistics record")
    counted = {cid: len(m) for cid, m in messages.items()}
    stat_counts = {cid: c for cid, c in stats.channel_message_counts.items() if c}
    total = sum(counted.values())
    if stats.message_count != total or stat_counts != counted:
        raise ArtefactError(
            path,
            f"summary statistics disagree with the data ({stats.message_count} messages in summary, {total} found)",
        )
    if stats.attachment_count != len(attachments) or stats.metadata_count != len(metadata):
        raise ArtefactError(path, "summary statistics disagree with the attachment/metadata count")

    return Artefact(
        path=path,
        stage=prov.stage,
        provenance=prov,
        channels=infos,
        attachments=attachments,
        metadata=metadata,
        _messages=by_topic,
    )


def read_provenance(path: str | Path) -> Provenance | None:
    """Return the provenance of a valid artefact, or ``None``.

    Used by the runner to decide whether a stage can be skipped. The file is
    checked like :func:`read_artefact` (magic, every CRC, structure) but messages
    are not JSON-decoded.

    Returns:
        The :class:`Provenance`, or ``None`` if the file is missing, truncated,
        corrupt, foreign or otherwise invalid (never raises for those).
    """
    path = Path(path)
    try:
        scan = _scan(path)
        prov = _provenance_of(path, scan)
        _check_crcs_present(path, scan)
    except ArtefactError:
        return None
    return prov


__all__ = [
    "PROVENANCE_METADATA",
    "MCAP_MAGIC",
    "Provenance",
    "file_digest",
    "encode_json",
    "ArtefactWriter",
    "ChannelInfo",
    "Artefact",
    "read_artefact",
    "read_provenance",
]
