"""Messages added to an MCAP file in batches give the same bytes as added one by one."""

from __future__ import annotations

import io
from itertools import pairwise

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from record.episode.container import McapFile


@given(
    messages=st.lists(st.tuples(st.integers(1, 3), st.integers(0, 50), st.binary(max_size=300)), max_size=60),
    cuts=st.lists(st.integers(0, 60), max_size=5),
    chunk_size=st.sampled_from([64, 500, 4096, 32 * 1024, 256 * 1024]),
)
def test_batches_write_the_same_file(messages, cuts, chunk_size):

    def start() -> tuple[io.BytesIO, McapFile]:
        out = io.BytesIO()
        f = McapFile(out, library="test", chunk_size=chunk_size)
        f.start()
        for c in (1, 2, 3):
            f.register_schema(name=f"s{c}", encoding="jsonschema", data=b"{}")
            f.register_channel(topic=f"/t{c}", message_encoding="json", schema_id=c)
        return out, f

    one_out, one = start()
    for channel, t, data in messages:
        one.add_message(channel, t, data)
    one.finish()

    many_out, many = start()
    data = np.frombuffer(b"".join(m[2] for m in messages) or b" ", dtype=np.uint8)
    ends = np.cumsum([len(m[2]) for m in messages]).astype(np.int64)
    starts = np.concatenate(([0], ends[:-1])).astype(np.int64) if len(messages) else ends
    channels = np.array([m[0] for m in messages], dtype=np.int64)
    times = np.array([m[1] for m in messages], dtype=np.int64)
    bounds = sorted({0, len(messages), *(c for c in cuts if c <= len(messages))})
    for k, (a, b) in enumerate(pairwise(bounds)):
        if k % 2:  # batches and single messages mixed in one chunk: the indexes keep the file's order
            for channel, t, payload in messages[a:b]:
                many.add_message(channel, t, payload)
        else:
            many.add_messages(channels[a:b], times[a:b], data, starts[a:b], ends[a:b])
    many.finish()
    assert many_out.getvalue() == one_out.getvalue()
