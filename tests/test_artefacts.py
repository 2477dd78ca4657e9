"""Tests of the MCAP artefact layer (swingopt.pipeline.artefacts) and the Foxglove builders."""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import os
import re
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Chunk, DataEnd, Footer
from mcap.stream_reader import StreamReader
from mcap.writer import Writer

from swingopt.pipeline.artefacts import (
    MCAP_MAGIC,
    PROVENANCE_METADATA,
    ArtefactWriter,
    ChannelInfo,
    Provenance,
    file_digest,
    read_artefact,
    read_provenance,
)
from swingopt.pipeline.errors import ArtefactError
from swingopt.pipeline.foxglove import (
    FRAME_TRANSFORMS_SCHEMA,
    SCENE_UPDATE_SCHEMA,
    add_foxglove_channels,
    box_scene_message,
    frame_transforms_message,
)

TINY_SCHEMA = {"type": "object", "properties": {"q": {"type": "array"}}}


def make_prov(stage: str = "keypose") -> Provenance:
    return Provenance(
        stage=stage,
        fingerprint="f" * 64,
        config_yaml="keypose:\n  solver: lbfgs\n  tol: 1.0e-08\n",
        inputs={"robot.mcap": "a" * 64, "ball.mcap": "b" * 64},
        package_version="0.1.0",
        wall_time_s=0.123456789,
        created_utc="2025-01-31T12:00:00Z",
    )


def write_full(path: Path, stage: str = "keypose", n_tf: int = 4) -> Path:
    """An artefact with foxglove channels, a custom channel, an attachment and metadata."""
    with ArtefactWriter(path, stage) as w:
        add_foxglove_channels(w)
        w.add_channel("/keypose/q", "swingopt.JointAngles", TINY_SCHEMA)
        for i in range(n_tf):
            t = i * 10_000_000
            w.write("/tf", frame_transforms_message(t, [("world", "base", [0.0, 0.0, 1.0 + i], [0, 0, 0, 1])]), t)
        w.write(
            "/robot/scene",
            box_scene_message(0, [("base_box", "base", [0, 0, 0], [0, 0, 0, 1], [0.2, 0.3, 0.4], [0.5, 0.5, 0.5, 1])]),
            0,
        )
        w.write("/keypose/q", {"q": np.arange(3, dtype=np.float64), "n": np.int64(7), "x": np.float32(0.5)}, 5)
        w.attach("angles.npz", b"\x00\x01binary\xff", "application/octet-stream")
        w.attach("empty.txt", b"", "text/plain")
        w.add_metadata("solver", {"status": "optimal", "iterations": "12"})
        w.set_provenance(make_prov(stage))
    return path


def write_tiny(path: Path) -> Path:
    """A small artefact (about 1 kB) for byte-by-byte corruption sweeps."""
    with ArtefactWriter(path, "keypose") as w:
        w.add_channel("/q", "swingopt.Q", {"type": "object"})
        for i in range(3):
            w.write("/q", {"i": i}, i)
        w.attach("a.bin", b"attached", "application/octet-stream")
        w.set_provenance(make_prov())
    return path


@pytest.fixture
def artefact(tmp_path: Path) -> Path:
    return write_full(tmp_path / "keypose.mcap")


def records_with_offsets(data: bytes) -> list[tuple[int, int, int]]:
    """(offset, opcode, body length) of the top-level records after the start magic."""
    out, pos = [], 8
    while pos < len(data) - 8:
        op, length = struct.unpack_from("<BQ", data, pos)
        out.append((pos, op, length))
        pos += 9 + length
    return out


# ----------------------------------------------------------------------------- round trip


