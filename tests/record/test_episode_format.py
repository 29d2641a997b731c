"""Episode format v1: writing, strict reading, validation and salvage."""

from __future__ import annotations

import json

import msgspec
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader

from record.episode import (
    TOPICS,
    AgentStep,
    EpisodeInfo,
    EpisodeSummary,
    EpisodeWriter,
    Step,
    check_episode,
    decode_metadata,
    encode_metadata,
    json_schema,
    read_episode,
    salvage_episode,
    salvage_to_episode,
)
from record.errors import EpisodeError, IncompleteEpisodeError, UnsupportedFormatError
from tests.support.episodes import info, steps, write_episode

agent_steps = st.builds(
    AgentStep,
    id=st.integers(0, 1000),
    x=st.integers(0, 100),
    y=st.integers(0, 100),
    has_food=st.booleans(),
    battery=st.integers(0, 100),
    heading=st.integers(0, 8),
    task=st.none() | st.text(max_size=20),
    action=st.integers(0, 10),
    reward=st.integers(-10000, 100),
    virtual=st.booleans(),
)


@settings(suppress_health_check=[HealthCheck.function_scoped_fixture], max_examples=30)
@given(st.lists(st.lists(agent_steps, min_size=1, max_size=4), min_size=1, max_size=30))
def test_round_trip_of_any_steps(tmp_path, agents_per_step):
    """Any sequence of valid /step messages comes back equal after write → read."""
    msgs = [Step(step=t, agents=a) for t, a in enumerate(agents_per_step)]
    path = tmp_path / f"ep-{abs(hash(str(msgs))) % 10**9}.mcap"
    ep_info = info(steps=len(msgs), agents=len(msgs[0].agents))
    with EpisodeWriter(
        path,
        ep_info,
        attachments={"scenario.toml": ("application/toml", b""), "map.txt": ("text/plain", b"H\n")},
        chunk_size=512,
    ) as w:
        for m in msgs:
            w.write("/step", m, m.step)
        summary = EpisodeSummary(
            format="groundhog.summary/1", steps_run=len(msgs), agents=[], U_total=0.0, food_delivered_total=0
        )
        w.finish(summary)
    ep = read_episode(path)
    assert ep.steps() == msgs
    assert [m for _, _, m in ep.messages()] == msgs
    assert ep.info == ep_info and ep.summary == summary


@given(
    st.builds(
        EpisodeInfo,
        format=st.just("groundhog.episode/1"),
        episode_id=st.text(min_size=1),
        study=st.text(),
        arm=st.text(),
        group=st.text(),
        column=st.text(),
        world=st.text(),
        policy=st.text(),
        true_model=st.text(),
        trial=st.integers(0, 10**6),
        seed_entropy=st.integers(0, 2**63 - 1),
        spawn_key=st.lists(st.integers(0, 1000), max_size=3),
        steps=st.integers(0, 10**6),
        agents=st.integers(0, 100),
        code_version=st.text(),
        scenario_sha256=st.text(),
        replayed=st.lists(st.text(), max_size=3),
    )
)
def test_metadata_round_trip(record):
    assert decode_metadata(EpisodeInfo, encode_metadata(record), record_name="episode") == record


def test_file_layout(tmp_path):
    """Record order, schemas from the declarations, zstd chunks, indexes and simulated time."""
    path = write_episode(tmp_path / "e.mcap", n=12)
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == 12 + 6
        assert {c.topic for c in summary.channels.values()} == {"/step", "/events"}
        for schema in summary.schemas.values():
            assert schema.encoding == "jsonschema"
            topic = next(t for t, (name, _) in TOPICS.items() if name == schema.name)
            assert schema.data == json_schema(TOPICS[topic][1], title=schema.name)
        assert all(ci.compression == "zstd" for ci in summary.chunk_indexes)
        assert [m.name for m in reader.iter_metadata()] == ["episode", "summary"]
        assert [a.name for a in reader.iter_attachments()] == ["scenario.toml", "map.txt"]
        times = [m.log_time for _, c, m in reader.iter_messages(topics=["/step"])]
        assert times == [t * 1_000_000_000 for t in range(12)]
    data = path.read_bytes()
    # episode is the first record after the header; summary the last record of the data section
    assert data.index(b"episode") < data.index(b"scenario.toml") < data.index(b"summary")


