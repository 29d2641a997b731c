"""The message records of an MCAP chunk and their message indexes, packed at once by compiled code
(:func:`packer`, :func:`indexer`: a file whose messages come in batches) — the bytes
:meth:`~record.episode.container.McapFile.add_message` makes one message at a time (publish time =
log time, sequence 0, integers little-endian); the tests hold them to it."""

from __future__ import annotations

import struct

import numpy as np
from mcap.opcode import Opcode

__all__ = ["RECORD_HEAD", "indexer", "message_index", "packer"]

RECORD_HEAD = 31  # opcode, record length, channel, sequence, log time, publish time


def _pack_messages(channel_ids, log_times, data, starts, ends, chunk_len, chunk_size, out, offsets, closes) -> int:
    """Message records (publish time = log time, sequence 0) of every message, one after another in
    ``out``, integers little-endian; ``offsets[m]``: where message m's record starts in its chunk,
    whose bytes are ``chunk_len`` before the first. A chunk closes after the message that takes it
    past ``chunk_size`` (as :meth:`McapFile.add_message` does): ``closes[j]`` counts the messages
    packed when chunk j closed. Returns how many chunks closed (the compiled form is :func:`packer`'s)."""
    pos = 0
    n_closes = 0
    for m in range(starts.shape[0]):
        size = ends[m] - starts[m]
        offsets[m] = chunk_len
        out[pos] = 0x05  # MESSAGE
        fields = (22 + size, channel_ids[m], 0, log_times[m], log_times[m])
        widths = (8, 2, 4, 8, 8)
        pos += 1
        for f in range(5):
            value = fields[f]
            for k in range(widths[f]):
                out[pos + k] = (value >> (8 * k)) & 0xFF
            pos += widths[f]
        out[pos : pos + size] = data[starts[m] : ends[m]]  # one block copy (a byte loop took 2.5× as long)
        pos += size
        chunk_len += RECORD_HEAD + size
        if chunk_len > chunk_size:
            closes[n_closes] = m + 1
            n_closes += 1
            chunk_len = 0
    return n_closes


_COMPILED: list = []


def packer():  # -> the compiled _pack_messages
    """:func:`_pack_messages` compiled (on first use: reading episodes never loads the compiler)."""
    if not _COMPILED:
        from policies import njit

        _COMPILED.append(njit(_pack_messages))
    return _COMPILED[0]


def _index_messages(channels, times, offsets, out, ids, counts) -> int:
    """The MessageIndex records of a chunk's messages (channel, log time, offset in the chunk, in
    chunk order) packed one after another in ``out`` — one per channel, in the order the channels
    first appear, each listing its messages in order (the bytes :func:`message_index` makes for
    each) — the channels in ``ids`` and their message counts in ``counts``; returns how many
    channels (the records' total length is ``sum(15 + 16 * counts)``; the compiled form is
    :func:`indexer`'s)."""
    n = channels.shape[0]
    k = 0
    for m in range(n):
        j = 0
        while j < k and ids[j] != channels[m]:
            j += 1
        if j == k:
            ids[k] = channels[m]
            counts[k] = 0
            k += 1
        counts[j] += 1
    pos = 0
    for j in range(k):
        c, cnt = ids[j], counts[j]
        out[pos] = 0x07  # MESSAGE_INDEX
        fields = (6 + 16 * cnt, c, 16 * cnt)
        widths = (8, 2, 4)
        pos += 1
        for f in range(3):
            for b in range(widths[f]):
                out[pos + b] = (fields[f] >> (8 * b)) & 0xFF
            pos += widths[f]
        for m in range(n):
            if channels[m] == c:
                for b in range(8):
                    out[pos + b] = (times[m] >> (8 * b)) & 0xFF
                for b in range(8):
                    out[pos + 8 + b] = (offsets[m] >> (8 * b)) & 0xFF
                pos += 16
    return k


def indexer():  # -> the compiled _index_messages
    """:func:`_index_messages` compiled (on first use, by a file whose messages came in batches:
    the compiler is loaded then already)."""
    if len(_COMPILED) < 2:
        from policies import njit

        packer()
        _COMPILED.append(njit(_index_messages))
    return _COMPILED[1]


def message_index(channel_id: int, times: np.ndarray, offsets: np.ndarray) -> bytes:
    """A MessageIndex record (same bytes as ``mcap.records.MessageIndex.write``, packed at once)."""
    n = len(times)
    flat = np.empty(2 * n, dtype="<u8")
    flat[0::2] = times
    flat[1::2] = offsets
    return struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 6 + 16 * n, channel_id, 16 * n) + flat.tobytes()