def test_round_trip_channels_messages_attachments_provenance(artefact: Path) -> None:
    art = read_artefact(artefact, expected_stage="keypose")
    assert art.path == artefact
    assert art.stage == "keypose"
    assert dataclasses.replace(art.provenance, content_sha256="") == make_prov()
    assert re.fullmatch(r"[0-9a-f]{64}", art.provenance.content_sha256)
    assert art.provenance.inputs == {"robot.mcap": "a" * 64, "ball.mcap": "b" * 64}
    assert art.provenance.wall_time_s == 0.123456789
    assert art.channels == {
        "/tf": ChannelInfo("/tf", "foxglove.FrameTransforms", 4),
        "/robot/scene": ChannelInfo("/robot/scene", "foxglove.SceneUpdate", 1),
        "/keypose/q": ChannelInfo("/keypose/q", "swingopt.JointAngles", 1),
    }
    tf = art.messages("/tf")
    assert [t for t, _ in tf] == [0, 10_000_000, 20_000_000, 30_000_000]
    assert [m["transforms"][0]["translation"]["z"] for _, m in tf] == [1.0, 2.0, 3.0, 4.0]
    assert art.first("/keypose/q") == {"q": [0.0, 1.0, 2.0], "n": 7, "x": 0.5}
    assert art.attachments == {"angles.npz": b"\x00\x01binary\xff", "empty.txt": b""}
    assert art.metadata["solver"] == {"status": "optimal", "iterations": "12"}
    assert set(art.metadata) == {"solver", PROVENANCE_METADATA}


def test_messages_sorted_by_log_time_ties_keep_file_order(tmp_path: Path) -> None:
    p = tmp_path / "a.mcap"
    with ArtefactWriter(p, "keypose") as w:
        w.add_channel("/x", "X", {"type": "object"})
        for t, k in [(30, "c"), (10, "a"), (20, "b1"), (20, "b2")]:
            w.write("/x", {"k": k}, t)
        w.set_provenance(make_prov())
    assert [(t, m["k"]) for t, m in read_artefact(p).messages("/x")] == [(10, "a"), (20, "b1"), (20, "b2"), (30, "c")]


def test_unknown_topic_lists_available_topics(artefact: Path) -> None:
    art = read_artefact(artefact)
    with pytest.raises(ArtefactError, match="available topics: /keypose/q, /robot/scene, /tf") as ei:
        art.messages("/nope")
    assert ei.value.path == artefact


def test_first_of_empty_topic_raises(tmp_path: Path) -> None:
    p = tmp_path / "a.mcap"
    with ArtefactWriter(p, "keypose") as w:
        w.add_channel("/empty", "E", {"type": "object"})
        w.set_provenance(make_prov())
    art = read_artefact(p)
    assert art.channels["/empty"].message_count == 0
    assert art.messages("/empty") == []
    with pytest.raises(ArtefactError, match="no messages"):
        art.first("/empty")


def test_provenance_metadata_values_are_strings_and_round_trip() -> None:
    md = make_prov().to_metadata()
    assert all(isinstance(k, str) and isinstance(v, str) for k, v in md.items())
    assert json.loads(md["inputs"]) == make_prov().inputs
    assert Provenance.from_metadata(md) == make_prov()
    del md["fingerprint"]
    with pytest.raises(ValueError, match="fingerprint"):
        Provenance.from_metadata(md)


# ----------------------------------------------------------------------------- writer errors


def test_write_unregistered_topic_raises_and_leaves_no_file(tmp_path: Path) -> None:
    p = tmp_path / "a.mcap"
    with pytest.raises(ValueError, match="not registered"), ArtefactWriter(p, "keypose") as w:
        w.add_channel("/x", "X", {"type": "object"})
        w.write("/y", {}, 0)
    assert list(tmp_path.iterdir()) == []


def test_exception_inside_with_leaves_no_final_and_no_temp_file(tmp_path: Path) -> None:
    p = tmp_path / "a.mcap"
    with pytest.raises(RuntimeError, match="boom"), ArtefactWriter(p, "keypose") as w:
        w.add_channel("/x", "X", {"type": "object"})
        w.write("/x", {"a": 1}, 0)
        w.set_provenance(make_prov())
        assert len(list(tmp_path.iterdir())) == 1  # the temporary file exists meanwhile
        raise RuntimeError("boom")
    assert not p.exists()
    assert list(tmp_path.iterdir()) == []


def test_failed_rewrite_keeps_previous_file(artefact: Path) -> None:
    before = artefact.read_bytes()
    with pytest.raises(KeyError), ArtefactWriter(artefact, "keypose") as w:
        w.set_provenance(make_prov())
        raise KeyError("x")
    assert artefact.read_bytes() == before
    assert [p.name for p in artefact.parent.iterdir()] == [artefact.name]


def test_close_without_provenance_raises_and_writes_nothing(tmp_path: Path) -> None:
    p = tmp_path / "a.mcap"
    with pytest.raises(ValueError, match="set_provenance"), ArtefactWriter(p, "keypose") as w:
        w.add_channel("/x", "X", {"type": "object"})
    assert list(tmp_path.iterdir()) == []


