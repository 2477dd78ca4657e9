"""Structural checks of an MCAP file before anything trusts it: magic, footer, record layout, every CRC.

The mcap library's readers do not validate CRCs by default and raise different
exceptions for a truncated file (``RecordLengthLimitExceeded``, ``EndOfFile``, a raw
``struct.error``); :func:`scan` checks everything itself and reports each problem as one
:class:`~swingopt.pipeline.errors.ArtefactError` naming the file.
"""

from __future__ import annotations

import io
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.records import DataEnd
from mcap.stream_reader import CRCValidationError, StreamReader

from swingopt.pipeline.errors import ArtefactError

MCAP_MAGIC = b"\x89MCAP0\r\n"
"""The 8 bytes an MCAP file starts and ends with."""

_OP_FOOTER = 0x02
_OP_CHUNK = 0x06
_OP_ATTACHMENT = 0x09
_OP_DATA_END = 0x0F
_FOOTER_RECORD_LEN = 1 + 8 + 8 + 8 + 4  # opcode, length, summary_start, summary_offset_start, crc


@dataclass
class Scan:
    """Records of a structurally valid MCAP file whose CRCs all matched."""

    records: list[Any]
    missing_crcs: list[str]
    has_summary: bool


def _record_kind(record: Any) -> str:
    if isinstance(record, DataEnd):
        return "data section"
    name = type(record).__name__
    return "chunk" if name == "Chunk" else name.lower()


def _read(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise ArtefactError(path, "file not found") from None
    except IsADirectoryError:
        raise ArtefactError(path, "is a directory, not an MCAP file") from None
    except OSError as e:
        raise ArtefactError(path, f"cannot read file ({e.strerror or e})") from None


def _footer(path: Path, data: bytes, missing: list[str]) -> tuple[int, int]:
    """Check both magics and the footer (and the summary CRC); return (footer offset, summary start)."""
    n = len(data)
    if n < len(MCAP_MAGIC):
        if n > 0 and MCAP_MAGIC.startswith(data):
            raise ArtefactError(path, f"truncated: only {n} bytes, start magic incomplete")
        raise ArtefactError(path, f"not an MCAP file ({'empty' if n == 0 else 'bad start magic'})")
    if data[:8] != MCAP_MAGIC:
        raise ArtefactError(path, "not an MCAP file (bad start magic)")
    if n < 8 + _FOOTER_RECORD_LEN + 8 or data[-8:] != MCAP_MAGIC:
        raise ArtefactError(path, f"truncated: end magic missing ({n} bytes)")
    foot = n - 8 - _FOOTER_RECORD_LEN
    opcode, length, summary_start, _summary_offset_start, summary_crc = struct.unpack_from("<BQQQI", data, foot)
    if opcode != _OP_FOOTER or length != _FOOTER_RECORD_LEN - 9:
        raise ArtefactError(path, "corrupt: no footer record before the end magic")
    if summary_start > foot:
        raise ArtefactError(path, f"corrupt: footer points to summary at {summary_start} past the footer")
    if summary_crc == 0:
        missing.append("summary")
    else:
        crc_from = summary_start if summary_start else foot
        if zlib.crc32(data[crc_from : n - 8 - 4]) != summary_crc:
            raise ArtefactError(path, "CRC mismatch in summary section")
    return foot, summary_start


def _data_section(path: Path, data: bytes, foot: int, missing: list[str]) -> bool:
    """Walk the data section record by record (no decoding) up to DataEnd; check the attachment CRCs.

    Returns:
        Whether the data-section CRC matches (checked before anything gets decompressed).
    """
    pos, rlen = 8, 0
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
    if data_crc == 0:
        missing.append("data section")
        return True
    return zlib.crc32(data[:data_end_at]) == data_crc


def scan(path: Path) -> Scan:
    """Read ``path`` and check magic, structure and every CRC; return its records.

    Raises:
        ArtefactError: for every problem.
    """
    data = _read(path)
    missing: list[str] = []
    foot, summary_start = _footer(path, data, missing)
    data_crc_ok = _data_section(path, data, foot, missing)
    try:  # decode everything with the library, chunk CRCs validated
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
    return Scan(records=records, missing_crcs=missing, has_summary=summary_start != 0)
