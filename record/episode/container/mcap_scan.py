"""A fast, strict linear scan of an MCAP file held in memory.

``mcap.stream_reader.StreamReader`` builds a Python object per message, which dominates the cost
of reading many small episodes. This scanner walks the records with ``struct.unpack_from``,
decompresses chunks (zstd, lz4 or none), checks every CRC the file carries (chunks, attachments,
data section and summary) and notes every one that is missing (0), and returns messages as plain
``(channel id, log time, payload)`` (a :class:`.message_list.MessageList`); every other
record is parsed by ``mcap.records``. It stops at the end of the data section: what follows is the
summary section, whose CRC is checked against the footer.

On a truncated or corrupted file it stops at the first bad record and reports why, keeping what it
read before — the basis of salvage.
"""

from __future__ import annotations

import mmap
import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field

import zstandard
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Footer, Header, Metadata, Schema

from .message_list import MessageList

__all__ = ["MAGIC", "ScanResult", "scan"]

MAGIC = b"\x89MCAP0\r\n"
_RECORD = struct.Struct("<BQ")
_MESSAGE = struct.Struct("<HIQQ")
_RECORD_MESSAGE = struct.Struct("<xQH4xQQ")  # record length, channel id, log time, publish time
_CHUNK_HEAD = struct.Struct("<QQQI")
_FOOTER = struct.Struct("<QQI")
_ZSTD = zstandard.ZstdDecompressor()
_MESSAGE_INDEX, _CHUNK = int(Opcode.MESSAGE_INDEX), int(Opcode.CHUNK)
#: A whole file, read into memory or mapped.
Buffer = bytes | mmap.mmap

#: What one file may make the scanner do, whatever it declares: the bytes a chunk may decompress to,
#: the bytes all chunks together may (a multiple of the file's size: episodes compress about 10×,
#: a decompression bomb thousands of times), and the messages it may hold.
MAX_CHUNK_BYTES = 256 << 20
MAX_EXPANSION = 64
MIN_DECOMPRESSED_BUDGET = 64 << 20
MAX_MESSAGES = 8_000_000


