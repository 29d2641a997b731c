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

from .message_records import RECORD_HEAD, indexer, message_index, packer
from .records import pack

__all__ = ["CHUNK_SIZE", "McapFile"]

MAGIC = b"\x89MCAP0\r\n"
_MESSAGE = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, log, publish
_ZSTD = zstandard.ZstdCompressor(level=3)
#: Uncompressed bytes of messages after which a chunk is closed. An episode's file is written whole
#: (or, live, a chunk closed after every step), so the size does not decide what a crash loses; it
#: decides the per-chunk costs of writing and reading — 256 KiB is where zstd compressed a swarm
#: trial fastest (measured against 32 KiB, 128 KiB and 1 MiB: BENCHMARKS.md, "Chunks of 256 KiB").
CHUNK_SIZE = 256 * 1024


#: Schema and Channel records already packed, by their fields: (record, its bytes). A record's
#: fields are its key (a schema's bytes hash once: json_schema hands out the same object), and the
#: records are never changed after they are made, so sharing them between files is safe.
_SCHEMAS: dict[tuple[int, str, str, bytes], bytes] = {}
_CHANNELS: dict[tuple[int, str, str, int], bytes] = {}
_ATTACHMENTS: dict[tuple[str, str, bytes, int, int], bytes] = {}
_REMEMBERED = 256  # distinct records kept (a run writes a few worlds' dozen topics)
_SMALL = 64 * 1024  # attachments up to this size are remembered


def _remember(cache: dict, key: tuple, record: Schema | Channel) -> bytes:
    if len(cache) >= _REMEMBERED:
        cache.clear()
    packed = cache[key] = pack(record)
    return packed