def test_schemas_forbid_unknown_fields():
    schema = json.loads(json_schema(Step))
    assert schema["$defs"]["AgentStep"]["additionalProperties"] is False
    with pytest.raises(msgspec.ValidationError, match="unknown field"):
        msgspec.json.decode(b'{"step":0,"agents":[],"extra":1}', type=Step)


def test_writer_refuses_a_wrong_type_and_unknown_topics(tmp_path):
    with EpisodeWriter(tmp_path / "w.mcap", info(), attachments={}) as w:
        with pytest.raises(TypeError, match=r"carries groundhog\.foraging\.Step/1"):
            w.write("/step", steps(1)[0].agents[0], 0)
        with pytest.raises(ValueError, match="unknown topic"):
            w.write("/nope", steps(1)[0], 0)
    assert (tmp_path / "w.mcap.partial").exists() and not (tmp_path / "w.mcap").exists()


def test_check_episode_accepts_a_good_file(tmp_path):
    ep = check_episode(write_episode(tmp_path / "ok.mcap", n=7))
    rewards = [s.agents[0].reward for s in steps(7)]
    assert ep.summary.steps_run == 7 and ep.summary.agents[0].U == float(sum(rewards)) < 0


def test_truncated_file_is_reported(tmp_path):
    path = write_episode(tmp_path / "t.mcap", n=40)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(EpisodeError, match=r"ends inside a record|before its footer"):
        read_episode(path)


def _first_chunk_offset(path):
    with open(path, "rb") as f:
        return make_reader(f).get_summary().chunk_indexes[0].chunk_start_offset


def test_corrupted_chunk_fails_its_crc(tmp_path):
    """A chunk whose content does not match its recorded CRC is reported as corrupted."""
    path = write_episode(tmp_path / "c.mcap", n=40)
    data = bytearray(path.read_bytes())
    crc_at = _first_chunk_offset(path) + 9 + 24  # opcode, length, start, end, size → CRC
    data[crc_at] ^= 0x55
    path.write_bytes(bytes(data))
    with pytest.raises(EpisodeError, match="CRC mismatch in the chunk"):
        check_episode(path)


def test_corrupted_chunk_payload_is_reported(tmp_path):
    path = write_episode(tmp_path / "cp.mcap", n=40)
    data = bytearray(path.read_bytes())
    payload_at = _first_chunk_offset(path) + 9 + 28 + 4 + len("zstd") + 8
    for k in range(8, 40):
        data[payload_at + k] ^= 0xA5
    path.write_bytes(bytes(data))
    with pytest.raises(EpisodeError, match=r"CRC mismatch|corrupted"):
        check_episode(path)


def test_corrupted_summary_section_fails_its_crc(tmp_path):
    path = write_episode(tmp_path / "s.mcap", n=5)
    data = bytearray(path.read_bytes())
    data[-40] ^= 0x01  # inside the summary section / footer offsets
    path.write_bytes(bytes(data))
    with pytest.raises(EpisodeError):
        check_episode(path)


def test_unknown_format_version_is_refused(tmp_path):
    path = write_episode(tmp_path / "v.mcap", n=3, format="groundhog.episode/2")
    with pytest.raises(
        UnsupportedFormatError,
        match=r"'groundhog.episode/2' is not supported; this reader reads 'groundhog.episode/1'",
    ):
        read_episode(path)


def test_unknown_schema_version_is_refused(tmp_path, monkeypatch):
    import record.episode.schema as schema_module

    _name, typ = schema_module.TOPICS["/step"]
    monkeypatch.setitem(schema_module.TOPICS, "/step", ("groundhog.foraging.Step/9", typ))
    path = write_episode(tmp_path / "sv.mcap", n=3)
    monkeypatch.undo()
    with pytest.raises(
        UnsupportedFormatError,
        match=r"Step/9' is not supported; this reader reads 'groundhog\.foraging\.Step/1'",
    ):
        read_episode(path)


