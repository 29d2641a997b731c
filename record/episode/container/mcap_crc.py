"""Check every CRC of an MCAP file of any size, streaming (for ROS 2 bags before they are imported).

:func:`~.mcap_scan.scan` checks the CRCs of an episode it holds in memory; a bag can be many
gigabytes, so this walks its records from a stream, one at a time: each chunk is decompressed and
its CRC compared, each attachment's CRC compared, the data section's CRC (in the DataEnd record)
computed as the bytes go by, and the summary section's CRC (in the footer) over the bytes from the
summary's start to the footer's CRC field. A CRC field of 0 means "not computed" in MCAP; such
records are counted, not failed — bags come from writers Groundhog does not control.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field
from typing import BinaryIO

import zstandard
from mcap.opcode import Opcode

from .mcap_scan import MAGIC, MAX_CHUNK_BYTES, MAX_EXPANSION, MIN_DECOMPRESSED_BUDGET

__all__ = ["CrcReport", "check_crcs"]

_RECORD = struct.Struct("<BQ")
_CHUNK_HEAD = struct.Struct("<QQQI")
_FOOTER = struct.Struct("<QQI")
#: The largest record read into memory (a chunk is typically well under 100 MB).
MAX_RECORD = 1 << 32


@dataclass
class CrcReport:
    """The outcome: ``error`` names the first record whose CRC (or framing) is wrong, or is None.

    ``checked`` counts the CRCs compared, ``unchecked`` the records whose CRC field was 0.
    """

    error: str | None = None
    checked: int = 0
    unchecked: list[str] = field(default_factory=list)


def _decompress(compression: str, payload: bytes, size: int) -> bytes:
    """The chunk's records, never more than ``size`` bytes (which the caller bounded)."""
    if compression == "":
        return payload
    if compression == "zstd":
        declared = zstandard.frame_content_size(payload)
        if declared > size:  # the frame's own size beats max_output_size: refuse before allocating
            raise ValueError(f"a zstd frame of {declared:,} bytes in a chunk that declares {size:,}")
        return zstandard.ZstdDecompressor().decompress(payload, max_output_size=size)
    if compression == "lz4":
        import lz4.frame  # type: ignore[import-untyped]

        with lz4.frame.LZ4FrameDecompressor() as decompressor:
            out: bytes = decompressor.decompress(payload, max_length=size + 1)
            return out
    raise ValueError(f"unsupported chunk compression {compression!r}")


def _check_chunk(report: CrcReport, body: bytes, where: str, budget: int) -> int:
    """Decompress one chunk (within ``budget`` bytes, returned less what it used) and compare its CRC."""
    _s, _e, size, crc = _CHUNK_HEAD.unpack_from(body, 0)
    (clen,) = struct.unpack_from("<I", body, 28)
    compression = body[32 : 32 + clen].decode()
    (dlen,) = struct.unpack_from("<Q", body, 32 + clen)
    payload = body[40 + clen : 40 + clen + dlen]
    if size > MAX_CHUNK_BYTES:
        raise _Cut(f"the chunk at {where} declares {size:,} bytes uncompressed, beyond the reader's limit")
    if size > budget:
        raise _Cut(
            f"the chunk at {where} would decompress the file past {MAX_EXPANSION}x its size "
            "(a decompression bomb, not a recording)"
        )
    raw = _decompress(compression, payload, size)
    if len(raw) != size:
        raise _Cut(f"the chunk at {where} decompresses to {len(raw)} bytes, expected {size}")
    if crc:
        report.checked += 1
        if zlib.crc32(raw) != crc:
            raise _Cut(f"CRC mismatch in the chunk at {where}: its messages are not what was written")
    else:
        report.unchecked.append(f"the chunk at {where}")
    return budget - size


class _Cut(Exception):
    """The stream ends, or a record claims too much, where a record was expected."""


