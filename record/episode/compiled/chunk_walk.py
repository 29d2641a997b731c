"""The records of decompressed MCAP chunks, found by compiled code (the conversion's fast path).

A 300-step swarm episode holds about a thousand messages in some twenty chunks; walking their
record headers one ``struct.unpack_from`` at a time in Python costs more than decompressing the
chunks. :func:`walk_chunks` does the same walk as the scanner's Python loop
(:func:`record.episode.container.mcap_scan.scan`) and makes the same decisions — a message that
overruns its chunk, a message whose publish time is not its log time, a record cut short or of an
opcode a chunk may not hold are refused with the same reasons — but finds every message's channel,
log time and payload span in one compiled pass over all of a file's chunks, and hands them over as
such (:class:`record.episode.container.message_list.MessageList`): no payload is cut out of the
chunks until someone asks for it.
Schema and channel records (rare inside a chunk) are handed back to the scanner, which parses them
and resumes the walk after them: a channel declared mid-chunk is known to the messages after it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from policies import njit

if TYPE_CHECKING:
    from ..container.message_list import MessageList

__all__ = ["ChunkDefect", "walk_chunks"]

_MESSAGE, _SCHEMA, _CHANNEL = 0x05, 0x03, 0x04
#: What :func:`_walk` stopped at (its last result).
_END, _RECORD, _OVERRUN, _TIMES, _SHORT, _RECORD_OVERRUN, _OPCODE = 0, 1, 2, 3, 4, 5, 6


@njit
def _u64(raw, pos) -> int:
    value = 0
    for k in range(7, -1, -1):
        value = (value << 8) | raw[pos + k]
    return value


@njit
def _walk(raw, ends, chunk, pos, skip, out) -> tuple[int, int, int, int]:
    """Messages from chunk ``chunk`` at ``pos`` on (chunk ``k`` of the concatenated ``raw`` ends at
    ``ends[k]``; a record never runs from one into the next) into rows of ``out`` (channel, log
    time, payload start, payload end; those on channels ``skip`` marks are passed over) until the
    last chunk ends or a record that is not a message: ``(rows, chunk, position, what stopped the
    walk)``. At a schema or channel record the position is the record's, at a defect the position of
    the record that has it."""
    n = 0
    while chunk < ends.shape[0]:
        end = ends[chunk]
        while pos < end:
            if raw[pos] == _MESSAGE and pos + 31 <= end:
                length = _u64(raw, pos + 1)
                if length < 22 or length > end - pos - 9:  # (a length past 2**63 reads as negative)
                    return n, chunk, pos, _OVERRUN
                channel = np.int64(raw[pos + 9]) | (np.int64(raw[pos + 10]) << 8)
                log_time = _u64(raw, pos + 15)
                if _u64(raw, pos + 23) != log_time:
                    return n, chunk, pos, _TIMES
                stop = pos + 9 + length
                if not skip[channel]:
                    out[n, 0] = channel
                    out[n, 1] = log_time
                    out[n, 2] = pos + 31
                    out[n, 3] = stop
                    n += 1
                pos = stop
                continue
            if pos + 9 > end:
                return n, chunk, pos, _SHORT
            length = _u64(raw, pos + 1)
            if length < 0 or length > end - pos - 9:
                return n, chunk, pos, _RECORD_OVERRUN
            if raw[pos] == _SCHEMA or raw[pos] == _CHANNEL:
                return n, chunk, pos, _RECORD
            return n, chunk, pos, _OPCODE
        chunk += 1
    return n, chunk, pos, _END


class ChunkDefect(Exception):
    """A defect inside a chunk: ``position`` is the file position of the chunk's record, ``cause``
    what the scanner's Python walk would have raised there."""

    def __init__(self, position: int, cause: Exception) -> None:
        super().__init__(str(cause))
        self.position = position
        self.cause = cause


def walk_chunks(
    chunks: list[tuple[int, bytes]],
    skip: set[int],
    record: Callable[[bytes, int], int],
    messages: MessageList,
) -> None:
    """Add the kept messages of the decompressed ``chunks`` (each with the file position of its
    record), in order, to ``messages`` — as spans of the chunks' bytes, which it then holds, unless
    most of those bytes belong to messages left out (:meth:`MessageList.settle`); ``skip``: the
    channels whose messages are left out (``record(raw, position)`` may add to it: it is called for
    every schema or channel record, in order — the messages before it already added — with the
    chunks' concatenated bytes, and returns the position after it).

    Raises:
        ChunkDefect: the first defect, with the scanner's Python walk's reason, and the chunk.
    """
    raw = chunks[0][1] if len(chunks) == 1 else b"".join(r for _p, r in chunks)
    array = np.frombuffer(raw, dtype=np.uint8)
    ends = np.cumsum(np.array([len(r) for _p, r in chunks], dtype=np.int64))
    out = np.empty((len(raw) // 31 + 1, 4), dtype=np.int64)
    mask = np.zeros(65536, dtype=np.bool_)
    chunk, pos = 0, 0
    while True:
        mask[list(skip)] = True
        n, chunk, pos, status = _walk(array, ends, chunk, pos, mask, out)
        if n:
            messages.add_rows(raw, out[:n].copy())
        if status == _END:
            messages.settle()
            return
        if status == _RECORD:
            try:
                pos = record(raw, pos)
            except Exception as exc:
                raise ChunkDefect(chunks[chunk][0], exc) from None
            continue
        raise ChunkDefect(chunks[chunk][0], ValueError(_reason(raw, pos, status)))


def _reason(raw: bytes, pos: int, status: int) -> str:
    if status == _OVERRUN:
        return "a message inside a chunk overruns the chunk"
    if status == _TIMES:
        log_time = int.from_bytes(raw[pos + 15 : pos + 23], "little")
        publish_time = int.from_bytes(raw[pos + 23 : pos + 31], "little")
        return f"a message's publish time {publish_time} is not its log time {log_time}"
    if status == _SHORT:
        return "a record inside a chunk is cut short"
    if status == _RECORD_OVERRUN:
        return "a record inside a chunk overruns the chunk"
    return f"a record of opcode {raw[pos]:#04x} inside a chunk (only schemas, channels, messages)"
