"""The compiled JSON of the swarm messages is byte for byte msgspec's encoding of the schema types."""

from __future__ import annotations

import msgspec
import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from policies.swarm.notes import APPROACH_MPM, APPROACH_SAMPLED, GOAL_SAMPLED, HEARD, NOTE_FIELDS, SEARCH_MPM
from record.episode import (
    AgentStep,
    ApproachMPM,
    ApproachSampled,
    BatteryDiedEvent,
    DeliveryEvent,
    FoodPushedEvent,
    GoalSampled,
    GrabEvent,
    HeadingChangedEvent,
    Interaction,
    SearchMPM,
    SharedMemory,
    Step,
)
from record.episode.compiled.swarm_json import STEP_FIELDS, TASK_CODES, TOPIC_NAMES, Messages, encode_trial

ints = st.integers(-(10**12), 10**12)
small = st.integers(-1, 30)
memory = st.tuples(small, small, small, small, st.integers(-1, 8))


def _encode(steps, ids, notes=None, weights=None, notes_end=None, events=None, events_end=None, vjson=b""):
    t = steps.shape[0]
    notes = np.zeros((1, NOTE_FIELDS), dtype=np.int64) if notes is None else notes
    weights = np.zeros((max(1, len(notes)), 8)) if weights is None else weights
    events = np.zeros((1, 8), dtype=np.int64) if events is None else events
    notes_end = np.zeros(t, dtype=np.int64) if notes_end is None else notes_end
    events_end = np.zeros(t, dtype=np.int64) if events_end is None else events_end
    vbuf = np.frombuffer(vjson or b" ", dtype=np.uint8)
    vstart = np.zeros(t + 1, dtype=np.int64)
    vstart[1:] = len(vjson)
    out = Messages.empty(1 << 20, 4096)
    n = encode_trial(
        steps, np.array(ids, dtype=np.int64), notes, weights, notes_end, events, events_end, vbuf, vstart, out
    )
    buf, topic, step, end = out
    assert n >= 0
    out, start = [], 0
    for m in range(n):
        out.append((TOPIC_NAMES[topic[m]], int(step[m]), buf[start : end[m]].tobytes()))
        start = end[m]
    return out


@given(
    agents=st.lists(
        st.tuples(ints, ints, st.booleans(), ints, ints, st.integers(0, len(TASK_CODES) - 1), ints, ints, ints, memory),
        min_size=1,
        max_size=6,
    )
)
def test_step_messages_match_msgspec(agents):
    steps = np.zeros((1, len(agents), STEP_FIELDS), dtype=np.int64)
    expected = []
    for k, (x, y, food, battery, heading, task, action, reward, personality, m) in enumerate(agents):
        steps[0, k, :14] = (x, y, food, battery, heading, task, action, reward, personality, *m)
        expected.append(
            AgentStep(
                id=10 + k,
                x=x,
                y=y,
                has_food=food,
                battery=battery,
                heading=heading,
                task=TASK_CODES[task],
                action=action,
                reward=reward,
                personality=personality,
                memory=SharedMemory(*m),
            )
        )
    [(topic, step, data)] = _encode(steps, [10 + k for k in range(len(agents))])
    assert topic == "/step" and step == 0
    assert data == msgspec.json.encode(Step(step=0, agents=expected))


def test_virtual_entries_are_spliced_in():
    steps = np.zeros((1, 1, STEP_FIELDS), dtype=np.int64)
    virtual = AgentStep(
        id=5,
        x=1,
        y=2,
        has_food=True,
        battery=3,
        heading=1,
        task="REPLAY",
        action=0,
        reward=0,
        virtual=True,
        personality=16,
        memory=SharedMemory(-1, -1, -1, -1, -1),
    )
    [(_, _, data)] = _encode(steps, [0], vjson=msgspec.json.encode(virtual))
    decoded = msgspec.json.decode(data, type=Step)
    assert decoded.agents[1] == virtual and data.endswith(msgspec.json.encode(virtual) + b"]}")


@given(
    rows=st.lists(
        st.tuples(
            st.integers(0, 4), ints, ints, ints, ints, st.integers(-1, 1), st.integers(-1, 9), st.integers(-1, 9)
        ),
        min_size=1,
        max_size=20,
    )
)
def test_event_messages_match_msgspec(rows):
    events = np.array([[k, s, a, x, y, c, d, e] for k, s, a, x, y, c, d, e in rows], dtype=np.int64)
    steps = np.zeros((1, 1, STEP_FIELDS), dtype=np.int64)
    encoded = _encode(steps, [0], events=events, events_end=np.array([len(rows)]))
    for (topic, _, data), (k, s, a, x, y, c, d, e) in zip(encoded, rows, strict=False):
        assert topic == "/events"
        opt = [None if v < 0 else v for v in (c, d, e)]
        message = [
            GrabEvent(step=s, agent=a, x=x, y=y, success=bool(c), food_heading=opt[1]),
            DeliveryEvent(step=s, agent=a, x=x, y=y, food_x=opt[0], food_y=opt[1], food_heading=opt[2]),
            BatteryDiedEvent(step=s, agent=a, x=x, y=y),
            FoodPushedEvent(step=s, agent=a, from_x=x, from_y=y, to_x=c, to_y=d),
            HeadingChangedEvent(step=s, agent=a, old=x, new=y),
        ][k]
        assert data == msgspec.json.encode(message)


NOTE_KINDS = st.sampled_from([GOAL_SAMPLED, APPROACH_SAMPLED, SEARCH_MPM, APPROACH_MPM, HEARD])
WEIGHTS = st.lists(st.integers(1, 30), min_size=8, max_size=8)


@given(
    rows=st.lists(st.tuples(NOTE_KINDS, ints, ints, ints, st.integers(0, 1), memory, WEIGHTS), min_size=1, max_size=20)
)
def test_note_messages_match_msgspec(rows):
    notes = np.array([[k, s, a, x, y, *m] for k, s, a, x, y, m, _w in rows], dtype=np.int64)
    weights = np.array([[float(v) for v in w] for *_rest, w in rows])
    steps = np.zeros((1, 1, STEP_FIELDS), dtype=np.int64)
    encoded = _encode(steps, [0], notes=notes, weights=weights, notes_end=np.array([len(rows)]))
    for (topic, _, data), (k, s, a, x, y, m, w) in zip(encoded, rows, strict=False):
        message = {
            GOAL_SAMPLED: GoalSampled(step=s, agent=a, x=x, y=y),
            APPROACH_SAMPLED: ApproachSampled(step=s, agent=a, direction=x, weights=[float(v) for v in w]),
            SEARCH_MPM: SearchMPM(step=s, agent=a, empty_goals=x),
            APPROACH_MPM: ApproachMPM(step=s, agent=a, x=x, y=y),
            HEARD: Interaction(step=s, listener=a, speaker=x, speaker_virtual=bool(y), heard=SharedMemory(*m)),
        }[k]
        assert topic == ("/interactions" if k == HEARD else "/ate")
        assert data == msgspec.json.encode(message)
