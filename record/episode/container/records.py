"""MCAP records serialised at once — the bytes ``mcap.records.<Record>.write`` makes, without its
``RecordBuilder`` (a stream written field by field, then seeked back to patch the length).

:func:`pack` takes any record :class:`~record.episode.container.McapFile` writes (``Header``,
``Metadata``, ``Attachment``, ``Schema``, ``Channel``, ``Chunk``, ``DataEnd``, ``Statistics``,
``ChunkIndex``, ``AttachmentIndex``, ``MetadataIndex``, ``SummaryOffset``, ``Footer``) and returns
its record: opcode, length, then the fields as the MCAP specification lays them out — integers
little-endian, strings and byte arrays with their length first, maps with their byte length first
and entries in insertion order. A property test holds every kind to ``mcap``'s own bytes.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Callable, Mapping

from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

__all__ = ["pack"]

_HEAD = struct.Struct("<BQ")
_U32 = struct.Struct("<I")


def _record(opcode: int, body: bytes) -> bytes:
    return _HEAD.pack(opcode, len(body)) + body


def _string(value: str) -> bytes:
    data = value.encode()
    return _U32.pack(len(data)) + data


def _string_map(entries: Mapping[str, str]) -> bytes:
    body = b"".join(_string(k) + _string(v) for k, v in entries.items())
    return _U32.pack(len(body)) + body


def _id_map(entries: Mapping[int, int]) -> bytes:
    body = b"".join(struct.pack("<HQ", k, v) for k, v in entries.items())
    return _U32.pack(len(body)) + body


def _header(r: Header) -> bytes:
    return _record(Opcode.HEADER, _string(r.profile) + _string(r.library))


def _metadata(r: Metadata) -> bytes:
    return _record(Opcode.METADATA, _string(r.name) + _string_map(r.metadata))


def _attachment(r: Attachment) -> bytes:
    body = (
        struct.pack("<QQ", r.log_time, r.create_time)
        + _string(r.name)
        + _string(r.media_type)
        + struct.pack("<Q", len(r.data))
        + bytes(r.data)
    )
    return _record(Opcode.ATTACHMENT, body + _U32.pack(zlib.crc32(body)))


def _schema(r: Schema) -> bytes:
    body = struct.pack("<H", r.id) + _string(r.name) + _string(r.encoding) + _U32.pack(len(r.data)) + bytes(r.data)
    return _record(Opcode.SCHEMA, body)


def _channel(r: Channel) -> bytes:
    body = struct.pack("<HH", r.id, r.schema_id) + _string(r.topic) + _string(r.message_encoding)
    return _record(Opcode.CHANNEL, body + _string_map(r.metadata))


def _chunk(r: Chunk) -> bytes:
    head = struct.pack("<QQQI", r.message_start_time, r.message_end_time, r.uncompressed_size, r.uncompressed_crc)
    body = head + _string(r.compression) + struct.pack("<Q", len(r.data)) + bytes(r.data)
    return _record(Opcode.CHUNK, body)


def _data_end(r: DataEnd) -> bytes:
    return _record(Opcode.DATA_END, _U32.pack(r.data_section_crc))


def _statistics(r: Statistics) -> bytes:
    head = struct.pack(
        "<QHIIIIQQ",
        r.message_count,
        r.schema_count,
        r.channel_count,
        r.attachment_count,
        r.metadata_count,
        r.chunk_count,
        r.message_start_time,
        r.message_end_time,
    )
    return _record(Opcode.STATISTICS, head + _id_map(r.channel_message_counts))


def _chunk_index(r: ChunkIndex) -> bytes:
    head = struct.pack("<QQQQ", r.message_start_time, r.message_end_time, r.chunk_start_offset, r.chunk_length)
    tail = struct.pack("<QQ", r.compressed_size, r.uncompressed_size)
    body = head + _id_map(r.message_index_offsets) + struct.pack("<Q", r.message_index_length)
    return _record(Opcode.CHUNK_INDEX, body + _string(r.compression) + tail)


def _attachment_index(r: AttachmentIndex) -> bytes:
    head = struct.pack("<QQQQQ", r.offset, r.length, r.log_time, r.create_time, r.data_size)
    return _record(Opcode.ATTACHMENT_INDEX, head + _string(r.name) + _string(r.media_type))


def _metadata_index(r: MetadataIndex) -> bytes:
    return _record(Opcode.METADATA_INDEX, struct.pack("<QQ", r.offset, r.length) + _string(r.name))


def _summary_offset(r: SummaryOffset) -> bytes:
    return _record(Opcode.SUMMARY_OFFSET, struct.pack("<BQQ", r.group_opcode, r.group_start, r.group_length))


def _footer(r: Footer) -> bytes:
    return _record(Opcode.FOOTER, struct.pack("<QQI", r.summary_start, r.summary_offset_start, r.summary_crc))


_PACKERS: dict[type, Callable] = {
    Header: _header,
    Metadata: _metadata,
    Attachment: _attachment,
    Schema: _schema,
    Channel: _channel,
    Chunk: _chunk,
    DataEnd: _data_end,
    Statistics: _statistics,
    ChunkIndex: _chunk_index,
    AttachmentIndex: _attachment_index,
    MetadataIndex: _metadata_index,
    SummaryOffset: _summary_offset,
    Footer: _footer,
}


def pack(record: object) -> bytes:
    """The MCAP record of ``record`` (one of the types above)."""
    return _PACKERS[type(record)](record)