class McapFile:
    """Write one MCAP file to ``stream``.

    Args:
        stream: a binary stream positioned at 0.
        library: the Header's library string.
        chunk_size: uncompressed bytes after which a chunk is closed.
    """

    def __init__(self, stream: BinaryIO, *, library: str, chunk_size: int = CHUNK_SIZE) -> None:
        self._stream = stream
        self._library = library
        self._chunk_size = chunk_size
        self._pos = 0
        self._crc = 0
        self._schemas: list[bytes] = []  # the records, packed
        self._channels: list[bytes] = []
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
        # the open chunk's messages for its indexes: channel, log time, offset in the chunk — of
        # messages added one by one (lists) and of batches (arrays)
        self._one: tuple[list[int], list[int], list[int]] = ([], [], [])
        self._batches: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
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
        key = (name, media_type, data, log_time, create_time)
        body = _ATTACHMENTS.get(key) if len(data) <= _SMALL else None
        if body is None:  # an arm's attachments are the same in each of its episodes: packed once
            record = Attachment(create_time=create_time, log_time=log_time, name=name, media_type=media_type, data=data)
            body = self._record(record)
            if len(data) <= _SMALL:
                if len(_ATTACHMENTS) >= _REMEMBERED:
                    _ATTACHMENTS.clear()
                _ATTACHMENTS[key] = body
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
        key = (len(self._schemas) + 1, name, encoding, data)
        packed = _SCHEMAS.get(key)
        if packed is None:  # the same schemas in every episode of a world: each packed once
            packed = _remember(_SCHEMAS, key, Schema(id=key[0], name=name, encoding=encoding, data=data))
        self._schemas.append(packed)
        self._chunk_append(packed)
        return key[0]

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        key = (len(self._channels) + 1, topic, message_encoding, schema_id)
        packed = _CHANNELS.get(key)
        if packed is None:
            channel = Channel(
                id=key[0], topic=topic, message_encoding=message_encoding, schema_id=schema_id, metadata={}
            )
            packed = _remember(_CHANNELS, key, channel)
        self._channels.append(packed)
        self._chunk_append(packed)
        return key[0]

    def _chunk_append(self, data: bytes) -> None:
        self._chunk.append(data)
        self._chunk_len += len(data)

    def add_message(self, channel_id: int, log_time: int, data: bytes) -> None:
        """Append a message (publish time = log time) to the open chunk."""
        channels, times, offsets = self._one
        channels.append(channel_id)
        times.append(log_time)
        offsets.append(self._chunk_len)
        record = _MESSAGE.pack(Opcode.MESSAGE, 22 + len(data), channel_id, 0, log_time, log_time)
        self._chunk.append(record)
        self._chunk.append(data)
        self._chunk_len += len(record) + len(data)
        self._chunk_messages += 1
        if self._chunk_len > self._chunk_size:
            self.flush()

    def add_messages(
        self,
        channel_ids: np.ndarray,
        log_times: np.ndarray,
        data: np.ndarray,
        starts: np.ndarray,
        ends: np.ndarray,
    ) -> None:
        """Append many messages at once (message m is ``data[starts[m]:ends[m]]``); the file is the
        same as from :meth:`add_message` called for each in turn."""
        total = int(starts.shape[0])
        if total == 0:
            return
        channel_ids = channel_ids.astype(np.int64, copy=False)
        log_times = log_times.astype(np.int64, copy=False)
        records = np.empty(int((ends - starts).sum()) + RECORD_HEAD * total, dtype=np.uint8)
        offsets = np.empty(total, dtype=np.int64)
        closes = np.empty(total, dtype=np.int64)
        n_closes = packer()(
            channel_ids, log_times, data, starts, ends, self._chunk_len, self._chunk_size, records, offsets, closes
        )
        sizes = ends - starts + RECORD_HEAD
        at = np.concatenate(([0], np.cumsum(sizes)))  # where each message's record starts in records
        bounds = [0, *closes[:n_closes].tolist()]
        if bounds[-1] != total:
            bounds.append(total)
        for j in range(len(bounds) - 1):
            a, b = bounds[j], bounds[j + 1]
            self._chunk.append(records[at[a] : at[b]].tobytes())
            self._chunk_len = int(offsets[b - 1] + sizes[b - 1])
            self._batches.append((channel_ids[a:b], log_times[a:b], offsets[a:b]))
            self._chunk_messages += b - a
            if j < n_closes:  # this message took the chunk past its size
                self.flush()

    def flush(self) -> None:
        """Close the open chunk (if it holds a message) and write it with its message indexes."""
        if self._chunk_messages == 0:
            return
        raw = b"".join(self._chunk)
        compressed = _ZSTD.compress(raw)
        channels, times, offsets = self._chunk_messages_in_order()
        start, end = int(times.min()), max(0, int(times.max()))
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
        offset = self._pos
        if self._batches:  # the compiler is loaded: the indexes packed at once
            out = np.empty(len(channels) * 31, dtype=np.uint8)  # at most one record per message
            ids = np.empty(len(channels), dtype=np.int64)
            counts = np.empty(len(channels), dtype=np.int64)
            as_int = [a.astype(np.int64, copy=False) for a in (channels, times, offsets)]
            k = indexer()(*as_int, out, ids, counts)
            for channel_id, count in zip(ids[:k].tolist(), counts[:k].tolist(), strict=True):
                index_offsets[channel_id] = offset
                offset += 15 + 16 * count
                self._channel_counts[channel_id] += count
            indexes = out[: offset - self._pos].tobytes()
        else:
            parts = []
            seen, first = np.unique(channels, return_index=True)
            for channel_id in seen[np.argsort(first)].tolist():  # channels in the order they first appear
                mine = channels == channel_id
                body = message_index(channel_id, times[mine], offsets[mine])
                index_offsets[channel_id] = offset
                offset += len(body)
                parts.append(body)
                self._channel_counts[channel_id] += int(np.count_nonzero(mine))
            indexes = b"".join(parts)
        self._message_count += self._chunk_messages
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
        self._one = ([], [], [])
        self._batches = []
        self._chunk_messages = 0

    def _chunk_messages_in_order(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Channel, log time and offset of every message of the open chunk, in chunk order."""
        one_channels, one_times, one_offsets = self._one
        parts = [*self._batches]
        if one_channels:
            parts.append((np.array(one_channels), np.array(one_times), np.array(one_offsets)))
        if len(parts) == 1:
            return parts[0]
        channels, times, offsets = (np.concatenate([p[k] for p in parts]) for k in range(3))
        order = np.argsort(offsets, kind="stable")  # offsets are distinct: the messages' order
        return channels[order], times[order], offsets[order]

    def finish(self) -> None:
        """Close the data section and write the summary section, footer and closing magic."""
        self.flush()
        self._emit(self._record(DataEnd(data_section_crc=self._crc)))
        summary_start = self._pos
        statistics = Statistics(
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
        # the summary's groups, each its records packed (schemas and channels were packed already)
        groups: list[tuple[Opcode, list[bytes]]] = [
            (Opcode.SCHEMA, self._schemas),
            (Opcode.CHANNEL, self._channels),
            (Opcode.STATISTICS, [self._record(statistics)]),
            (Opcode.CHUNK_INDEX, [self._record(r) for r in self._chunk_indexes]),
            (Opcode.ATTACHMENT_INDEX, [self._record(r) for r in self._attachment_indexes]),
            (Opcode.METADATA_INDEX, [self._record(r) for r in self._metadata_indexes]),
        ]
        summary_parts: list[bytes] = []
        offsets: list[SummaryOffset] = []
        position = summary_start
        for opcode, records in groups:
            if not records:
                continue
            body = b"".join(records)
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
