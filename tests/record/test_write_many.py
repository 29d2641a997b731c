"""`EpisodeWriter.write_many` (one encoding pass for a whole trial, as the environment recorders use it)
writes the file `write` writes message by message — byte for byte, whatever the mix of topics."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from record import load_study
from record.episode.summary import summary_of_return
from record.episode.writer import EpisodeWriter
from record.run.trial import TrialContext, episode_info, trial_attachments
from tests.conftest import STUDIES
from tests.support.episodes import mixed_message

_STUDY = load_study(STUDIES / "single-fsm-vs-mdp.toml")
_ARM = _STUDY.arms[0]
_SUMMARY = summary_of_return(1, 0.0)


def _write(path: Path, messages, many: bool) -> bytes:
    ctx = TrialContext(study=_STUDY.name, arm=_ARM, root_seed=_STUDY.seed)
    with EpisodeWriter(path, episode_info(ctx, 0), attachments=trial_attachments(_ARM), chunk_size=2048) as w:
        if many:
            w.write_many(messages)
        else:
            for topic, message, t in messages:
                w.write(topic, message, t)
        return w.finish(_SUMMARY).read_bytes()


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 1), st.integers(0, 10**6)), max_size=120))
def test_write_many_writes_what_write_writes(tmp_path_factory, kinds):
    messages = [mixed_message(kind, t, k) for t, (kind, k) in enumerate(kinds)]
    d = tmp_path_factory.mktemp("w")
    assert _write(d / "a.mcap", messages, many=True) == _write(d / "b.mcap", messages, many=False)


def test_write_many_refuses_a_message_on_the_wrong_topic(tmp_path):
    step = mixed_message(0, 0, 1)[1]
    with pytest.raises(TypeError, match="topic /events carries"):
        _write(tmp_path / "a.mcap", [("/events", step, 0)], many=True)
    with pytest.raises(ValueError, match="unknown topic '/nope'"):
        _write(tmp_path / "b.mcap", [("/nope", step, 0)], many=True)


@settings(max_examples=30, deadline=None)
@given(
    st.lists(st.tuples(st.integers(0, 1), st.integers(0, 10**6)), max_size=120),
    st.lists(st.integers(0, 120), max_size=4),
    st.sampled_from([1, 7, 4096]),
)
def test_a_batch_writer_writes_what_write_writes(tmp_path_factory, kinds, encoded_at, batch_size):
    """``batch=True`` (what `groundhog record` uses) holds write()'s messages and writes them together —
    in pieces of BATCH_MESSAGES and before a pre-encoded message — and the file is the same."""
    import msgspec

    from record.episode import writer as module

    messages = [mixed_message(kind, t, k) for t, (kind, k) in enumerate(kinds)]
    d = tmp_path_factory.mktemp("b")
    files = []
    old = module.BATCH_MESSAGES
    module.BATCH_MESSAGES = batch_size
    try:
        for name, batch in (("a.mcap", True), ("b.mcap", False)):
            ctx = TrialContext(study=_STUDY.name, arm=_ARM, root_seed=_STUDY.seed)
            info = episode_info(ctx, 0)
            with EpisodeWriter(d / name, info, attachments=trial_attachments(_ARM), chunk_size=2048, batch=batch) as w:
                for k, (topic, message, t) in enumerate(messages):
                    if k in encoded_at and topic == "/step":  # a pre-encoded message between the others
                        w.write_encoded(topic, msgspec.json.encode(message), t)
                    else:
                        w.write(topic, message, t)
                files.append(w.finish(_SUMMARY).read_bytes())
    finally:
        module.BATCH_MESSAGES = old
    assert files[0] == files[1]


def test_a_batch_writer_refuses_a_bad_message_at_once(tmp_path):
    ctx = TrialContext(study=_STUDY.name, arm=_ARM, root_seed=_STUDY.seed)
    with EpisodeWriter(tmp_path / "a.mcap", episode_info(ctx, 0), attachments=trial_attachments(_ARM), batch=True) as w:
        with pytest.raises(TypeError, match="topic /events carries"):
            w.write("/events", mixed_message(0, 0, 1)[1], 0)
        with pytest.raises(ValueError, match="unknown topic '/nope'"):
            w.write("/nope", mixed_message(0, 0, 1)[1], 0)
    with pytest.raises(ValueError, match="exclude each other"):
        EpisodeWriter(tmp_path / "b.mcap", episode_info(ctx, 0), attachments={}, batch=True, flush_every_step=True)
