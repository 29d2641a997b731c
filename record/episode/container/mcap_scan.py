"""A fast, strict linear scan of an MCAP file held in memory.

``mcap.stream_reader.StreamReader`` builds a Python object per message, which dominates the cost
of reading many small episodes. This scanner walks the records with ``struct.unpack_from``,
decompresses chunks (zstd, lz4 or none), checks every CRC the file carries (chunks, attachments,
data section and summary) and notes every one that is missing (0), and returns messages as plain
``(channel id, log time, payload)`` tuples; every other
record is parsed by ``mcap.records``. It stops at the end of the data section: what follows is the
summary section, whose CRC is checked against the footer.

On a truncated or corrupted file it stops at the first bad record and reports why, keeping what it
read before — the basis of salvage.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field

import zstandard
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Footer, Header, Metadata, Schema

__all__ = ["MAGIC", "ScanResult", "scan"]

MAGIC = b"\x89MCAP0\r\n"
_RECORD = struct.Struct("<BQ")
_MESSAGE = struct.Struct("<HIQQ")
_RECORD_MESSAGE = struct.Struct("<xQH4xQ")  # record length, channel id, log time (skipping the rest)
_CHUNK_HEAD = struct.Struct("<QQQI")
_FOOTER = struct.Struct("<QQI")
_ZSTD = zstandard.ZstdDecompressor()


@dataclass
class ScanResult:
    """What a scan found, in file order.

    Attributes:
        header: the Header record.
        records: the other data-section records in order — ``Schema``, ``Channel``,
            ``Attachment`` and ``Metadata`` objects — each as ``(messages before it, record)``.
        messages: the messages in order, as ``(channel_id, log_time, payload)`` tuples.
        data_end: a DataEnd record was reached.
        footer: the Footer, when the file is complete.
        error: why the scan stopped early (None when it read the whole file).
        missing_crcs: the chunks, attachments and summary section whose CRC field is 0 — MCAP's
            "not computed", so their content was not checked (Groundhog always writes them;
            validation refuses such files). A data-section CRC of 0 is not listed: standard MCAP
            writers leave it 0 by default.
    """

    header: Header | None = None
    records: list[tuple[int, object]] = field(default_factory=list)
    messages: list[tuple[int, int, bytes]] = field(default_factory=list)
    data_end: bool = False
    footer: Footer | None = None
    error: str | None = None
    missing_crcs: list[str] = field(default_factory=list)


_U32 = struct.Struct("<I")


def _string(body: bytes, pos: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(body, pos)
    end = pos + 4 + n
    if end > len(body):
        raise ValueError("a string runs past the end of its record")
    return body[pos + 4 : end].decode("utf-8"), end


def _string_map(body: bytes, pos: int) -> tuple[dict[str, str], int]:
    unpack = _U32.unpack_from
    (n,) = unpack(body, pos)
    pos += 4
    end = pos + n
    if end > len(body):
        raise ValueError("a string map runs past the end of its record")
    out: dict[str, str] = {}
    while pos < end:
        (k,) = unpack(body, pos)
        pos += 4
        key = body[pos : pos + k].decode("utf-8")
        pos += k
        (v,) = unpack(body, pos)
        pos += 4
        out[key] = body[pos : pos + v].decode("utf-8")
        pos += v
    if pos != end:
        raise ValueError("a string map overruns its declared length")
    return out, pos


def _attachment(body: bytes) -> Attachment:
    log_time, create_time = struct.unpack_from("<QQ", body, 0)
    name, pos = _string(body, 16)
    media_type, pos = _string(body, pos)
    (n,) = struct.unpack_from("<Q", body, pos)
    pos += 8
    if pos + n + 4 != len(body):
        raise ValueError("attachment data does not fill its record")
    return Attachment(
        log_time=log_time, create_time=create_time, name=name, media_type=media_type, data=body[pos : pos + n]
    )


def _metadata(body: bytes) -> Metadata:
    name, pos = _string(body, 0)
    mapping, _ = _string_map(body, pos)
    return Metadata(name=name, metadata=mapping)


def _schema(body: bytes) -> Schema:
    (schema_id,) = struct.unpack_from("<H", body, 0)
    name, pos = _string(body, 2)
    encoding, pos = _string(body, pos)
    (n,) = _U32.unpack_from(body, pos)
    return Schema(id=schema_id, name=name, encoding=encoding, data=body[pos + 4 : pos + 4 + n])


def _channel(body: bytes) -> Channel:
    channel_id, schema_id = struct.unpack_from("<HH", body, 0)
    topic, pos = _string(body, 4)
    encoding, pos = _string(body, pos)
    mapping, _ = _string_map(body, pos)
    return Channel(id=channel_id, schema_id=schema_id, topic=topic, message_encoding=encoding, metadata=mapping)


_PARSERS = {Opcode.SCHEMA: _schema, Opcode.METADATA: _metadata}


def _declare(result: ScanResult, channel: Channel, topics: frozenset[str] | None, skip: set[int]) -> None:
    """Keep a channel record; with ``topics``, note a channel of another topic as one to skip."""
    result.records.append((len(result.messages), channel))
    if topics is not None and channel.topic not in topics:
        skip.add(channel.id)


def _inner(result: ScanResult, raw: bytes, topics: frozenset[str] | None, skip: set[int]) -> None:
    records, messages = result.records, result.messages
    append = messages.append
    pos, end = 0, len(raw)
    unpack_record, unpack_message = _RECORD.unpack_from, _RECORD_MESSAGE.unpack_from
    message_op = int(Opcode.MESSAGE)
    while pos < end:
        if raw[pos] == message_op and pos + 31 <= end:
            length, channel_id, log_time = unpack_message(raw, pos)
            stop = pos + 9 + length
            if stop > end or length < 22:
                raise ValueError("a message inside a chunk overruns the chunk")
            if channel_id not in skip:
                append((channel_id, log_time, raw[pos + 31 : stop]))
            pos = stop
            continue
        if pos + 9 > end:
            raise ValueError("a record inside a chunk is cut short")
        opcode, length = unpack_record(raw, pos)
        start = pos + 9
        stop = start + length
        if stop > end:
            raise ValueError("a record inside a chunk overruns the chunk")
        if opcode == Opcode.SCHEMA:
            records.append((len(messages), _schema(raw[start:stop])))
        elif opcode == Opcode.CHANNEL:
            _declare(result, _channel(raw[start:stop]), topics, skip)
        pos = stop


def scan(data: bytes, *, topics: frozenset[str] | None = None) -> ScanResult:
    """Scan ``data`` (a whole MCAP file). Never raises on bad content: see ``error``.

    With ``topics``, the messages of channels declared with another topic are left out of
    ``messages`` (their chunks are still decompressed and every CRC checked; a message on a channel
    not declared before it is kept, for the reader to refuse).
    """
    result = ScanResult()
    skip: set[int] = set()
    records, messages = result.records, result.messages
    if not data.startswith(MAGIC):
        result.error = "not an MCAP file (bad magic)"
        return result
    pos, end = len(MAGIC), len(data)
    unpack_record = _RECORD.unpack_from
    try:
        while True:
            if pos + 9 > end:
                result.error = f"the file ends inside a record header at byte {pos}"
                return result
            opcode, length = unpack_record(data, pos)
            start = pos + 9
            stop = start + length
            if stop > end:
                result.error = f"the file ends inside a record (opcode {opcode:#04x}) at byte {pos}"
                return result
            if opcode == Opcode.CHUNK:
                _start_t, _end_t, size, crc = _CHUNK_HEAD.unpack_from(data, start)
                (clen,) = struct.unpack_from("<I", data, start + 28)
                comp_end = start + 32 + clen
                compression = data[start + 32 : comp_end].decode()
                (dlen,) = struct.unpack_from("<Q", data, comp_end)
                payload = data[comp_end + 8 : comp_end + 8 + dlen]
                if compression == "zstd":
                    raw = _ZSTD.decompress(payload, max_output_size=size)
                elif compression == "":
                    raw = payload
                elif compression == "lz4":
                    import lz4.frame  # type: ignore[import-untyped]

                    raw = lz4.frame.decompress(payload)
                else:
                    result.error = f"unsupported chunk compression {compression!r} at byte {pos}"
                    return result
                if len(raw) != size:
                    result.error = f"chunk at byte {pos} decompresses to {len(raw)} bytes, expected {size}"
                    return result
                if not crc:
                    result.missing_crcs.append(f"the chunk at byte {pos}")
                elif zlib.crc32(raw) != crc:
                    result.error = f"CRC mismatch in the chunk at byte {pos}: its data is corrupted"
                    return result
                _inner(result, raw, topics, skip)
            elif opcode == Opcode.MESSAGE:
                channel_id, _seq, log_time, _publish = _MESSAGE.unpack_from(data, start)
                if channel_id not in skip:
                    messages.append((channel_id, log_time, data[start + 22 : stop]))
            elif opcode == Opcode.CHANNEL:
                _declare(result, _channel(data[start:stop]), topics, skip)
            elif opcode in _PARSERS:
                records.append((len(messages), _PARSERS[opcode](data[start:stop])))
            elif opcode == Opcode.ATTACHMENT:
                body = data[start:stop]
                (recorded,) = struct.unpack_from("<I", body, len(body) - 4)
                if not recorded:
                    result.missing_crcs.append(f"the attachment at byte {pos}")
                elif zlib.crc32(body[:-4]) != recorded:
                    result.error = f"CRC mismatch in the attachment at byte {pos}"
                    return result
                records.append((len(messages), _attachment(body)))
            elif opcode == Opcode.HEADER:
                body = data[start:stop]
                profile, at = _string(body, 0)
                library, _ = _string(body, at)
                result.header = Header(profile=profile, library=library)
            elif opcode == Opcode.DATA_END:
                (recorded,) = struct.unpack_from("<I", data, start)
                # 0 is tolerated here: the mcap library leaves it 0 unless asked (enable_data_crcs), so a
                # file rewritten by standard tools has none; chunks and attachments carry their own.
                if recorded and zlib.crc32(data[:pos]) != recorded:
                    result.error = "CRC mismatch of the data section: the file is corrupted"
                    return result
                result.data_end = True
                break
            elif opcode == Opcode.FOOTER:
                result.error = f"footer before the end of the data section at byte {pos}"
                return result
            pos = stop
        # Summary section: only the footer matters; check the summary CRC.
        footer_at = end - 8 - 9 - _FOOTER.size
        if footer_at < stop or data[end - 8 :] != MAGIC:
            result.error = "the file ends before its footer (truncated)"
            return result
        opcode, length = unpack_record(data, footer_at)
        if opcode != Opcode.FOOTER or length != _FOOTER.size:
            result.error = "the file does not end with a footer (truncated or corrupted)"
            return result
        summary_start, summary_offset_start, summary_crc = _FOOTER.unpack_from(data, footer_at + 9)
        if summary_start and not summary_crc:
            result.missing_crcs.append("the summary section")
        elif summary_crc and summary_start:
            computed = zlib.crc32(data[summary_start : end - 8 - 4])
            if computed != summary_crc:
                result.error = "CRC mismatch of the summary section: the file is corrupted"
                return result
        result.footer = Footer(
            summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=summary_crc
        )
    except (struct.error, UnicodeDecodeError, ValueError, zstandard.ZstdError, EOFError) as exc:
        result.error = f"corrupted record near byte {pos}: {exc}"
    except Exception as exc:  # mcap's own parsers raise their library's errors
        result.error = f"corrupted record near byte {pos}: {type(exc).__name__}: {exc}"
    return result
