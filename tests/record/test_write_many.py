"""`EpisodeWriter.write_many` (one encoding pass for a whole trial, as the environment recorders use it)
writes the file `write` writes message by message — byte for byte, whatever the mix of topics."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from record import load_study
from record.episode.schema import AgentStep, GrabEvent, Step
from record.episode.summary import summary_of_return
from record.episode.writer import EpisodeWriter
from record.run.trial import TrialContext, episode_info, trial_attachments
from tests.conftest import STUDIES

_STUDY = load_study(STUDIES / "single-fsm-vs-mdp.toml")
_ARM = _STUDY.arms[0]
_SUMMARY = summary_of_return(1, 0.0)


def _message(kind: int, t: int, k: int):
    if kind == 0:
        task = None if k % 3 else "SEARCH"
        agent = AgentStep(
            id=0,
            x=k % 7,
            y=k % 5,
            has_food=bool(k % 2),
            battery=k % 90,
            heading=1 + k % 8,
            task=task,
            action=k % 11,
            reward=-k,
        )
        return "/step", Step(step=t, agents=[agent]), t
    return "/events", GrabEvent(step=t, agent=0, x=k % 7, y=k % 5, success=bool(k % 2), food_heading=None), t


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
    messages = [_message(kind, t, k) for t, (kind, k) in enumerate(kinds)]
    d = tmp_path_factory.mktemp("w")
    assert _write(d / "a.mcap", messages, many=True) == _write(d / "b.mcap", messages, many=False)


def test_write_many_refuses_a_message_on_the_wrong_topic(tmp_path):
    step = _message(0, 0, 1)[1]
    with pytest.raises(TypeError, match="topic /events carries"):
        _write(tmp_path / "a.mcap", [("/events", step, 0)], many=True)
    with pytest.raises(ValueError, match="unknown topic '/nope'"):
        _write(tmp_path / "b.mcap", [("/nope", step, 0)], many=True)
