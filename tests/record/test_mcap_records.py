"""Every MCAP record Groundhog's writer serialises at once (record.episode.container.records) is the
bytes `mcap`'s own `Record.write` makes."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st
from mcap.data_stream import RecordBuilder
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

from record.episode.container.records import pack

u8, u16, u32, u64 = (st.integers(0, 2**b - 1) for b in (8, 16, 32, 64))
text = st.text(max_size=20)
blob = st.binary(max_size=64)
strings = st.dictionaries(text, text, max_size=4)
ids = st.dictionaries(u16, u64, max_size=4)

RECORDS = st.one_of(
    st.builds(Header, profile=text, library=text),
    st.builds(Metadata, name=text, metadata=strings),
    st.builds(Attachment, log_time=u64, create_time=u64, name=text, media_type=text, data=blob),
    st.builds(Schema, id=u16, name=text, encoding=text, data=blob),
    st.builds(Channel, id=u16, schema_id=u16, topic=text, message_encoding=text, metadata=strings),
    st.builds(
        Chunk,
        message_start_time=u64,
        message_end_time=u64,
        uncompressed_size=u64,
        uncompressed_crc=u32,
        compression=text,
        data=blob,
    ),
    st.builds(DataEnd, data_section_crc=u32),
    st.builds(
        Statistics,
        message_count=u64,
        schema_count=u16,
        channel_count=u32,
        attachment_count=u32,
        metadata_count=u32,
        chunk_count=u32,
        message_start_time=u64,
        message_end_time=u64,
        channel_message_counts=ids,
    ),
    st.builds(
        ChunkIndex,
        message_start_time=u64,
        message_end_time=u64,
        chunk_start_offset=u64,
        chunk_length=u64,
        message_index_offsets=ids,
        message_index_length=u64,
        compression=text,
        compressed_size=u64,
        uncompressed_size=u64,
    ),
    st.builds(
        AttachmentIndex,
        offset=u64,
        length=u64,
        log_time=u64,
        create_time=u64,
        data_size=u64,
        name=text,
        media_type=text,
    ),
    st.builds(MetadataIndex, offset=u64, length=u64, name=text),
    st.builds(SummaryOffset, group_opcode=u8, group_start=u64, group_length=u64),
    st.builds(Footer, summary_start=u64, summary_offset_start=u64, summary_crc=u32),
)


@given(RECORDS)
def test_a_record_packed_at_once_is_what_mcap_writes(record):
    builder = RecordBuilder()
    record.write(builder)
    assert pack(record) == builder.end()
