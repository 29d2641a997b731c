"""Strict about content, liberal about the container: an episode rewritten by the `mcap` library
holds the same data and validates and analyses like the original; a file whose CRCs were zeroed
does not validate."""

from __future__ import annotations

import shutil
import struct
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType

from analyze.tables.export import export_arm
from record.config import load_study
from record.episode import StudyLayout, check_episode, read_episode
from record.errors import EpisodeError
from record.run import RunOptions, record_study
from tests.conftest import STUDIES
from tests.support.forgery import forge

VARIANTS = {
    "decompressed": dict(compression=CompressionType.NONE, chunk_size=1 << 20, summary_first=False),
    "lz4": dict(compression=CompressionType.LZ4, chunk_size=1 << 20, summary_first=False),
    "small-chunks": dict(compression=CompressionType.ZSTD, chunk_size=2048, summary_first=False),
    "summary-not-last": dict(compression=CompressionType.ZSTD, chunk_size=4096, summary_first=True),
}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    study = load_study(STUDIES / "swarm-map-d.toml")
    out = tmp_path_factory.mktemp("container")
    record_study(study, out=out, trials=3, arms=[study.arms[0].name], run=RunOptions(workers=1, progress=False))
    return out, study


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_a_rewritten_episode_validates_and_analyses_like_the_original(recorded, tmp_path, variant):
    out, study = recorded
    layout = StudyLayout.of(out, study.name)
    arm = study.arms[0].name
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    copied = StudyLayout.of(copy, study.name)
    shutil.rmtree(copied.tables, ignore_errors=True)
    for src in sorted(layout.arm_dir(arm).glob("*.mcap")):
        dst = copied.arm_dir(arm) / src.name
        forge(src, dst, **VARIANTS[variant])  # no change of content: only the container differs
        assert dst.read_bytes() != src.read_bytes()
        original, again = check_episode(src), check_episode(dst)
        assert [(m.topic, m.log_time, m.data) for m in again.raw] == [
            (m.topic, m.log_time, m.data) for m in original.raw
        ]
        assert again.summary == original.summary and again.info == original.info
        assert again.attachments == original.attachments
    export_arm(layout, arm, workers=1)
    export_arm(copied, arm, workers=1)
    for table in ("episodes", "steps"):
        a = pq.read_table(layout.table_dir(table, arm)).to_pylist()
        b = pq.read_table(copied.table_dir(table, arm)).to_pylist()
        assert len(a) == len(b) > 0
        differ = {k for ra, rb in zip(a, b, strict=True) for k in ra if ra[k] != rb[k]}
        assert differ <= {"file_sha256", "file_size", "size", "sha256"}, differ  # only the container's own facts


def _zero_crcs(path: Path) -> None:
    """Zero the first chunk's CRC and the data section's, as a forger who changed the chunk would."""
    data = bytearray(path.read_bytes())
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    offset = summary.chunk_indexes[0].chunk_start_offset
    struct.pack_into("<I", data, offset + 9 + 24, 0)  # opcode, length, start, end, size → CRC
    data_end = bytes(data).rindex(b"\x0f\x04\x00\x00\x00\x00\x00\x00\x00")  # DataEnd: opcode, length 4
    struct.pack_into("<I", data, data_end + 9, 0)
    path.write_bytes(bytes(data))


def test_a_zeroed_crc_does_not_validate(recorded, tmp_path):
    out, study = recorded
    src = sorted(StudyLayout.of(out, study.name).arm_dir(study.arms[0].name).glob("*.mcap"))[0]
    path = tmp_path / src.name
    shutil.copy(src, path)
    _zero_crcs(path)
    assert read_episode(path).missing_crcs  # readable, but its content was not checked
    with pytest.raises(EpisodeError, match="has no CRC"):
        check_episode(path)


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_reading_some_topics_keeps_exactly_their_messages(recorded, tmp_path, variant):
    out, study = recorded
    src = sorted(StudyLayout.of(out, study.name).arm_dir(study.arms[0].name).glob("*.mcap"))[0]
    path = forge(src, tmp_path / src.name, **VARIANTS[variant])
    whole = read_episode(path)
    wanted = ("/step", "/events")
    some = read_episode(path, topics=wanted)
    assert [(m.topic, m.log_time, m.data) for m in some.raw] == [
        (m.topic, m.log_time, m.data) for m in whole.raw if m.topic in wanted
    ]
    assert len(some.raw) < len(whole.raw) and some.topics == whole.topics and some.summary == whole.summary


def test_a_channel_declared_again_for_another_topic_is_refused(recorded, tmp_path):
    """Channel ids are the file's: one declared for /step and again for /events would let a reader
    of some topics and a reader of all of them disagree, so both refuse it."""
    out, study = recorded
    src = sorted(StudyLayout.of(out, study.name).arm_dir(study.arms[0].name).glob("*.mcap"))[0]
    path = forge(src, tmp_path / src.name, chunked=False)  # records straight in the data section
    data = bytearray(path.read_bytes())

    def channel_id_at(topic: str) -> int:  # the id field of the data section's record of ``topic``
        return bytes(data).index(struct.pack("<I", len(topic)) + topic.encode()) - 4

    step_id = struct.unpack_from("<H", data, channel_id_at("/step"))[0]
    struct.pack_into("<H", data, channel_id_at("/events"), step_id)
    path.write_bytes(bytes(data))
    for topics in (None, ("/events",)):
        with pytest.raises(EpisodeError, match=f"channel {step_id} is declared for /step and again for /events"):
            read_episode(path, topics=topics)