def test_writer_rejects_bad_usage(tmp_path: Path) -> None:
    with pytest.raises(ValueError), ArtefactWriter(tmp_path / "a.mcap", "keypose") as w:
        w.set_provenance(make_prov("trajectory"))
    with pytest.raises(ValueError, match="reserved"), ArtefactWriter(tmp_path / "b.mcap", "keypose") as w:
        w.add_metadata(PROVENANCE_METADATA, {"stage": "x"})
    with pytest.raises(ValueError, match="already registered"), ArtefactWriter(tmp_path / "c.mcap", "keypose") as w:
        w.add_channel("/x", "X", {})
        w.add_channel("/x", "X", {})
    with pytest.raises(ValueError, match="JSON"), ArtefactWriter(tmp_path / "d.mcap", "keypose") as w:
        w.add_channel("/x", "X", {})
        w.write("/x", {"v": float("nan")}, 0)
    with pytest.raises(RuntimeError, match="with"):
        ArtefactWriter(tmp_path / "e.mcap", "keypose").add_channel("/x", "X", {})
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------------------- CRCs


def test_every_crc_is_written(artefact: Path) -> None:
    data = artefact.read_bytes()
    recs = list(StreamReader(io.BytesIO(data), emit_chunks=True, validate_crcs=True).records)
    chunks = [r for r in recs if isinstance(r, Chunk)]
    assert chunks and all(c.uncompressed_crc != 0 for c in chunks)
    assert all(c.compression == "zstd" for c in chunks)
    (data_end,) = [r for r in recs if isinstance(r, DataEnd)]
    assert data_end.data_section_crc != 0
    (footer,) = [r for r in recs if isinstance(r, Footer)]
    assert footer.summary_crc != 0
    for off, op, length in records_with_offsets(data):
        if op == 0x09:  # attachment: crc in the last 4 body bytes
            assert struct.unpack_from("<I", data, off + 9 + length - 4)[0] != 0


def test_flipped_byte_inside_chunk_data_reports_crc(artefact: Path) -> None:
    data = bytearray(artefact.read_bytes())
    chunks = [(off, length) for off, op, length in records_with_offsets(bytes(data)) if op == 0x06]
    assert chunks
    off, length = chunks[0]
    data[off + 9 + length - 20] ^= 0x40  # inside the (compressed) records of the chunk
    artefact.write_bytes(bytes(data))
    with pytest.raises(ArtefactError, match="CRC") as ei:
        read_artefact(artefact)
    assert str(artefact) in str(ei.value)
    assert read_provenance(artefact) is None


def test_chunk_crc_is_checked_on_its_own(tmp_path: Path, artefact: Path) -> None:
    """Alter a chunk's stored CRC only: the chunk check (not just the data-section CRC) must fire."""
    data = bytearray(artefact.read_bytes())
    (off, _), *_ = [(o, n) for o, op, n in records_with_offsets(bytes(data)) if op == 0x06]
    crc_at = off + 9 + 24
    data[crc_at] ^= 0x01
    # re-seal the data-section CRC so that only the chunk CRC is wrong
    de_off = [o for o, op, _ in records_with_offsets(bytes(data)) if op == 0x0F][0]
    struct.pack_into("<I", data, de_off + 9, zlib.crc32(bytes(data[:de_off])))
    artefact.write_bytes(bytes(data))
    with pytest.raises(ArtefactError, match="CRC mismatch in chunk"):
        read_artefact(artefact)


def test_every_single_byte_flip_is_detected(tmp_path: Path) -> None:
    good = write_tiny(tmp_path / "tiny.mcap").read_bytes()
    bad = tmp_path / "bad.mcap"
    undetected = []
    for i in range(len(good)):
        b = bytearray(good)
        b[i] ^= 0x10
        bad.write_bytes(bytes(b))
        try:
            read_artefact(bad)
        except ArtefactError as e:
            assert e.path == bad
        else:
            undetected.append(i)
    assert undetected == []


# ----------------------------------------------------------------------------- truncation, foreign, garbage


