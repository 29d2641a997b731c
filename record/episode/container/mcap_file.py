"""A lean MCAP writer for many small files (one per trial).

``mcap.writer.Writer`` spends most of a small episode's write time on per-message Python objects
and on creating a zstd compressor per chunk. This writer produces the same structure — chunked,
zstd-compressed, CRCs on chunks, data section and summary, message / chunk / attachment /
metadata indexes, statistics, summary offsets — with ``mcap.records``' record types, each
serialised at once (:mod:`.records`, the bytes ``mcap`` makes), and the messages inside a chunk
packed directly. Its files are checked in the
tests by ``mcap``'s own reader and by the TypeScript ``@mcap/core`` reader.
"""

from __future__ import annotations

import struct
import zlib
from collections import Counter
from typing import BinaryIO

import numpy as np
import zstandard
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

from .records import pack

__all__ = ["McapFile"]

MAGIC = b"\x89MCAP0\r\n"
_MESSAGE = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, log, publish
_ZSTD = zstandard.ZstdCompressor(level=3)


_RECORD_HEAD = 31  # opcode, record length, channel, sequence, log time, publish time


def _pack_messages(channel_ids, log_times, data, starts, ends, out) -> None:
    """Message records (publish time = log time, sequence 0) of every message, one after another,
    integers little-endian (the compiled form is :func:`_packer`'s)."""
    pos = 0
    for m in range(starts.shape[0]):
        size = ends[m] - starts[m]
        out[pos] = 0x05  # MESSAGE
        fields = (22 + size, channel_ids[m], 0, log_times[m], log_times[m])
        widths = (8, 2, 4, 8, 8)
        pos += 1
        for f in range(5):
            value = fields[f]
            for k in range(widths[f]):
                out[pos + k] = (value >> (8 * k)) & 0xFF
            pos += widths[f]
        for k in range(size):
            out[pos + k] = data[starts[m] + k]
        pos += size


_COMPILED: list = []


def _packer():  # -> the compiled _pack_messages
    """:func:`_pack_messages` compiled (on first use: reading episodes never loads the compiler)."""
    if not _COMPILED:
        from policies import njit

        _COMPILED.append(njit(_pack_messages))
    return _COMPILED[0]


def _message_index(channel_id: int, times: list[int], offsets: list[int]) -> bytes:
    """A MessageIndex record (same bytes as ``mcap.records.MessageIndex.write``, packed at once)."""
    n = len(times)
    flat = np.empty(2 * n, dtype="<u8")
    flat[0::2] = times
    flat[1::2] = offsets
    return struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 6 + 16 * n, channel_id, 16 * n) + flat.tobytes()


