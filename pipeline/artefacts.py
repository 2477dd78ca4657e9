"""MCAP artefacts: the files that carry data from one stage to the next.

Every stage writes exactly one MCAP file with :class:`ArtefactWriter` and every
consumer opens it with :func:`read_artefact`. A swingopt artefact is a plain
MCAP file (zstd-compressed chunks) with:

* JSON channels (schema encoding ``jsonschema``, message encoding ``json``), so
  Foxglove can display them; a stage's own channels carry typed messages
  (:mod:`swingopt.pipeline.messages`: one dataclass per channel, the JSON Schema
  generated from it) that :meth:`Artefact.read` decodes back into the dataclass;
* attachments (raw bytes with a media type), e.g. a URDF or a ``.npz`` array file;
* metadata records (``name -> {str: str}``), one of which, named
  :data:`~swingopt.pipeline.provenance.PROVENANCE_METADATA`, records which stage
  wrote the file, from what, and the digest of its content.

The writer enables every CRC MCAP has (chunk, data section, summary, attachment)
and writes via :func:`swingopt.pipeline.atomic.atomic_open`, so a crashed stage
never leaves a file under the final name. The reader checks the start and end
magic, all CRCs, the record structure and the summary statistics
(:mod:`swingopt.pipeline.mcap_check`), and reports every problem as
:class:`~swingopt.pipeline.errors.ArtefactError` naming the file.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import IO, Any, TypeVar

import numpy as np
from mcap.records import Attachment, Channel, Message, Metadata, Schema, Statistics
from mcap.writer import CompressionType, Writer

from swingopt.pipeline import __version__, messages
from swingopt.pipeline.atomic import atomic_open
from swingopt.pipeline.errors import ArtefactError
from swingopt.pipeline.mcap_check import MCAP_MAGIC, Scan, scan
from swingopt.pipeline.provenance import PROVENANCE_FORMAT, PROVENANCE_METADATA, Provenance, file_digest

T = TypeVar("T")

SCHEMA_ENCODING = "jsonschema"
MESSAGE_ENCODING = "json"


def _package_version() -> str:
    return str(__version__)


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
        self._types: dict[str, type] = {}
        self._content = hashlib.sha256()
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
        prov = dataclasses.replace(self._provenance, content_sha256=self._content.hexdigest())
        w.add_metadata(PROVENANCE_METADATA, prov.to_metadata())
        w.finish()

    def _hash(self, *parts: bytes | str) -> None:
        for part in parts:
            b = part.encode() if isinstance(part, str) else part
            self._content.update(len(b).to_bytes(8, "little"))
            self._content.update(b)

    def _live(self) -> Writer:
        if self._writer is None or self._stack is None:
            raise RuntimeError("ArtefactWriter must be used inside a 'with' block")
        return self._writer

    # content ------------------------------------------------------------
    def add_channel(self, topic: str, schema_name: str | type, json_schema: dict | None = None) -> None:
        """Register a JSON channel.

        Args:
            topic: channel topic, e.g. ``"/tf"``; must be unique in the file.
            schema_name: a :func:`~swingopt.pipeline.messages.message` dataclass (its schema is
                generated and :meth:`write` then takes instances of it), or a schema name such as
                ``"foxglove.FrameTransforms"`` (Foxglove recognises its own schemas by this exact name).
            json_schema: the JSON Schema of the messages (only with a schema name).

        Raises:
            ValueError: the topic is already registered or a name is empty.
        """
        w = self._live()
        if isinstance(schema_name, type):
            self._types[topic] = schema_name
            json_schema = messages.json_schema(schema_name)
            name = messages.schema_name(schema_name)
        else:
            name = schema_name
        if json_schema is None:
            raise ValueError(f"add_channel: {topic!r} needs a JSON schema or a message class")
        if not topic or not name:
            raise ValueError("add_channel: topic and schema_name must be non-empty")
        if topic in self._channels:
            raise ValueError(f"add_channel: topic {topic!r} is already registered")
        schema_data = json.dumps(json_schema).encode()
        schema_id = w.register_schema(name=name, encoding=SCHEMA_ENCODING, data=schema_data)
        self._hash("channel", topic, name, schema_data)
        self._channels[topic] = w.register_channel(
            topic=topic, message_encoding=MESSAGE_ENCODING, schema_id=schema_id
        )
        self._sequence[topic] = 0

    def write(self, topic: str, message: Any, log_time_ns: int) -> None:
        """Write one JSON message.

        Args:
            topic: a topic registered with :meth:`add_channel`.
            message: an instance of the topic's message class, or (for a channel registered by
                schema name) a JSON-serialisable dict; numpy arrays become (nested) lists and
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
        cls = self._types.get(topic)
        if cls is not None and not isinstance(message, cls):
            raise ValueError(f"write: {topic!r} takes {cls.__name__} messages, got {type(message).__name__}")
        try:
            data = encode_json(messages.to_json(message))
        except ValueError as e:
            raise ValueError(f"write: message on {topic!r} cannot be JSON-encoded: {e}") from None
        seq = self._sequence[topic]
        self._sequence[topic] = seq + 1
        w.add_message(channel_id=self._channels[topic], log_time=t, data=data, publish_time=t, sequence=seq)
        self._hash("message", topic, str(t), data)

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
        self._hash("attachment", name, media_type, bytes(data))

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
        self._hash("metadata", name, json.dumps(dict(values), sort_keys=True))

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

    def read(self, topic: str, cls: type[T]) -> list[tuple[int, T]]:
        """``(log_time_ns, message)`` pairs of ``topic`` decoded into the message dataclass ``cls``.

        Raises:
            ArtefactError: unknown topic, a channel of another schema, or a message that does not
                match ``cls`` (naming the field).
        """
        name = messages.schema_name(cls)
        if topic in self.channels and self.channels[topic].schema_name != name:
            raise ArtefactError(self.path, f"topic {topic!r} has schema {self.channels[topic].schema_name!r}, expected {name!r}")
        out = []
        for t, data in self.messages(topic):
            try:
                out.append((t, messages.from_json(cls, data, f"{topic} @ {t} ns")))
            except messages.MessageDecodeError as e:
                raise ArtefactError(self.path, f"message does not match its schema: {e}") from None
        return out

    def read_first(self, topic: str, cls: type[T]) -> T:
        """The first message of ``topic`` decoded into ``cls`` (see :meth:`read`).

        Raises:
            ArtefactError: as :meth:`read`, or the topic has no messages.
        """
        msgs = self.read(topic, cls)
        if not msgs:
            raise ArtefactError(self.path, f"topic {topic!r} has no messages")
        return msgs[0][1]

    def attachment(self, name: str) -> bytes:
        """The bytes of attachment ``name``.

        Raises:
            ArtefactError: no such attachment (the message lists those there are).
        """
        if name not in self.attachments:
            raise ArtefactError(self.path, f"no attachment {name!r}; attachments: {', '.join(sorted(self.attachments)) or 'none'}")
        return self.attachments[name]

    def first(self, topic: str) -> dict:
        """Return the first (earliest) message of ``topic``.

        Raises:
            ArtefactError: unknown topic or a topic without messages.
        """
        msgs = self.messages(topic)
        if not msgs:
            raise ArtefactError(self.path, f"topic {topic!r} has no messages")
        return msgs[0][1]