@pytest.mark.parametrize("cut", ["half", "len-1", "len-8", "len-9", "header", "4", "magic"])
def test_truncated_file_raises_naming_the_file(artefact: Path, cut: str) -> None:
    data = artefact.read_bytes()
    header_len = 8 + 9 + struct.unpack_from("<Q", data, 9)[0]
    n = {
        "half": len(data) // 2,
        "len-1": len(data) - 1,
        "len-8": len(data) - 8,
        "len-9": len(data) - 9,
        "header": header_len,
        "4": 4,
        "magic": 8,
    }[cut]
    artefact.write_bytes(data[:n])
    with pytest.raises(ArtefactError, match="truncated") as ei:
        read_artefact(artefact, expected_stage="keypose")
    assert str(artefact) in str(ei.value)
    assert ei.value.path == artefact
    assert read_provenance(artefact) is None


def _plain_mcap(path: Path, metadata: dict[str, str] | None = None) -> None:
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("X", "jsonschema", b"{}")
        cid = w.register_channel("/x", "json", sid)
        w.add_message(cid, log_time=0, data=b"{}", publish_time=0)
        if metadata is not None:
            w.add_metadata(PROVENANCE_METADATA, metadata)
        w.finish()


def test_foreign_mcap_without_provenance(tmp_path: Path) -> None:
    p = tmp_path / "foreign.mcap"
    _plain_mcap(p)
    with pytest.raises(ArtefactError, match="foreign") as ei:
        read_artefact(p)
    assert str(p) in str(ei.value)
    assert read_provenance(p) is None


def test_malformed_provenance_record(tmp_path: Path) -> None:
    p = tmp_path / "odd.mcap"
    _plain_mcap(p, metadata={"format": "2", "stage": "keypose"})
    with pytest.raises(ArtefactError, match="malformed provenance.*fingerprint"):
        read_artefact(p)
    _plain_mcap(p, metadata={**make_prov().to_metadata(), "format": "1"})
    with pytest.raises(ArtefactError, match="provenance format '1'.*rerun"):
        read_artefact(p)


def test_file_without_data_crc_is_rejected(tmp_path: Path) -> None:
    p = tmp_path / "nocrc.mcap"
    _plain_mcap(p, metadata=make_prov().to_metadata())  # plain Writer: no data-section CRC
    with pytest.raises(ArtefactError, match="CRC missing in data section"):
        read_artefact(p)
    assert read_provenance(p) is None


@pytest.mark.parametrize(
    "content",
    [os.urandom(4096), b"keypose:\n  solver: lbfgs\n" * 20, b"", MCAP_MAGIC[:5] + b"xyz" + os.urandom(64)],
    ids=["random", "text", "empty", "near-magic"],
)
def test_non_mcap_file(tmp_path: Path, content: bytes) -> None:
    p = tmp_path / "x.mcap"
    p.write_bytes(content)
    with pytest.raises(ArtefactError, match="not an MCAP file") as ei:
        read_artefact(p)
    assert str(p) in str(ei.value)
    assert read_provenance(p) is None


def test_garbage_with_both_magics(tmp_path: Path) -> None:
    p = tmp_path / "x.mcap"
    p.write_bytes(MCAP_MAGIC + os.urandom(200) + MCAP_MAGIC)
    with pytest.raises(ArtefactError, match="corrupt"):
        read_artefact(p)


def test_missing_file(tmp_path: Path) -> None:
    p = tmp_path / "nothere.mcap"
    with pytest.raises(ArtefactError, match="not found") as ei:
        read_artefact(p)
    assert ei.value.path == p
    assert read_provenance(p) is None
    with pytest.raises(ArtefactError):
        read_artefact(tmp_path)  # a directory


def test_wrong_expected_stage_names_both(artefact: Path) -> None:
    with pytest.raises(ArtefactError, match="written by stage 'keypose', expected 'trajectory'") as ei:
        read_artefact(artefact, expected_stage="trajectory")
    assert str(artefact) in str(ei.value)


def test_read_provenance_of_valid_file(artefact: Path) -> None:
    prov = read_provenance(artefact)
    assert prov is not None and dataclasses.replace(prov, content_sha256="") == make_prov()