class McapFile:
    """Write one MCAP file to ``stream``.

    Args:
        stream: a binary stream positioned at 0.
        library: the Header's library string.
        chunk_size: uncompressed bytes after which a chunk is closed.
    """

    def __init__(self, stream: BinaryIO, *, library: str, chunk_size: int = 32 * 1024) -> None:
        self._stream = stream
        self._library = library
        self._chunk_size = chunk_size
        self._pos = 0
        self._crc = 0
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._channel_counts: Counter[int] = Counter()
        self._message_count = 0
        self._start_time: int | None = None
        self._end_time = 0
        # the open chunk
        self._chunk: list[bytes] = []
        self._chunk_len = 0
        self._chunk_index: dict[int, tuple[list[int], list[int]]] = {}  # channel → log times, offsets
        self._chunk_start = 0
        self._chunk_end = 0
        self._chunk_messages = 0

    # -- raw output -----------------------------------------------------------------------------
    def _emit(self, data: bytes) -> None:
        self._stream.write(data)
        self._crc = zlib.crc32(data, self._crc)
        self._pos += len(data)

    _record = staticmethod(pack)

    # -- records ----------------------------------------------------------------------------------
    def start(self, profile: str = "") -> None:
        self._emit(MAGIC)
        self._emit(self._record(Header(profile=profile, library=self._library)))

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """A metadata record in the data section (closes the open chunk first)."""
        self.flush()
        body = self._record(Metadata(name=name, metadata=data))
        self._metadata_indexes.append(MetadataIndex(offset=self._pos, length=len(body), name=name))
        self._emit(body)

    def add_attachment(
        self, name: str, media_type: str, data: bytes, *, log_time: int = 0, create_time: int = 0
    ) -> None:
        self.flush()
        body = self._record(
            Attachment(create_time=create_time, log_time=log_time, name=name, media_type=media_type, data=data)
        )
        self._attachment_indexes.append(
            AttachmentIndex(
                offset=self._pos,
                length=len(body),
                log_time=log_time,
                create_time=create_time,
                data_size=len(data),
                name=name,
                media_type=media_type,
            )
        )
        self._emit(body)

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        self._chunk_append(self._record(schema))
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        channel = Channel(
            id=len(self._channels) + 1,
            topic=topic,
            message_encoding=message_encoding,
            schema_id=schema_id,
            metadata={},
        )
        self._channels.append(channel)
        self._chunk_append(self._record(channel))
        return channel.id

    def _chunk_append(self, data: bytes) -> None:
        self._chunk.append(data)
        self._chunk_len += len(data)

    def add_message(self, channel_id: int, log_time: int, data: bytes) -> None:
        """Append a message (publish time = log time) to the open chunk."""
        index = self._chunk_index.get(channel_id)
        if index is None:
            index = self._chunk_index[channel_id] = ([], [])
        index[0].append(log_time)
        index[1].append(self._chunk_len)
        record = _MESSAGE.pack(Opcode.MESSAGE, 22 + len(data), channel_id, 0, log_time, log_time)
        self._chunk.append(record)
        self._chunk.append(data)
        self._chunk_len += len(record) + len(data)
        self._channel_counts[channel_id] += 1
        self._message_count += 1
        if self._chunk_messages == 0 or log_time < self._chunk_start:
            self._chunk_start = log_time
        if log_time > self._chunk_end:
            self._chunk_end = log_time
        self._chunk_messages += 1
        if self._chunk_len > self._chunk_size:
            self.flush()

    def add_messages(
        self, channel_ids: np.ndarray, log_times: np.ndarray, data: np.ndarray, starts: np.ndarray, ends: np.ndarray
    ) -> None:
        """Append many messages at once (message m is ``data[starts[m]:ends[m]]``); the file is the
        same as from :meth:`add_message` called for each in turn."""
        total = int(starts.shape[0])
        sizes = (ends - starts + _RECORD_HEAD).astype(np.int64)
        i = 0
        while i < total:
            grown = self._chunk_len + np.cumsum(sizes[i:])
            over = np.flatnonzero(grown > self._chunk_size)
            k = i + int(over[0]) if over.size else total - 1  # the message that closes the chunk (or the last)
            n = k + 1 - i
            records = np.empty(int(grown[n - 1]) - self._chunk_len, dtype=np.uint8)
            _packer()(channel_ids[i : k + 1], log_times[i : k + 1], data, starts[i : k + 1], ends[i : k + 1], records)
            offsets = self._chunk_len + np.concatenate(([0], np.cumsum(sizes[i:k])))
            channels = channel_ids[i : k + 1]
            times = log_times[i : k + 1]
            listed = channels.tolist()
            for ch in dict.fromkeys(listed):  # channels in the order they first appear
                mine = channels == ch
                index = self._chunk_index.get(ch)
                if index is None:
                    index = self._chunk_index[ch] = ([], [])
                index[0].extend(times[mine].tolist())
                index[1].extend(offsets[mine].tolist())
            self._channel_counts.update(listed)
            self._chunk.append(records.tobytes())
            self._chunk_len += records.size
            self._message_count += n
            low, high = int(times.min()), int(times.max())
            if self._chunk_messages == 0 or low < self._chunk_start:
                self._chunk_start = low
            if high > self._chunk_end:
                self._chunk_end = high
            self._chunk_messages += n
            if self._chunk_len > self._chunk_size:
                self.flush()
            i = k + 1

    def flush(self) -> None:
        """Close the open chunk (if it holds a message) and write it with its message indexes."""
        if self._chunk_messages == 0:
            return
        raw = b"".join(self._chunk)
        compressed = _ZSTD.compress(raw)
        start, end = self._chunk_start, self._chunk_end
        chunk = self._record(
            Chunk(
                compression="zstd",
                data=compressed,
                message_start_time=start,
                message_end_time=end,
                uncompressed_crc=zlib.crc32(raw),
                uncompressed_size=len(raw),
            )
        )
        chunk_offset = self._pos
        self._emit(chunk)
        index_offsets: dict[int, int] = {}
        index_start = self._pos
        parts = []
        offset = index_start
        for channel_id, (times, offsets) in self._chunk_index.items():
            body = _message_index(channel_id, times, offsets)
            index_offsets[channel_id] = offset
            offset += len(body)
            parts.append(body)
        indexes = b"".join(parts)
        self._emit(indexes)
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=start,
                message_end_time=end,
                chunk_start_offset=chunk_offset,
                chunk_length=len(chunk),
                message_index_offsets=index_offsets,
                message_index_length=len(indexes),
                compression="zstd",
                compressed_size=len(compressed),
                uncompressed_size=len(raw),
            )
        )
        if self._start_time is None or start < self._start_time:
            self._start_time = start
        self._end_time = max(self._end_time, end)
        self._chunk = []
        self._chunk_len = 0
        self._chunk_index = {}
        self._chunk_messages = 0
        self._chunk_end = 0

    def finish(self) -> None:
        """Close the data section and write the summary section, footer and closing magic."""
        self.flush()
        self._emit(self._record(DataEnd(data_section_crc=self._crc)))
        summary_start = self._pos
        groups: list[tuple[Opcode, list[object]]] = [
            (Opcode.SCHEMA, list(self._schemas)),
            (Opcode.CHANNEL, list(self._channels)),
            (
                Opcode.STATISTICS,
                [
                    Statistics(
                        message_count=self._message_count,
                        schema_count=len(self._schemas),
                        channel_count=len(self._channels),
                        attachment_count=len(self._attachment_indexes),
                        metadata_count=len(self._metadata_indexes),
                        chunk_count=len(self._chunk_indexes),
                        message_start_time=self._start_time or 0,
                        message_end_time=self._end_time,
                        channel_message_counts=dict(self._channel_counts),
                    )
                ],
            ),
            (Opcode.CHUNK_INDEX, list(self._chunk_indexes)),
            (Opcode.ATTACHMENT_INDEX, list(self._attachment_indexes)),
            (Opcode.METADATA_INDEX, list(self._metadata_indexes)),
        ]
        summary_parts: list[bytes] = []
        offsets: list[SummaryOffset] = []
        position = summary_start
        for opcode, records in groups:
            if not records:
                continue
            body = b"".join(self._record(r) for r in records)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=position, group_length=len(body)))
            summary_parts.append(body)
            position += len(body)
        summary_offset_start = position
        summary_parts.extend(self._record(o) for o in offsets)
        summary = b"".join(summary_parts)
        footer_prefix = struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, summary_offset_start)
        summary_crc = zlib.crc32(footer_prefix, zlib.crc32(summary))
        footer = self._record(
            Footer(
                summary_start=summary_start,
                summary_offset_start=summary_offset_start,
                summary_crc=summary_crc,
            )
        )
        self._stream.write(summary)
        self._stream.write(footer)
        self._stream.write(MAGIC)
