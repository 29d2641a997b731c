"""The scanner's message list reads the same whichever way its messages came in: appended as tuples
(the Python walk) or as spans of decompressed chunks (the compiled walk) — every message, every
topic's payloads and times, the spans the /step parser reads — and lets sparse chunks go."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from record.episode.container.message_list import MessageList

_CHANNEL = st.integers(0, 5)
_TIME = st.integers(0, 2**64 - 1)
_PAYLOAD = st.binary(min_size=0, max_size=12)
#: A segment: either messages appended one by one, or a chunk's worth found as spans.
_SEGMENT = st.tuples(st.booleans(), st.lists(st.tuples(_CHANNEL, _TIME, _PAYLOAD), max_size=6))


def _build(segments, *, filler: int = 0) -> tuple[MessageList, list[tuple[int, int, bytes]]]:
    """The list and what it must read as; a block's chunk bytes hold ``filler`` bytes of messages
    left out before each kept payload."""
    ml, expected = MessageList(), []
    for as_rows, messages in segments:
        expected.extend(messages)
        if not as_rows:
            for m in messages:
                ml.append(m)
            continue
        raw, rows = b"", []
        for channel, time, payload in messages:
            raw += b"\xff" * filler
            rows.append((channel, np.uint64(time).view(np.int64), len(raw), len(raw) + len(payload)))
            raw += payload
        ml.add_rows(raw, np.array(rows, dtype=np.int64).reshape(-1, 4))
    return ml, expected


@settings(max_examples=200, deadline=None)
@given(st.lists(_SEGMENT, max_size=5), st.sets(_CHANNEL, max_size=3), st.sampled_from([0, 64]))
def test_reads_as_the_tuples_it_holds(segments, channels, filler):
    ml, expected = _build(segments, filler=filler)
    assert len(ml) == len(expected)
    assert ml.channels().tolist() == [c for c, _t, _d in expected]
    assert ml.log_times().tolist() == [t for _c, t, _d in expected]
    first: dict[int, int] = {}
    for k, (c, _t, _d) in enumerate(expected):
        first.setdefault(c, k)
    assert ml.first_indexes() == first
    picked = [m for m in expected if m[0] in channels]
    assert ml.payloads(channels) == [d for _c, _t, d in picked]
    assert ml.times(channels).tolist() == [t for _c, t, _d in picked]
    data, starts, ends = ml.spans(channels)
    assert [bytes(data[a:b]) for a, b in zip(starts, ends, strict=True)] == [d for _c, _t, d in picked]
    ml.settle()  # whatever it lets go, it reads the same
    assert list(ml) == expected
    assert ml == expected
    if expected:
        assert ml[len(expected) - 1] == expected[-1]


def test_spans_lie_in_the_chunks_without_a_copy():
    raw = b"abcdefgh"
    ml = MessageList()
    ml.add_rows(raw, np.array([[1, 10, 0, 3], [2, 10, 3, 5], [1, 20, 5, 8]], dtype=np.int64))
    data, starts, ends = ml.spans({1})
    assert np.shares_memory(data, np.frombuffer(raw, dtype=np.uint8))
    assert (starts.tolist(), ends.tolist()) == ([0, 5], [3, 8])


def test_a_chunk_mostly_left_out_is_let_go():
    dense, sparse = b"x" * 100, b"y" * 100
    ml = MessageList()
    ml.add_rows(dense, np.array([[1, 0, 0, 90]], dtype=np.int64))
    ml.add_rows(sparse, np.array([[2, 0, 0, 10]], dtype=np.int64))
    ml.settle()
    held = [s.raw for s in ml._segments if hasattr(s, "raw")]
    assert held == [dense]  # the sparse chunk's one payload was cut out, the chunk let go
    assert list(ml) == [(1, 0, b"x" * 90), (2, 0, b"y" * 10)]