def test_content_digest_ignores_provenance_and_follows_the_content(tmp_path: Path) -> None:
    """Two files with the same content and other provenance (times, fingerprint) share content_sha256; another
    message changes it."""
    def write(path: Path, value: float, created: str) -> str:
        with ArtefactWriter(path, "keypose") as w:
            w.add_channel("/x", "swingopt.X", {"type": "object"})
            w.write("/x", {"v": value}, 0)
            w.attach("a.bin", b"abc", "application/octet-stream")
            w.set_provenance(dataclasses.replace(make_prov(), created_utc=created, wall_time_s=value))
        prov = read_provenance(path)
        assert prov is not None
        return prov.content_sha256

    a = write(tmp_path / "a.mcap", 1.0, "2025-01-01T00:00:00Z")
    b = write(tmp_path / "b.mcap", 1.0, "2026-06-06T06:06:06Z")
    c = write(tmp_path / "c.mcap", 2.0, "2025-01-01T00:00:00Z")
    assert a == b != c and file_digest(tmp_path / "a.mcap") != file_digest(tmp_path / "b.mcap")


def test_file_digest_matches_hashlib(artefact: Path) -> None:
    assert file_digest(artefact) == hashlib.sha256(artefact.read_bytes()).hexdigest()
    with pytest.raises(ArtefactError):
        file_digest(artefact.parent / "missing.mcap")


# ----------------------------------------------------------------------------- mcap library interop