def _record(stream: BinaryIO, pos: int, *, short_header: str, short_body: str, where: str) -> tuple[bytes, int, bytes]:
    """The next record: its 9-byte header, opcode and body (raises :class:`_Cut` with the message)."""
    header = stream.read(_RECORD.size)
    if len(header) < _RECORD.size:
        raise _Cut(short_header)
    opcode, length = _RECORD.unpack(header)
    if length > MAX_RECORD:
        raise _Cut(f"the {where} at byte {pos} claims {length} bytes")
    body = stream.read(length)
    if len(body) < length:
        raise _Cut(short_body.format(opcode=opcode))
    return header, opcode, body


def check_crcs(stream: BinaryIO, file_size: int | None = None) -> CrcReport:
    """Walk every record of the MCAP file in ``stream`` and compare every CRC it carries; with the
    file's size, its chunks may decompress to at most :data:`~.mcap_scan.MAX_EXPANSION` times
    it (a decompression bomb is refused before it is decompressed)."""
    report = CrcReport()
    budget = max(MIN_DECOMPRESSED_BUDGET, MAX_EXPANSION * file_size) if file_size is not None else 1 << 62
    head = stream.read(len(MAGIC))
    if head != MAGIC:
        report.error = "not an MCAP file (bad magic)"
        return report
    data_crc = zlib.crc32(head)
    pos = len(MAGIC)
    summary_crc = 0
    summary_start: int | None = None
    try:
        while True:
            header, opcode, body = _record(
                stream,
                pos,
                where="record",
                short_header=f"the file ends inside a record header at byte {pos}",
                short_body=f"the file ends inside a record (opcode {{opcode:#04x}}) at byte {pos}",
            )
            length = len(body)
            where = f"byte {pos}"
            if opcode == Opcode.DATA_END:
                (recorded,) = struct.unpack_from("<I", body, 0)
                if recorded:
                    report.checked += 1
                    if recorded != data_crc:
                        report.error = "CRC mismatch of the data section (DataEnd record)"
                        return report
                else:
                    report.unchecked.append("the data section")
                summary_start = pos + _RECORD.size + length
                summary_crc = zlib.crc32(b"")
                pos = summary_start
                break
            data_crc = zlib.crc32(body, zlib.crc32(header, data_crc))
            if opcode == Opcode.CHUNK:
                budget = _check_chunk(report, body, where, budget)
            elif opcode == Opcode.ATTACHMENT:
                (crc,) = struct.unpack_from("<I", body, len(body) - 4)
                if crc:
                    report.checked += 1
                    if zlib.crc32(body[:-4]) != crc:
                        report.error = f"CRC mismatch in the attachment at {where}"
                        return report
                else:
                    report.unchecked.append(f"the attachment at {where}")
            elif opcode == Opcode.FOOTER:
                report.error = f"a footer before the end of the data section at {where}"
                return report
            pos += _RECORD.size + length
        # The summary section, up to and including the footer's fields before its CRC.
        while True:
            header, opcode, body = _record(
                stream,
                pos,
                where="summary record",
                short_header="the file ends before its footer (truncated)",
                short_body="the file ends inside the summary section (truncated)",
            )
            length = len(body)
            if opcode == Opcode.FOOTER:
                if length != _FOOTER.size:
                    report.error = "a footer of the wrong size"
                    return report
                start, _offsets, recorded = _FOOTER.unpack(body)
                if start and recorded:
                    report.checked += 1
                    if start != summary_start:
                        report.error = f"the footer puts the summary at byte {start}, but it starts at {summary_start}"
                        return report
                    if zlib.crc32(body[:-4], zlib.crc32(header, summary_crc)) != recorded:
                        report.error = "CRC mismatch of the summary section (footer)"
                        return report
                elif start:
                    report.unchecked.append("the summary section")
                if stream.read(len(MAGIC)) != MAGIC:
                    report.error = "the file does not end with the MCAP magic (truncated)"
                return report
            summary_crc = zlib.crc32(body, zlib.crc32(header, summary_crc))
            pos += _RECORD.size + length
    except _Cut as cut:
        report.error = str(cut)
    except (struct.error, UnicodeDecodeError, ValueError, zstandard.ZstdError, EOFError, RuntimeError) as exc:
        report.error = f"a corrupted record near byte {pos}: {exc}"
    return report
