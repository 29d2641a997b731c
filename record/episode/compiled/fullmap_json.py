"""The JSON of a compiled full-map trial's messages, written by compiled code, byte for byte as the
schema types encode (``/step``, ``/events``, ``/arbitration``).

A table robot's compiled trial (:mod:`record.run.loops.fullmap_tables`) keeps every step's state
row, vote, weights and scores as arrays; :func:`encode_table_trial` turns them into the episode's
messages in file order — per step the ``/arbitration`` of a multi-model robot, the step's event,
then ``/step`` — as one byte buffer with each message's topic, step and end (the
:class:`~record.episode.compiled.swarm_json.Messages` of the swarm encoder). The keys, their order,
``true``/``false``/``null`` and the events' form are msgspec's (:mod:`record.episode.schema`;
:mod:`.swarm_json` writes the events). Floats — the BUM weights and the vote scores — are not
formatted here: msgspec writes them all, as one list, in the shortest form that reads back as the
same double (:func:`float_text`), and the encoder copies each one's text where it goes.
``tests/record/test_fullmap_json.py`` checks every message against msgspec's own encoding.
"""

from __future__ import annotations

import msgspec
import numpy as np

from policies import njit

from .swarm_json import _BATTERY as _BATTERY_KEY
from .swarm_json import (
    _COMMA,
    _EV_DELIVERY,
    _EV_DIED,
    _EV_GRAB,
    _STEP_OPEN,
    Messages,
    _put,
    _put_block,
    _put_bool,
    _put_event,
    _put_int,
    _text,
)
from .swarm_json import _HAS_FOOD as _HAS_FOOD_KEY
from .swarm_json import _HEADING as _HEADING_KEY
from .swarm_json import _REWARD as _REWARD_KEY
from .swarm_json import _Y as _Y_KEY

__all__ = [
    "STEP_ACTION",
    "STEP_BATTERY",
    "STEP_HAS_FOOD",
    "STEP_REWARD",
    "STEP_X",
    "STEP_Y",
    "TOPICS",
    "arbitration_head",
    "encode_table_trial",
    "float_text",
    "swarm_events",
]

#: Topics by the codes :func:`encode_table_trial` gives its messages.
TOPICS = ("/step", "/events", "/arbitration")
_TOPIC_STEP, _TOPIC_EVENTS, _TOPIC_ARBITRATION = 0, 1, 2

#: Columns of a step row (the compiled trial's, :mod:`record.run.loops.fullmap_tables`): the state
#: before the step, the action, the reward.
STEP_X, STEP_Y, STEP_HAS_FOOD, STEP_BATTERY, STEP_ACTION, STEP_REWARD = range(6)

# the keys the swarm's messages share are swarm_json's; these are the full-map world's own
_AGENT_OPEN = _text(',"agents":[{"id":0,"x":')
_ACTION_KEY = _text(',"task":null,"action":')
_AGENT_CLOSE = _text(',"virtual":false,"personality":null,"memory":null}]}')
_WEIGHTS_KEY = _text('],"weights":[')
_SCORES_KEY = _text('],"scores":[')
_CHOSEN_KEY = _text('],"chosen":')
_ARBITRATION_CLOSE = _text(',"beliefs":null}')

_ENCODER = msgspec.json.Encoder()


def arbitration_head(method: str, names: list[str]) -> np.ndarray:
    """What every ``/arbitration`` message of robot 0 holds between its step and its votes."""
    models = _ENCODER.encode(names).decode()
    return _text(',"agent":0,"method":', _ENCODER.encode(method).decode(), ',"models":', models, ',"votes":[')


def float_text(values: np.ndarray) -> np.ndarray:
    """msgspec's JSON of ``values`` (any shape, read in C order) as one list: ``[v0,v1,…]``."""
    return np.frombuffer(_ENCODER.encode(values.ravel().tolist()), dtype=np.uint8)


def swarm_events(log: np.ndarray, died: int, delivery: int) -> np.ndarray:
    """The full-map world's event rows (step, kind, agent, x, y, success, heading) in the swarm
    encoder's layout (kind, step, agent, x, y, then the kind's fields, −1 for null); ``died`` and
    ``delivery`` are the world's codes of those kinds (any other is a grab)."""
    out = np.full((log.shape[0], 8), -1, dtype=np.int64)
    kind = log[:, 1]
    out[:, 0] = np.where(kind == died, _EV_DIED, np.where(kind == delivery, _EV_DELIVERY, _EV_GRAB))
    out[:, 1:5] = log[:, [0, 2, 3, 4]]
    grab = out[:, 0] == _EV_GRAB
    out[grab, 5] = log[grab, 5]
    out[grab, 6] = log[grab, 6]
    return out