def test_mcap_library_reads_file_with_crc_validation(artefact: Path) -> None:
    with open(artefact, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None
        topics = {c.topic: c for c in summary.channels.values()}
        assert set(topics) == {"/tf", "/robot/scene", "/keypose/q"}
        for ch in topics.values():
            assert ch.message_encoding == "json"
            assert summary.schemas[ch.schema_id].encoding == "jsonschema"
        assert summary.schemas[topics["/tf"].schema_id].name == "foxglove.FrameTransforms"
        assert summary.schemas[topics["/robot/scene"].schema_id].name == "foxglove.SceneUpdate"
        assert json.loads(summary.schemas[topics["/tf"].schema_id].data) == FRAME_TRANSFORMS_SCHEMA
        msgs = list(reader.iter_messages())
        assert len(msgs) == 6
        assert summary.statistics.message_count == 6
    with open(artefact, "rb") as f:  # the non-seeking reader also checks the data-section CRC
        assert len(list(NonSeekingReader(f, validate_crcs=True).iter_messages())) == 6
        assert [m.name for m in make_reader(io.BytesIO(artefact.read_bytes())).iter_metadata()] == [
            "solver",
            PROVENANCE_METADATA,
        ]


# ----------------------------------------------------------------------------- foxglove schemas


def check(value: object, schema: dict, where: str = "$") -> list[str]:
    """Tiny JSON-Schema subset checker: type, required, properties, items, enum, minimum, maximum."""
    errs: list[str] = []
    types = {
        "object": lambda v: isinstance(v, dict),
        "array": lambda v: isinstance(v, list),
        "string": lambda v: isinstance(v, str),
        "boolean": lambda v: isinstance(v, bool),
        "integer": lambda v: isinstance(v, int) and not isinstance(v, bool),
        "number": lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
    }
    t = schema.get("type")
    if t is not None and not types[t](value):
        return [f"{where}: expected {t}, got {type(value).__name__}"]
    if "enum" in schema and value not in schema["enum"]:
        errs.append(f"{where}: {value!r} not in {schema['enum']}")
    if "minimum" in schema and value < schema["minimum"]:
        errs.append(f"{where}: {value} < {schema['minimum']}")
    if "maximum" in schema and value > schema["maximum"]:
        errs.append(f"{where}: {value} > {schema['maximum']}")
    if isinstance(value, dict):
        for key in schema.get("required", []):
            if key not in value:
                errs.append(f"{where}: missing {key!r}")
        for key, sub in schema.get("properties", {}).items():
            if key in value:
                errs += check(value[key], sub, f"{where}.{key}")
        extra = set(value) - set(schema.get("properties", {}))
        if schema.get("properties") and extra:
            errs.append(f"{where}: unknown keys {sorted(extra)}")
    if isinstance(value, list) and "items" in schema:
        for i, item in enumerate(value):
            errs += check(item, schema["items"], f"{where}[{i}]")
    return errs


def test_frame_transforms_message_matches_schema() -> None:
    msg = frame_transforms_message(
        1_500_000_007,
        [("world", "base", (1, 2, 3), (0, 0, 0, 1)), ("base", "arm", np.array([0.1, 0, 0]), [0, 0, 0.7071, 0.7071])],
    )
    assert check(msg, FRAME_TRANSFORMS_SCHEMA) == []
    tf = msg["transforms"][0]
    assert tf["timestamp"] == {"sec": 1, "nsec": 500_000_007}
    assert (tf["parent_frame_id"], tf["child_frame_id"]) == ("world", "base")
    assert tf["translation"] == {"x": 1.0, "y": 2.0, "z": 3.0}
    assert tf["rotation"] == {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
    json.dumps(msg)  # plain JSON types only
    broken = json.loads(json.dumps(msg))
    del broken["transforms"][1]["rotation"]["w"]
    broken["transforms"][0]["timestamp"]["nsec"] = 2_000_000_000
    assert len(check(broken, FRAME_TRANSFORMS_SCHEMA)) == 2  # the checker can fail


def test_box_scene_message_matches_schema_and_groups_by_frame() -> None:
    msg = box_scene_message(
        2_000_000_000,
        [
            ("torso", "BODY", (0, 0, 0.1), (0, 0, 0, 1), (0.3, 0.2, 0.4), (0.8, 0.8, 0.8, 1)),
            ("rarm", "RARM_LINK3", (0, 0, -0.1), (0, 0, 0, 1), (0.05, 0.05, 0.2), (0.2, 0.2, 0.9, 1)),
            ("torso", "BODY", (0, 0, 0.3), (0, 0, 0, 1), (0.1, 0.1, 0.1), (1, 0, 0, 1)),
        ],
    )
    assert check(msg, SCENE_UPDATE_SCHEMA) == []
    assert msg["deletions"] == []
    ents = msg["entities"]
    got = [(e["id"], e["frame_id"], len(e["cubes"])) for e in ents]
    assert got == [("torso", "BODY", 2), ("rarm", "RARM_LINK3", 1)]
    e = ents[0]
    assert e["frame_locked"] is True and e["lifetime"] == {"sec": 0, "nsec": 0}
    assert e["timestamp"] == {"sec": 2, "nsec": 0}
    for k in ("arrows", "spheres", "cylinders", "lines", "triangles", "texts", "models", "metadata"):
        assert e[k] == []
    cube = e["cubes"][1]
    assert cube == {
        "pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.3}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
        "size": {"x": 0.1, "y": 0.1, "z": 0.1},
        "color": {"r": 1.0, "g": 0.0, "b": 0.0, "a": 1.0},
    }
    entity_props = SCENE_UPDATE_SCHEMA["properties"]["entities"]["items"]["properties"]
    assert set(entity_props) == {
        "timestamp", "frame_id", "id", "lifetime", "frame_locked", "metadata",
        "arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models",
    }  # fmt: skip


UNIT_BOX = ((0, 0, 0), (0, 0, 0, 1), (1, 1, 1), (1, 1, 1, 1))


@pytest.mark.parametrize(
    "boxes",
    [
        [("a", "F", (0, 0), (0, 0, 0, 1), (1, 1, 1), (1, 1, 1, 1))],  # 2-component centre
        [("a", "F", (0, 0, 0), (0, 0, 0, 0), (1, 1, 1), (1, 1, 1, 1))],  # zero quaternion
        [("a", "F", (0, 0, 0), (0, 0, 0, 1), (1, -1, 1), (1, 1, 1, 1))],  # negative size
        [("a", "F", (0, 0, 0), (0, 0, 0, 1), (1, 1, 1), (2, 1, 1, 1))],  # colour > 1
        [("a", "F", *UNIT_BOX), ("b", "F", *UNIT_BOX)],  # two entity ids for one frame
        [("a", "F", *UNIT_BOX), ("a", "G", *UNIT_BOX)],  # one entity id for two frames
    ],
)
def test_box_scene_message_rejects_bad_input(boxes: list) -> None:
    with pytest.raises(ValueError):
        box_scene_message(0, boxes)


def test_frame_transforms_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="finite"):
        frame_transforms_message(0, [("a", "b", (0, float("nan"), 0), (0, 0, 0, 1))])
    with pytest.raises(ValueError, match="4 components"):
        frame_transforms_message(0, [("a", "b", (0, 0, 0), (0, 0, 1))])
    with pytest.raises(ValueError):
        frame_transforms_message(-1, [])