@dataclass
class ScanResult:
    """What a scan found, in file order.

    Attributes:
        header: the Header record.
        records: the other data-section records in order — ``Schema``, ``Channel``,
            ``Attachment`` and ``Metadata`` objects — each as ``(messages before it, record)``.
        messages: the messages in order, as ``(channel_id, log_time, payload)``
            (:class:`.message_list.MessageList`).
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
    messages: MessageList = field(default_factory=MessageList)
    data_end: bool = False
    footer: Footer | None = None
    error: str | None = None
    missing_crcs: list[str] = field(default_factory=list)
    #: Bytes the scan may still decompress (see :data:`MAX_EXPANSION`).
    budget: int = 0
    #: The chunks' records are walked by compiled code (the same decisions; see :func:`scan`).
    compiled: bool = False
    #: Decompressed chunks (with their records' positions) the compiled walk has still to read.
    pending: list[tuple[int, bytes]] = field(default_factory=list, repr=False)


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


_PARSERS: dict[int, Callable[[bytes], object]] = {Opcode.SCHEMA: _schema, Opcode.METADATA: _metadata}


def _declare(result: ScanResult, channel: Channel, topics: frozenset[str] | None, skip: set[int]) -> None:
    """Keep a channel record; with ``topics``, note a channel of another topic as one to skip."""
    result.records.append((len(result.messages), channel))
    if topics is not None and channel.topic not in topics:
        skip.add(channel.id)


def _inner(result: ScanResult, raw: bytes, topics: frozenset[str] | None, skip: set[int]) -> None:
    messages = result.messages
    append = messages.append
    pos, end = 0, len(raw)
    unpack_record, unpack_message = _RECORD.unpack_from, _RECORD_MESSAGE.unpack_from
    message_op = int(Opcode.MESSAGE)
    while pos < end:
        if raw[pos] == message_op and pos + 31 <= end:
            length, channel_id, log_time, publish_time = unpack_message(raw, pos)
            stop = pos + 9 + length
            if stop > end or length < 22:
                raise ValueError("a message inside a chunk overruns the chunk")
            if publish_time != log_time:
                raise ValueError(f"a message's publish time {publish_time} is not its log time {log_time}")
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
        _chunk_record(result, opcode, raw[start:stop], topics, skip)
        pos = stop
    if len(messages) > MAX_MESSAGES:
        raise ValueError(f"more than {MAX_MESSAGES:,} messages, beyond any episode of the world's limits")


def _chunk_record(result: ScanResult, opcode: int, body: bytes, topics: frozenset[str] | None, skip: set[int]) -> None:
    """A record other than a message inside a chunk: a schema or a channel (a chunk holds nothing else)."""
    if opcode == Opcode.SCHEMA:
        result.records.append((len(result.messages), _schema(body)))
    elif opcode == Opcode.CHANNEL:
        _declare(result, _channel(body), topics, skip)
    else:
        raise ValueError(f"a record of opcode {opcode:#04x} inside a chunk (only schemas, channels, messages)")


class _Stop(Exception):
    """The scan stops here: the message says why (a corrupted or truncated record)."""


def _chunk(
    result: ScanResult, data: Buffer, pos: int, start: int, topics: frozenset[str] | None, skip: set[int]
) -> None:
    """The chunk whose body starts at ``start``: decompressed (within the budget), its CRC checked,
    its records read."""
    _start_t, _end_t, size, crc = _CHUNK_HEAD.unpack_from(data, start)
    if size > MAX_CHUNK_BYTES:
        raise _Stop(f"the chunk at byte {pos} declares {size:,} bytes uncompressed, beyond the reader's limit")
    if size > result.budget:
        raise _Stop(
            f"the chunk at byte {pos} would decompress the file past {MAX_EXPANSION}× its size "
            "(a decompression bomb, not an episode)"
        )
    result.budget -= size
    (clen,) = struct.unpack_from("<I", data, start + 28)
    comp_end = start + 32 + clen
    compression = data[start + 32 : comp_end].decode()
    (dlen,) = struct.unpack_from("<Q", data, comp_end)
    payload = data[comp_end + 8 : comp_end + 8 + dlen]
    if compression == "zstd":
        declared = zstandard.frame_content_size(payload)
        if declared > size:  # the frame's own size beats max_output_size: refuse it before allocating
            raise _Stop(f"the chunk at byte {pos} holds a zstd frame of {declared:,} bytes, not the {size:,} declared")
        raw = _ZSTD.decompress(payload, max_output_size=size)
    elif compression == "":
        raw = payload
    elif compression == "lz4":
        import lz4.frame  # type: ignore[import-untyped]

        with lz4.frame.LZ4FrameDecompressor() as decompressor:
            raw = decompressor.decompress(payload, max_length=size + 1)
    else:
        raise _Stop(f"unsupported chunk compression {compression!r} at byte {pos}")
    if len(raw) != size:
        raise _Stop(f"chunk at byte {pos} decompresses to {len(raw)} bytes, expected {size}")
    if not crc:
        result.missing_crcs.append(f"the chunk at byte {pos}")
    elif zlib.crc32(raw) != crc:
        raise _Stop(f"CRC mismatch in the chunk at byte {pos}: its data is corrupted")
    if result.compiled:
        result.pending.append((pos, raw))  # walked together with the chunks after it (_flush)
    else:
        _inner(result, raw, topics, skip)


def _flush(result: ScanResult, topics: frozenset[str] | None, skip: set[int]) -> None:
    """Walk the pending chunks by compiled code (:mod:`record.episode.compiled.chunk_walk`): what
    :func:`_inner` would have read of each, in order, and the first defect it would have raised."""
    from ..compiled.chunk_walk import ChunkDefect, walk_chunks  # compiled: loaded only when asked for

    chunks, result.pending = result.pending, []
    messages = result.messages

    def record(raw: bytes, pos: int) -> int:
        opcode, length = _RECORD.unpack_from(raw, pos)
        _chunk_record(result, opcode, raw[pos + 9 : pos + 9 + length], topics, skip)
        return pos + 9 + length

    try:
        walk_chunks(chunks, skip, record, messages)
    except ChunkDefect as defect:
        raise _corrupted(defect.position, defect.cause) from None
    if len(messages) > MAX_MESSAGES:
        reason = f"more than {MAX_MESSAGES:,} messages, beyond any episode of the world's limits"
        raise _corrupted(chunks[-1][0], ValueError(reason))


def _attachment_record(result: ScanResult, body: bytes, pos: int) -> None:
    (recorded,) = struct.unpack_from("<I", body, len(body) - 4)
    if not recorded:
        result.missing_crcs.append(f"the attachment at byte {pos}")
    elif zlib.crc32(body[:-4]) != recorded:
        raise _Stop(f"CRC mismatch in the attachment at byte {pos}")
    result.records.append((len(result.messages), _attachment(body)))


def _data_end(data: Buffer, pos: int, start: int) -> None:
    (recorded,) = struct.unpack_from("<I", data, start)
    # 0 is tolerated here: the mcap library leaves it 0 unless asked (enable_data_crcs), so a
    # file rewritten by standard tools has none; chunks and attachments carry their own.
    if recorded and zlib.crc32(memoryview(data)[:pos]) != recorded:
        raise _Stop("CRC mismatch of the data section: the file is corrupted")


def _summary(result: ScanResult, data: Buffer, data_stop: int) -> None:
    """The summary section: only the footer matters; check the summary CRC."""
    end = len(data)
    footer_at = end - 8 - 9 - _FOOTER.size
    if footer_at < data_stop or data[end - 8 :] != MAGIC:
        raise _Stop("the file ends before its footer (truncated)")
    opcode, length = _RECORD.unpack_from(data, footer_at)
    if opcode != Opcode.FOOTER or length != _FOOTER.size:
        raise _Stop("the file does not end with a footer (truncated or corrupted)")
    summary_start, summary_offset_start, summary_crc = _FOOTER.unpack_from(data, footer_at + 9)
    if summary_start and not summary_crc:
        result.missing_crcs.append("the summary section")
    elif summary_crc and summary_start:
        computed = zlib.crc32(memoryview(data)[summary_start : end - 8 - 4])
        if computed != summary_crc:
            raise _Stop("CRC mismatch of the summary section: the file is corrupted")
    result.footer = Footer(
        summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=summary_crc
    )


_BAD_RECORD = (struct.error, UnicodeDecodeError, ValueError, zstandard.ZstdError, EOFError)


def _corrupted(pos: int, exc: Exception) -> _Stop:
    if isinstance(exc, _BAD_RECORD):
        return _Stop(f"corrupted record near byte {pos}: {exc}")
    return _Stop(f"corrupted record near byte {pos}: {type(exc).__name__}: {exc}")  # mcap's own parsers' errors


def _record(
    result: ScanResult,
    data: Buffer,
    opcode: int,
    span: tuple[int, int, int],
    topics: frozenset[str] | None,
    skip: set[int],
) -> bool:
    """Read the data-section record at ``span`` (its position, body start and end); True at DataEnd."""
    pos, start, stop = span
    if result.pending and opcode != _CHUNK:
        _flush(result, topics, skip)  # the chunks before this record come before it
    if opcode == Opcode.CHUNK:
        _chunk(result, data, pos, start, topics, skip)
    elif opcode == Opcode.MESSAGE:
        channel_id, _seq, log_time, publish_time = _MESSAGE.unpack_from(data, start)
        if publish_time != log_time:
            raise _Stop(f"the message at byte {pos} has publish time {publish_time}, not its log time {log_time}")
        if channel_id not in skip:
            result.messages.append((channel_id, log_time, data[start + 22 : stop]))
    elif opcode == Opcode.CHANNEL:
        _declare(result, _channel(data[start:stop]), topics, skip)
    elif opcode in _PARSERS:
        result.records.append((len(result.messages), _PARSERS[opcode](data[start:stop])))
    elif opcode == Opcode.ATTACHMENT:
        _attachment_record(result, data[start:stop], pos)
    elif opcode == Opcode.HEADER:
        body = data[start:stop]
        profile, at = _string(body, 0)
        library, _ = _string(body, at)
        result.header = Header(profile=profile, library=library)
    elif opcode == Opcode.DATA_END:
        _data_end(data, pos, start)
        result.data_end = True
        return True
    elif opcode == Opcode.FOOTER:
        raise _Stop(f"footer before the end of the data section at byte {pos}")
    elif opcode == 0:
        raise _Stop(f"a record of opcode 0x00 (not an MCAP record) at byte {pos}")
    return False


def _data_section(result: ScanResult, data: Buffer, topics: frozenset[str] | None) -> tuple[int, int]:
    """Every record of the data section, in order; the position and the end of its DataEnd record."""
    skip: set[int] = set()
    try:
        return _records(result, data, topics, skip)
    except _Stop:
        if result.pending:  # a defect in an earlier chunk comes first
            _flush(result, topics, skip)
        raise


def _records(result: ScanResult, data: Buffer, topics: frozenset[str] | None, skip: set[int]) -> tuple[int, int]:
    pos, end = len(MAGIC), len(data)
    unpack_record = _RECORD.unpack_from
    while True:
        if pos + 9 > end:
            raise _Stop(f"the file ends inside a record header at byte {pos}")
        opcode, length = unpack_record(data, pos)
        start = pos + 9
        stop = start + length
        if stop > end:
            raise _Stop(f"the file ends inside a record (opcode {opcode:#04x}) at byte {pos}")
        if opcode == _MESSAGE_INDEX:  # one per channel after each chunk: nothing to read in it
            pos = stop
            continue
        try:
            if _record(result, data, opcode, (pos, start, stop), topics, skip):
                return pos, stop
        except _Stop:
            raise
        except Exception as exc:
            raise _corrupted(pos, exc) from None
        pos = stop


def scan(data: Buffer, *, topics: frozenset[str] | None = None, compiled: bool = False) -> ScanResult:
    """Scan ``data`` (a whole MCAP file, in memory or mapped). Never raises on bad content: see ``error``.

    With ``topics``, the messages of channels declared with another topic are left out of
    ``messages`` (their chunks are still decompressed and every CRC checked; a message on a channel
    not declared before it is kept, for the reader to refuse). ``compiled``: walk the records of
    each decompressed chunk by compiled code (:mod:`record.episode.compiled.chunk_walk`) — the
    same result, a tenth less time on a 300-step swarm episode (decompression and CRCs stay), at
    the cost of loading the compiler in a process that would otherwise not need it.
    """
    result = ScanResult(budget=max(MIN_DECOMPRESSED_BUDGET, MAX_EXPANSION * len(data)), compiled=compiled)
    if data[: len(MAGIC)] != MAGIC:
        result.error = "not an MCAP file (bad magic)"
        return result
    try:
        pos, stop = _data_section(result, data, topics)
        try:
            _summary(result, data, stop)
        except _Stop:
            raise
        except Exception as exc:
            raise _corrupted(pos, exc) from None
    except _Stop as reason:
        result.error = str(reason)
    return result
