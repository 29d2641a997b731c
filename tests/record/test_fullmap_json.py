"""The compiled JSON of a table robot's trial is byte for byte msgspec's encoding of the messages
the step-by-step loop writes (``/arbitration``, ``/events``, ``/step``, in that order per step)."""

from __future__ import annotations

import msgspec
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from record.episode import AgentStep, ArbitrationMsg, Step
from record.episode.compiled.fullmap_json import (
    TOPICS,
    arbitration_head,
    encode_table_trial,
    float_text,
    swarm_events,
)
from record.episode.compiled.swarm_json import Messages
from record.run.loops.fullmap_tables import _event
from record.worlds.fullmap import E_DELIVERY, E_DIED, E_GRAB

ENCODER = msgspec.json.Encoder()
ints = st.integers(0, 10**9)
doubles = st.floats(allow_nan=False, allow_infinity=False, width=64)
# weights are probabilities; the scores any double (a Q-value sum, a vote count), NaN and ±inf
# included: msgspec writes those as null, and the copy must carry whatever msgspec wrote
scores = st.floats(width=64) | st.sampled_from([0.0, -0.0, 1.0, 0.1, 1e-300, 5e-324, 1.7976931348623157e308])


def _expected(rows, heading, method, names, votes, weights, score_rows, log) -> list[tuple[str, int, bytes]]:
    """What the step-by-step loop writes: msgspec's encoding of each message."""
    events = [_event(e) for e in log.tolist()]
    out, at = [], 0
    for t, (x, y, has_food, battery, action, reward) in enumerate(rows.tolist()):
        if votes.shape[1]:
            msg = ArbitrationMsg(
                step=t,
                agent=0,
                method=method,
                models=names,
                votes=votes[t].tolist(),
                weights=weights[t].tolist(),
                scores=score_rows[t].tolist(),
                chosen=action,
            )
            out.append(("/arbitration", t, ENCODER.encode(msg)))
        while at < len(events) and events[at].step == t:
            out.append(("/events", t, ENCODER.encode(events[at])))
            at += 1
        agent = AgentStep(
            id=0,
            x=x,
            y=y,
            has_food=bool(has_food),
            battery=battery,
            heading=heading,
            task=None,
            action=action,
            reward=reward,
        )
        out.append(("/step", t, ENCODER.encode(Step(step=t, agents=[agent]))))
    return out


def _compiled(rows, heading, method, names, votes, weights, score_rows, log, size) -> list[tuple[str, int, bytes]]:
    k = votes.shape[1]
    head = arbitration_head(method, names) if k else np.zeros(0, dtype=np.uint8)
    floats = float_text(np.concatenate((weights, score_rows), axis=1)) if k else np.zeros(0, dtype=np.uint8)
    events = swarm_events(log, E_DIED, E_DELIVERY)
    out = Messages.empty(size, (2 if k else 1) * len(rows) + len(events))
    n = encode_table_trial(rows, heading, votes, floats, head, events, out)
    if n < 0:
        return []
    buf, topic, step, end = out
    said, start = [], 0
    for m in range(n):
        said.append((TOPICS[topic[m]], int(step[m]), buf[start : end[m]].tobytes()))
        start = end[m]
    return said


@st.composite
def trials(draw):
    steps = draw(st.integers(1, 12))
    k = draw(st.sampled_from([0, 1, 2, 5]))
    rows = np.array(
        [
            [
                draw(ints),
                draw(ints),
                draw(st.integers(0, 1)),
                draw(ints),
                draw(st.integers(0, 10)),
                draw(st.integers(-(10**6), 10**6)),
            ]
            for _ in range(steps)
        ],
        dtype=np.int64,
    ).reshape(steps, 6)
    votes = np.array([[draw(st.integers(0, 10)) for _ in range(k)] for _ in range(steps)], dtype=np.int64).reshape(
        steps, k
    )
    weights = np.array([[draw(doubles) for _ in range(k)] for _ in range(steps)]).reshape(steps, k)
    score_rows = np.array([[draw(scores) for _ in range(11)] for _ in range(steps)]).reshape(steps, 11)
    log = []
    for t in range(steps):  # at most one event a step (one robot), in step order
        kind = draw(st.sampled_from([None, E_GRAB, E_DELIVERY, E_DIED]))
        if kind is not None:
            heading = draw(st.integers(-1, 8))
            log.append([t, kind, 0, draw(ints), draw(ints), draw(st.integers(0, 1)), heading])
    names = draw(st.lists(st.text(max_size=6), min_size=k, max_size=k))
    method = draw(st.sampled_from(["mv", "wmv", "hp", "whp"]))
    return (
        rows,
        draw(st.integers(0, 8)),
        method,
        names,
        votes,
        weights,
        score_rows,
        np.array(log, dtype=np.int64).reshape(-1, 7),
    )


@settings(max_examples=300, deadline=None)
@given(trials())
def test_every_message_is_msgspecs_encoding_byte_for_byte(trial):
    assert _compiled(*trial, size=1 << 20) == _expected(*trial)


def test_too_small_a_buffer_is_said_not_overrun():
    rows = np.zeros((50, 6), dtype=np.int64)
    votes = np.zeros((50, 3), dtype=np.int64)
    weights, score_rows = np.full((50, 3), 1 / 3), np.full((50, 11), 0.1)
    log = np.zeros((0, 7), dtype=np.int64)
    assert _compiled(rows, 1, "wmv", ["a", "b", "c"], votes, weights, score_rows, log, size=4096) == []
    full = _compiled(rows, 1, "wmv", ["a", "b", "c"], votes, weights, score_rows, log, size=1 << 20)
    assert full == _expected(rows, 1, "wmv", ["a", "b", "c"], votes, weights, score_rows, log)