@njit
def _copy_float(buf, pos, text, at) -> tuple[int, int]:
    """The float whose text starts at ``text[at]`` copied to ``buf[pos]``; returns both positions
    after it (``at`` past its ``,`` or ``]``)."""
    while text[at] != 44 and text[at] != 93:  # ',' ']'
        buf[pos] = text[at]
        pos += 1
        at += 1
    return pos, at + 1


@njit
def encode_table_trial(
    rows: np.ndarray,
    heading: int,
    votes: np.ndarray,
    floats: np.ndarray,
    head: np.ndarray,
    events: np.ndarray,
    out: Messages,
) -> int:
    """Encode a trial's messages into ``out``; returns how many. ``rows``: the step rows;
    ``votes`` (steps, k): each model's vote, k = 0 for a robot without ``/arbitration``;
    ``floats``: :func:`float_text` of the weights and scores side by side (steps, k + 11);
    ``head``: :func:`arbitration_head`; ``events``: :func:`swarm_events`, in step order. ``out``
    needs room for (2 if k else 1) · steps + events messages; −1 when its bytes are too few."""
    buf = out.buf
    k = votes.shape[1]
    n_scores = 11
    pos, m, e, at = 0, 0, 0, 1  # at: past the float list's '['
    margin = 1024 + head.shape[0] + 48 * k
    for t in range(rows.shape[0]):
        row = rows[t]
        if pos + margin + 32 * (k + n_scores) > buf.shape[0]:
            return -1
        if k > 0:
            pos = _put(buf, pos, _STEP_OPEN)
            pos = _put_int(buf, pos, t)
            pos = _put_block(buf, pos, head)
            for j in range(k):
                if j:
                    pos = _put(buf, pos, _COMMA)
                pos = _put_int(buf, pos, votes[t, j])
            pos = _put(buf, pos, _WEIGHTS_KEY)
            for j in range(k + n_scores):
                if j == k:
                    pos = _put(buf, pos, _SCORES_KEY)
                elif j:
                    pos = _put(buf, pos, _COMMA)
                pos, at = _copy_float(buf, pos, floats, at)
            pos = _put(buf, pos, _CHOSEN_KEY)
            pos = _put_int(buf, pos, row[STEP_ACTION])
            pos = _put(buf, pos, _ARBITRATION_CLOSE)
            out.topic[m], out.step[m], out.end[m] = _TOPIC_ARBITRATION, t, pos
            m += 1
        while e < events.shape[0] and events[e, 1] == t:
            if pos + margin > buf.shape[0]:
                return -1
            pos = _put_event(buf, pos, events[e])
            out.topic[m], out.step[m], out.end[m] = _TOPIC_EVENTS, t, pos
            m += 1
            e += 1
        pos = _put(buf, pos, _STEP_OPEN)
        pos = _put_int(buf, pos, t)
        pos = _put(buf, pos, _AGENT_OPEN)
        pos = _put_int(buf, pos, row[STEP_X])
        pos = _put(buf, pos, _Y_KEY)
        pos = _put_int(buf, pos, row[STEP_Y])
        pos = _put(buf, pos, _HAS_FOOD_KEY)
        pos = _put_bool(buf, pos, row[STEP_HAS_FOOD])
        pos = _put(buf, pos, _BATTERY_KEY)
        pos = _put_int(buf, pos, row[STEP_BATTERY])
        pos = _put(buf, pos, _HEADING_KEY)
        pos = _put_int(buf, pos, heading)
        pos = _put(buf, pos, _ACTION_KEY)
        pos = _put_int(buf, pos, row[STEP_ACTION])
        pos = _put(buf, pos, _REWARD_KEY)
        pos = _put_int(buf, pos, row[STEP_REWARD])
        pos = _put(buf, pos, _AGENT_CLOSE)
        out.topic[m], out.step[m], out.end[m] = _TOPIC_STEP, t, pos
        m += 1
    return m