def _provenance_of(path: Path, scan: Scan) -> Provenance:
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


def _check_crcs_present(path: Path, scan: Scan) -> None:
    if scan.missing_crcs:
        raise ArtefactError(
            path, f"CRC missing in {', '.join(scan.missing_crcs)} (swingopt writes every CRC; file was altered)"
        )
    if not scan.has_summary:
        raise ArtefactError(path, "summary section missing")


_Collected = tuple[dict[str, ChannelInfo], dict[str, list[tuple[int, dict]]], dict[str, bytes], dict[str, dict[str, str]],
                   Statistics | None]


def _collect(path: Path, records: list[Any]) -> _Collected:
    """Decode the records: channels (checked to be JSON channels), messages by topic, attachments, metadata, statistics."""
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    attachments: dict[str, bytes] = {}
    metadata: dict[str, dict[str, str]] = {}
    msgs: dict[int, list[tuple[int, int, dict]]] = {}
    stats: Statistics | None = None
    for i, rec in enumerate(records):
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
                raise ArtefactError(path, f"corrupt: message on {topic!r} at {rec.log_time} ns is not JSON ({e})") from None
            msgs.setdefault(rec.channel_id, []).append((rec.log_time, i, decoded))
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
        ordered = sorted(msgs.get(cid, []), key=lambda m: (m[0], m[1]))
        by_topic[ch.topic] = [(t, d) for t, _, d in ordered]
        infos[ch.topic] = ChannelInfo(topic=ch.topic, schema_name=schema.name, message_count=len(ordered))
    _check_statistics(path, stats, {cid: len(m) for cid, m in msgs.items()}, len(attachments), len(metadata))
    return infos, by_topic, attachments, metadata, stats


def _check_statistics(path: Path, stats: Statistics | None, counted: dict[int, int], n_attachments: int, n_metadata: int) -> None:
    if stats is None:
        raise ArtefactError(path, "summary has no statistics record")
    stat_counts = {cid: c for cid, c in stats.channel_message_counts.items() if c}
    total = sum(counted.values())
    if stats.message_count != total or stat_counts != counted:
        raise ArtefactError(
            path,
            f"summary statistics disagree with the data ({stats.message_count} messages in summary, {total} found)",
        )
    if stats.attachment_count != n_attachments or stats.metadata_count != n_metadata:
        raise ArtefactError(path, "summary statistics disagree with the attachment/metadata count")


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
    found = scan(path)
    prov = _provenance_of(path, found)
    _check_stage(path, prov, expected_stage)
    _check_crcs_present(path, found)
    infos, by_topic, attachments, metadata, _ = _collect(path, found.records)
    return Artefact(path=path, stage=prov.stage, provenance=prov, channels=infos, attachments=attachments,
                    metadata=metadata, _messages=by_topic)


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
        found = scan(path)
        prov = _provenance_of(path, found)
        _check_crcs_present(path, found)
    except ArtefactError:
        return None
    return prov


__all__ = [
    "PROVENANCE_METADATA",
    "PROVENANCE_FORMAT",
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
