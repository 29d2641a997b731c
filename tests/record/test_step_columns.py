"""The compiled /step parser gives the strict decoder's rows, and refuses what it does not own."""

from __future__ import annotations

import json

import msgspec
import numpy as np
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

from policies.swarm import SharedMemory
from record.episode import AgentStep, Step
from record.episode.compiled.step_columns import COLUMNS, parse_steps, step_columns

_ints = st.integers(-(2**40), 2**40)
_counts = st.integers(0, 2**40)
_memory = st.builds(SharedMemory, _ints, _ints, _ints, _ints, _ints)
_tasks = st.none() | st.sampled_from(["go_home", "SEARCH", "grab2", "x"])
_agents = st.builds(
    AgentStep,
    id=st.integers(0, 2**31 - 1),
    x=_counts,
    y=_counts,
    has_food=st.booleans(),
    battery=_counts,
    heading=st.integers(0, 8),
    task=_tasks,
    action=st.integers(-1, 10),
    reward=_ints,
    virtual=st.booleans(),
    personality=st.none() | st.integers(0, 2**31 - 1),
    memory=st.none() | _memory,
)
_steps = st.lists(st.builds(Step, step=st.integers(0, 10**6), agents=st.lists(_agents, max_size=5)), max_size=6)


def _strict_rows(payloads: list[bytes]) -> list[tuple]:
    rows = []
    for payload in payloads:
        s = msgspec.json.decode(payload, type=Step)
        for a in s.agents:
            rows.append(
                (
                    s.step,
                    a.id,
                    a.x,
                    a.y,
                    int(a.has_food),
                    a.battery,
                    a.heading,
                    a.task,
                    a.action,
                    a.reward,
                    int(a.virtual),
                    a.personality,
                )
            )
    return rows


def _fast_rows(result: tuple[np.ndarray, np.ndarray, list[str | None]]) -> list[tuple]:
    cols, personality, tasks = result
    task = COLUMNS.index("task")
    rows = []
    for r in range(cols.shape[1]):
        row = [int(v) for v in cols[:, r]]
        row[task] = None if row[task] < 0 else tasks[row[task]]  # type: ignore[call-overload]
        rows.append((*row, None if personality[r] < 0 else int(personality[r])))
    return rows


@settings(max_examples=150, deadline=None)
@given(_steps)
def test_the_compiled_parse_gives_the_strict_decoders_rows(steps: list[Step]) -> None:
    payloads = [msgspec.json.encode(s) for s in steps]
    fast = step_columns(payloads)
    assert fast is not None, "Groundhog's own encoding must take the fast path"
    assert _fast_rows(fast) == _strict_rows(payloads)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.builds(Step, step=st.integers(0, 99), agents=st.lists(_agents, min_size=1, max_size=3)),
        min_size=1,
        max_size=3,
    )
)
def test_another_valid_encoding_is_left_to_the_strict_decoder(steps: list[Step]) -> None:
    # the same content, re-encoded with spaces: still valid JSON the strict decoder reads
    payloads = [json.dumps(json.loads(msgspec.json.encode(s)), indent=1).encode() for s in steps]
    assert step_columns(payloads) is None
    assert len(_strict_rows(payloads)) == sum(len(s.agents) for s in steps)


def test_deviations_take_the_strict_path() -> None:
    good = msgspec.json.encode(
        Step(
            step=1,
            agents=[AgentStep(id=0, x=1, y=2, has_food=False, battery=5, heading=1, task=None, action=0, reward=0)],
        )
    )
    assert step_columns([good]) is not None
    for bad in (
        good.replace(b'"x":1', b'"x":01'),  # a leading zero is not JSON
        good.replace(b'"x":1', b'"x":-0'),
        good.replace(b'"x":1', b'"x":1.0'),  # a float where an int belongs
        good.replace(b'"task":null', b'"task":"a\\u0062"'),  # an escape
        good.replace(b'"personality":null', b'"personality":-3'),  # would read as null
        good.replace(b'"x":1', b'"x":99999999999999999999'),  # beyond int64
        good + b" ",  # trailing bytes
        good[:-1],  # truncated
        good.replace(b'"id":0,"x":1', b'"x":1,"id":0'),  # another key order
    ):
        assert step_columns([good, bad]) is None, bad


