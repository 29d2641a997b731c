"""Strict about content, liberal about the container: an episode rewritten by the `mcap` library
holds the same data and validates and analyses like the original; a file whose CRCs were zeroed
does not validate."""

from __future__ import annotations

import io
import shutil
import struct
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from analyze.tables.export import export_arm
from record.config import load_study
from record.episode import StudyLayout, check_episode, read_episode
from record.errors import EpisodeError
from record.run import record_study
from tests.conftest import STUDIES


def rewrite(src: Path, dst: Path, *, compression: CompressionType, chunk_size: int, summary_first: bool) -> None:
    """Copy every record of ``src`` into ``dst`` with the `mcap` library's writer."""
    with open(src, "rb") as f:
        reader = make_reader(f)
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        attachments = [(a.name, a.media_type, a.data) for a in reader.iter_attachments()]
        messages = list(reader.iter_messages(log_time_order=False))
    out = io.BytesIO()
    writer = Writer(out, compression=compression, chunk_size=chunk_size)
    writer.start(profile="", library="rewritten by the mcap library")
    writer.add_metadata("episode", metadata["episode"])
    for name, media, data in attachments:
        writer.add_attachment(create_time=0, log_time=0, name=name, media_type=media, data=data)
    if summary_first:
        writer.add_metadata("summary", metadata["summary"])
    schemas: dict[int, int] = {}
    channels: dict[int, int] = {}
    for schema, channel, message in messages:
        if schema.id not in schemas:
            schemas[schema.id] = writer.register_schema(schema.name, schema.encoding, schema.data)
        if channel.id not in channels:
            channels[channel.id] = writer.register_channel(channel.topic, channel.message_encoding,
                                                           schemas[schema.id], dict(channel.metadata))  # fmt: skip
        writer.add_message(channels[channel.id], message.log_time, message.data, message.publish_time,
                           message.sequence)  # fmt: skip
    if not summary_first:
        writer.add_metadata("summary", metadata["summary"])
    writer.finish()
    dst.write_bytes(out.getvalue())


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
    record_study(study, out=out, trials=3, arms=[study.arms[0].name], workers=1, progress=False)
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
        rewrite(src, dst, **VARIANTS[variant])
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
