"""The compiled walk of a file's chunks reads what the scanner's Python walk reads — the same
messages, records and CRC notes of every file, and the same error, word for word, of every
damaged one (the chunk's CRC made right again, so the damage reaches the walk)."""

from __future__ import annotations

import struct
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.writer import CompressionType

from record.config import load_study
from record.episode import StudyLayout, read_episode
from record.episode.container import scan
from record.episode.container.mcap_scan import MAGIC
from record.run import RunOptions, record_study
from tests.conftest import STUDIES
from tests.support.forgery import forge

_CONTAINERS = {
    "groundhog": None,  # as record wrote it
    "lz4": dict(compression=CompressionType.LZ4, chunk_size=1 << 20),
    "small-chunks": dict(compression=CompressionType.ZSTD, chunk_size=2048),
    "decompressed": dict(compression=CompressionType.NONE, chunk_size=4096),
    "summary-first": dict(compression=CompressionType.ZSTD, chunk_size=4096, summary_first=True),
}


@pytest.fixture(scope="module")
def episodes(tmp_path_factory) -> dict[str, bytes]:
    study = load_study(STUDIES / "swarm-map-d.toml")
    out = tmp_path_factory.mktemp("walk")
    record_study(study, out=out, trials=1, arms=[study.arms[0].name], run=RunOptions(workers=1, progress=False))
    src = next(StudyLayout.of(out, study.name).arm_dir(study.arms[0].name).glob("*.mcap"))
    files = {}
    for name, variant in _CONTAINERS.items():
        path = src if variant is None else forge(src, out / f"{name}.mcap", **variant)
        files[name] = Path(path).read_bytes()
    return files


def _same_scan(data: bytes, topics: frozenset[str] | None = None) -> None:
    python, compiled = scan(data, topics=topics), scan(data, topics=topics, compiled=True)
    assert compiled.error == python.error
    assert compiled.messages == python.messages
    assert compiled.records == python.records
    assert compiled.missing_crcs == python.missing_crcs
    assert (compiled.header, compiled.data_end, compiled.footer) == (python.header, python.data_end, python.footer)


@pytest.mark.parametrize("container", sorted(_CONTAINERS))
@pytest.mark.parametrize("topics", [None, frozenset({"/step", "/events"}), frozenset({"/interactions"})])
def test_every_container_reads_the_same(episodes, container, topics):
    _same_scan(episodes[container], topics)
    assert scan(episodes[container], compiled=True).error is None


def test_the_compiled_reader_gives_the_same_episode(episodes, tmp_path):
    path = tmp_path / "e.mcap"
    path.write_bytes(episodes["small-chunks"])
    python, compiled = read_episode(path), read_episode(path, compiled=True)
    assert compiled.raw == python.raw and compiled.summary == python.summary and compiled.topics == python.topics


def _chunks(data: bytes) -> list[tuple[int, int, int]]:
    """Each uncompressed chunk's record position, the start and the end of its records."""
    out, pos = [], len(MAGIC)
    while pos + 9 <= len(data):
        opcode, length = struct.unpack_from("<BQ", data, pos)
        if opcode == 0x06:
            (clen,) = struct.unpack_from("<I", data, pos + 9 + 28)
            at = pos + 9 + 32 + clen
            (n,) = struct.unpack_from("<Q", data, at)
            out.append((pos, at + 8, at + 8 + n))
        if opcode == 0x0F:
            break
        pos += 9 + length
    return out


def _headers(data: bytes, start: int, end: int) -> list[int]:
    """The offsets of the record headers inside the chunk records ``data[start:end]``."""
    out, pos = [], start
    while pos + 9 <= end:
        out.append(pos - start)
        pos += 9 + struct.unpack_from("<Q", data, pos + 1)[0]
    return out


def _damaged(data: bytes, chunk: int, offset: int, value: bytes, *, header: int | None = None) -> bytes:
    """``value`` written at ``offset`` of the records of uncompressed chunk ``chunk`` (with ``header``:
    at ``offset`` bytes into that record's header, 31 bytes for a message), the chunk's CRC made
    right again (and the data section's dropped), so only the walk can see the damage."""
    import zlib

    out = bytearray(data)
    pos, start, end = _chunks(data)[chunk % len(_chunks(data))]
    if header is not None:
        headers = _headers(data, start, end)
        offset = headers[header % len(headers)] + offset % 31
    at = start + offset % (end - start)
    out[at : at + len(value)] = value[: max(0, end - at)]
    struct.pack_into("<I", out, pos + 9 + 24, zlib.crc32(bytes(out[start:end])))
    data_end = bytes(out).rindex(b"\x0f\x04\x00\x00\x00\x00\x00\x00\x00")
    struct.pack_into("<I", out, data_end + 9, 0)
    return bytes(out)


_values = st.one_of(
    st.binary(min_size=1, max_size=9),
    st.sampled_from([b"\x05", b"\x03", b"\x04", b"\x01", b"\x00", b"\xff" * 8, b"\x80" * 8]),
    st.integers(0, 2**64 - 1).map(lambda v: v.to_bytes(8, "little")),
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    chunk=st.integers(0, 1000),
    offset=st.integers(0, 10**7),
    value=_values,
    header=st.none() | st.integers(0, 1000),
    some=st.booleans(),
)
def test_a_damaged_chunk_fails_the_same_way(episodes, chunk, offset, value, header, some):
    data = _damaged(episodes["decompressed"], chunk, offset, value, header=header)
    _same_scan(data, frozenset({"/step"}) if some else None)


def test_a_log_time_past_2_63_reads_unsigned(episodes):
    """int64 cannot hold it: the compiled walk reads it back unsigned, as the Python walk does."""
    data = episodes["decompressed"]
    _pos, start, _end = _chunks(data)[0]
    raw = data[start:]
    at = raw.index(b"\x05")  # the first message record of the chunk (after its schemas and channels)
    while struct.unpack_from("<Q", raw, at + 1)[0] > 10**6:  # not a message header: look further
        at = raw.index(b"\x05", at + 1)
    huge = (2**63 + 7).to_bytes(8, "little")
    damaged = _damaged(data, 0, at + 15, huge + huge)  # log time and publish time
    python, compiled = scan(damaged), scan(damaged, compiled=True)
    assert any(t == 2**63 + 7 for _c, t, _d in python.messages)
    assert compiled.messages == python.messages and compiled.error == python.error