def test_missing_summary_is_incomplete(tmp_path):
    partial = write_episode(tmp_path / "p.mcap", n=10, finish=False)
    with pytest.raises(EpisodeError):
        read_episode(partial)
    # A file cut exactly after its data (no summary record, but well-formed) is reported incomplete.
    path = tmp_path / "nosummary.mcap"
    with EpisodeWriter(path, info(steps=2), attachments={"scenario.toml": ("a", b""), "map.txt": ("b", b"H\n")}) as w:
        for s in steps(2):
            w.write("/step", s, s.step)
        w._writer.finish()
        w._stream.close()
    partial_file = path.with_name(path.name + ".partial")
    with pytest.raises(IncompleteEpisodeError, match="incomplete: it has no 'summary' record"):
        read_episode(partial_file)


def test_message_violating_its_schema_names_topic_time_and_field(tmp_path):
    path = write_episode(tmp_path / "m.mcap", n=4)
    data = path.read_bytes()
    ep = read_episode(path)
    raw = [m for m in ep.raw if m.topic == "/step"][2]
    bad = raw.data.replace(b'"battery":', b'"battery":"x",  "_":', 1)
    from record.episode import RawMessage

    with pytest.raises(
        EpisodeError,
        match=r"topic /step at t=\d+ s .*Expected `int`, got `str` - at `\$.agents\[0\].battery`",
    ):
        ep.decode(RawMessage(raw.topic, raw.log_time, bad))
    assert data  # the file itself stays valid
    check_episode(path)


def test_salvage_recovers_the_complete_steps(tmp_path):
    partial = write_episode(tmp_path / "crash.mcap", n=200, finish=False, chunk_size=1024)
    s = salvage_episode(partial)
    assert 0 < s.steps < 200
    step_times = [m.log_time for m in s.messages if m.topic == "/step"]
    assert step_times[: s.steps] == [t * 1_000_000_000 for t in range(s.steps)]
    out, _ = salvage_to_episode(partial)
    ep = check_episode(out)
    assert ep.summary.salvaged and ep.info.steps == s.steps
    assert float(sum(a.reward for m in steps(s.steps) for a in m.agents)) == ep.summary.agents[0].U
    with pytest.raises(FileExistsError):
        salvage_to_episode(partial)


def test_declared_ranges_are_enforced_and_embedded(tmp_path):
    """A value outside its declared range is refused by the strict decoder, naming topic, time and
    field; the embedded JSON Schema carries the same range."""
    import json as _json

    import msgspec

    from record.episode import TrafficStep

    schema = _json.loads(json_schema(TrafficStep, title="groundhog.traffic.Step/1"))
    props = schema["$defs"]["TrafficStep"]["properties"]
    assert props["action"]["minimum"] == 0 and props["action"]["maximum"] == 1
    assert props["observation"]["minItems"] == 2 and props["observation"]["items"]["maximum"] == 2
    agent = _json.loads(json_schema(AgentStep, title="x"))["$defs"]["AgentStep"]["properties"]
    assert agent["heading"]["maximum"] == 8 and agent["x"]["minimum"] == 0
    with pytest.raises(msgspec.ValidationError, match=r"Expected `int` <= 1 - at `\$.action`"):
        msgspec.json.decode(
            b'{"step":0,"light":0,"m":0,"n":0,"action":2,"observation":[0,0],"reward":0}', type=TrafficStep
        )
    path = write_episode(tmp_path / "r.mcap", n=3)
    ep = read_episode(path)
    bad = [m for m in ep.raw if m.topic == "/step"][2]  # the robot is at x = 1
    forged = bad.data.replace(b'"x":', b'"x":-', 1)
    with pytest.raises(EpisodeError, match=r"/step.*x"):
        ep.decode(type(bad)(bad.topic, bad.log_time, forged))
