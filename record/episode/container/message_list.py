"""The messages a scan found, as ``(channel id, log time, payload)`` in file order.

The scanner's Python walk appends each message as a tuple. The compiled chunk walk
(:mod:`record.episode.compiled.chunk_walk`) finds the messages of a file's decompressed chunks as
rows of numbers instead — channel, log time, and where the payload starts and ends in the chunks'
bytes — and :class:`MessageList` keeps them that way: a payload is cut out of the chunks only when
someone asks for it, and the ``/step`` parser reads its messages where they lie
(:meth:`MessageList.spans`). A 300-step swarm episode keeps some 460 messages; cutting each one out
and joining the ``/step`` ones again for the parser cost a sixth of converting it.

The chunks' bytes are held while the list lives. Where most of them belong to messages left out
(a reader that asked for one small topic), :meth:`MessageList.settle` cuts the kept payloads out at
once and lets the chunks go, so a reader never holds much more than what it kept.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np

__all__ = ["MessageList", "joined", "on_channels"]

Message = tuple[int, int, bytes]


@dataclass(frozen=True)
class _Block:
    """Messages found in ``raw``: ``rows`` of (channel, log time as stored — a time past 2**63 ns
    reads negative —, payload start, payload end)."""

    raw: bytes
    rows: np.ndarray

    def tuples(self) -> list[Message]:
        rows = self.rows
        times = rows[:, 1].view(np.uint64).tolist()
        raw = self.raw
        return [
            (c, t, raw[s:e]) for c, t, s, e in zip(rows[:, 0].tolist(), times, *rows[:, 2:].T.tolist(), strict=True)
        ]


def joined(payloads: list[bytes]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``payloads`` back to back as ``(bytes as uint8, starts, ends)``: the spans of copied messages."""
    lengths = np.array(list(map(len, payloads)), dtype=np.int64)
    ends = np.cumsum(lengths)
    return np.frombuffer(b"".join(payloads) or b" ", dtype=np.uint8), ends - lengths, ends


def on_channels(channel_ids: np.ndarray, channels: set[int]) -> np.ndarray:
    """Which of ``channel_ids`` are in ``channels`` (a topic has one channel: one comparison)."""
    if len(channels) == 1:
        return channel_ids == next(iter(channels))
    return np.isin(channel_ids, list(channels))


class MessageList:
    """A file's messages in order: a sequence of ``(channel id, log time, payload)`` whose payloads
    found by the compiled walk stay in their chunks until asked for."""

    __slots__ = ("_length", "_segments")

    def __init__(self, messages: Iterable[Message] = ()) -> None:
        self._segments: list[list[Message] | _Block] = []
        self._length = 0
        for m in messages:
            self.append(m)

    # -- building ---------------------------------------------------------------------------------

    def append(self, message: Message) -> None:
        if not self._segments or isinstance(self._segments[-1], _Block):
            self._segments.append([])
        tail = self._segments[-1]
        assert isinstance(tail, list)
        tail.append(message)
        self._length += 1

    def add_rows(self, raw: bytes, rows: np.ndarray) -> None:
        """Messages whose payloads are ``raw[start:end]``: ``rows`` (int64, n × 4) of channel, log
        time (its 64 bits as stored), payload start and end."""
        if rows.shape[0]:
            self._segments.append(_Block(raw, rows))
            self._length += rows.shape[0]

    def settle(self) -> None:
        """Cut out the payloads of the chunks most of whose bytes belong to no kept message (and so
        let those chunks go)."""
        kept: dict[int, int] = {}
        for s in self._segments:
            if isinstance(s, _Block):
                kept[id(s.raw)] = kept.get(id(s.raw), 0) + int((s.rows[:, 3] - s.rows[:, 2]).sum())
        sparse = {id(s.raw) for s in self._segments if isinstance(s, _Block) and 2 * kept[id(s.raw)] < len(s.raw)}
        if sparse:
            self._segments = [
                s.tuples() if isinstance(s, _Block) and id(s.raw) in sparse else s for s in self._segments
            ]

    # -- reading ----------------------------------------------------------------------------------

    def __len__(self) -> int:
        return self._length

    def _tuples(self) -> list[Message]:
        """Every message as a tuple, cut out once (the list then holds them instead of the chunks)."""
        if len(self._segments) != 1 or isinstance(self._segments[0], _Block):
            every: list[Message] = []
            for s in self._segments:
                every.extend(s.tuples() if isinstance(s, _Block) else s)
            self._segments = [every] if every else []
        return self._segments[0] if self._segments else []  # type: ignore[return-value]

    def __iter__(self) -> Iterator[Message]:
        return iter(self._tuples())

    def __getitem__(self, k: int) -> Message:
        return self._tuples()[k]

    def __eq__(self, other: object) -> bool:
        if isinstance(other, MessageList):
            return self._tuples() == other._tuples()
        if isinstance(other, list):
            return self._tuples() == other
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]  # mutable, like a list

    def __repr__(self) -> str:
        return f"MessageList({len(self)} messages)"

    def channels(self) -> np.ndarray:
        """Every message's channel id (int64), in order."""
        return self._column(0, np.int64)

    def log_times(self) -> np.ndarray:
        """Every message's log time (uint64, nanoseconds), in order."""
        return self._column(1, np.uint64)

    def _column(self, k: int, dtype: type) -> np.ndarray:
        parts = []
        for s in self._segments:
            if isinstance(s, _Block):
                parts.append(s.rows[:, k].view(dtype) if dtype is np.uint64 else s.rows[:, k])
            else:
                parts.append(np.fromiter((m[k] for m in s), dtype=dtype, count=len(s)))
        return np.concatenate(parts) if parts else np.zeros(0, dtype=dtype)

    def first_indexes(self) -> dict[int, int]:
        """Each channel that has a message → the position of its first one."""
        channels, first = np.unique(self.channels(), return_index=True)
        return dict(zip(channels.tolist(), first.tolist(), strict=True))

    def payloads(self, channels: set[int]) -> list[bytes]:
        """The payloads of the messages on ``channels``, in order."""
        out: list[bytes] = []
        for s in self._segments:
            if isinstance(s, _Block):
                rows = s.rows[on_channels(s.rows[:, 0], channels)]
                raw = s.raw
                out.extend([raw[a:b] for a, b in rows[:, 2:].tolist()])
            else:
                out.extend([d for c, _t, d in s if c in channels])
        return out

    def times(self, channels: set[int]) -> np.ndarray:
        """The log times (uint64) of the messages on ``channels``, in order."""
        return self.log_times()[on_channels(self.channels(), channels)]

    def spans(self, channels: set[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The payloads of the messages on ``channels`` as ``(bytes as uint8, starts, ends)``: where
        they lie in their chunks when all of them lie in the same chunks' bytes, else joined."""
        picked = []
        for s in self._segments:
            if isinstance(s, _Block):
                rows = s.rows[on_channels(s.rows[:, 0], channels)]
                if rows.shape[0]:
                    picked.append((s.raw, rows))
            elif any(c in channels for c, _t, _d in s):
                picked = []
                break
        else:
            if picked and all(raw is picked[0][0] for raw, _r in picked):
                rows = np.concatenate([r for _raw, r in picked]) if len(picked) > 1 else picked[0][1]
                return np.frombuffer(picked[0][0], dtype=np.uint8), rows[:, 2].copy(), rows[:, 3].copy()
        return joined(self.payloads(channels))