def test_no_messages_no_rows() -> None:
    fast = step_columns([])
    assert fast is not None and fast[0].shape == (len(COLUMNS), 0)


class _Episode:
    """The two views of an episode that the steps table reads."""

    def __init__(self, payloads: list[bytes]) -> None:
        self.path = "forged.mcap"
        self._payloads = payloads

    def payloads(self, topic: str) -> list[bytes]:
        return self._payloads

    def steps(self) -> list[Step]:
        from record.errors import EpisodeError

        try:
            return [msgspec.json.decode(p, type=Step) for p in self._payloads]
        except msgspec.ValidationError as exc:  # as Episode.steps reports it
            raise EpisodeError(self.path, str(exc), topic="/step") from None


def test_a_value_that_does_not_fit_its_column_is_refused_on_both_paths() -> None:
    import pytest

    from analyze.tables.conversion import steps_of as _steps_of
    from record.errors import EpisodeError

    agent = AgentStep(id=0, x=2**40, y=2, has_food=False, battery=5, heading=1, task=None, action=0, reward=0)
    own = msgspec.json.encode(Step(step=1, agents=[agent]))
    spaced = json.dumps(json.loads(own), indent=1).encode()
    for payload in (own, spaced):
        with pytest.raises(EpisodeError, match="field x: a value outside"):
            _steps_of(_Episode([payload]))
    negative = own.replace(b'"x":1099511627776', b'"x":1').replace(b'"personality":null', b'"personality":-2')
    with pytest.raises(EpisodeError, match="personality"):
        _steps_of(_Episode([negative]))
    # a value the message type declares out of range (heading 0..8) is refused on both paths
    heading = own.replace(b'"x":1099511627776', b'"x":1').replace(b'"heading":1', b'"heading":9')
    for payload in (heading, json.dumps(json.loads(heading), indent=1).encode()):
        with pytest.raises(EpisodeError, match="heading"):
            _steps_of(_Episode([payload]))


_wild = st.one_of(
    st.integers(-(2**63), 2**63 - 1),
    st.sampled_from([-1, -3, 9, 11, 2**62, -(2**62), 2**62 + 1]),
    st.booleans(),
    st.none(),
    st.text(max_size=3),
)
_FIELDS = ("id", "x", "y", "has_food", "battery", "heading", "task", "action", "reward", "virtual", "personality")


@pytest.mark.slow  # 400 examples; the two property tests above stay in the quick loop
@settings(max_examples=400, deadline=None)
@given(_steps, st.data())
def test_what_the_parse_accepts_in_range_the_strict_decoder_accepts_alike(steps, data) -> None:
    """Soundness of validation's fast path: a valid episode's /step with one value replaced by
    anything (out of range, another type) or one byte changed — whatever the compiled parse accepts
    with every value in its declared range decodes strictly to the same rows."""
    raw = [msgspec.to_builtins(s) for s in steps]
    with_agents = [s for s in raw if s["agents"]]
    if with_agents and data.draw(st.booleans()):
        agent = data.draw(st.sampled_from(with_agents))["agents"]
        agent[data.draw(st.integers(0, len(agent) - 1))][data.draw(st.sampled_from(_FIELDS))] = data.draw(_wild)
    elif raw and data.draw(st.booleans()):
        data.draw(st.sampled_from(raw))["step"] = data.draw(_wild)
    payloads = [msgspec.json.encode(s) for s in raw]
    if payloads and data.draw(st.booleans()):
        k = data.draw(st.integers(0, len(payloads) - 1))
        changed = bytearray(payloads[k])
        changed[data.draw(st.integers(0, len(changed) - 1))] = data.draw(st.sampled_from(b'0123456789-,:{}[]"ntfe.x '))
        payloads[k] = bytes(changed)
    parsed = parse_steps(payloads)
    event("fast path" if parsed is not None and parsed.within_declared_ranges() else "strict path")
    if parsed is None or not parsed.within_declared_ranges():
        return
    strict = _strict_rows(payloads)  # raises if the strict decoder refuses: the fast path was unsound
    assert _fast_rows((parsed.columns, parsed.personality, parsed.tasks)) == strict
    assert [msgspec.json.decode(p, type=Step).step for p in payloads] == parsed.message_steps.tolist()
    assert [len(msgspec.json.decode(p, type=Step).agents) for p in payloads] == parsed.message_rows.tolist()
