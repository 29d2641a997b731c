"""The JSON of the swarm world's messages, written by compiled code, byte for byte as the schema
types encode (``/step``, ``/events``, ``/ate``, ``/interactions``).

A compiled swarm trial (:mod:`record.run.loops.swarm`) keeps its steps, events and notes as rows of
integer arrays; :func:`encode_trial` turns them into the messages of the episode, in file order
(per step: the notes, the events, then ``/step``), as one byte buffer with the topic, step and
extent of each message. Keys and their order are those of :mod:`record.episode.schema` as msgspec
encodes them — field order, ``true``/``false``/``null``, no spaces, the tag first; a whole-number
float as ``N.0`` (θ_A weights are always whole numbers). ``tests/record/test_swarm_json.py`` checks
every message kind against msgspec's own encoding of the same values.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from policies import njit
from policies.jit import borrowed
from policies.swarm.notes import APPROACH_MPM, APPROACH_SAMPLED, GOAL_SAMPLED, HEARD, N_A, N_AGENT, N_B, N_MEMORY
from policies.swarm.notes import N_KIND as NOTE_KIND
from policies.swarm.notes import N_STEP as NOTE_STEP

__all__ = [
    "S_ACTION",
    "STEP_FIELDS",
    "TOPIC_ATE",
    "TOPIC_EVENTS",
    "TOPIC_INTERACTIONS",
    "TOPIC_STEP",
    "TASK_CODES",
    "Messages",
    "encode_trial",
]

#: Columns of a step row: the agent's state before the step, its decision and reward, its
#: personality and the memory it shares after the step.
S_X, S_Y, S_HAS_FOOD, S_BATTERY, S_HEADING, S_TASK, S_ACTION, S_REWARD, S_PERSONALITY, S_MEMORY = range(10)
STEP_FIELDS = 15
#: Task names by code (the AT&E tasks, then FROZEN for the terminal quirk).
TASK_CODES = ("SEARCH", "APPROACH", "CONFIRM_COLLECT", "GO_HOME", "GO_TO_INIT", "FROZEN")
#: Topic codes of the encoded messages.
TOPIC_STEP, TOPIC_EVENTS, TOPIC_ATE, TOPIC_INTERACTIONS = 0, 1, 2, 3
TOPIC_NAMES = ("/step", "/events", "/ate", "/interactions")


class Messages(NamedTuple):
    """Encoded messages: their bytes back to back in ``buf``, and per message its topic code
    (``TOPIC_…``), step and end offset in ``buf``."""

    buf: np.ndarray
    topic: np.ndarray
    step: np.ndarray
    end: np.ndarray

    @classmethod
    def empty(cls, size: int, count: int) -> Messages:
        """Room for ``size`` bytes and ``count`` messages."""
        topic = np.zeros(count, dtype=np.int64)
        return cls(np.zeros(size, dtype=np.uint8), topic, np.zeros_like(topic), np.zeros_like(topic))


# event kinds and columns (record.worlds.swarm)
_EV_GRAB, _EV_DELIVERY, _EV_DIED, _EV_PUSHED = 0, 1, 2, 3


def _text(*parts: str) -> np.ndarray:
    return np.frombuffer("".join(parts).encode(), dtype=np.uint8).copy()


_TASK_BYTES = _text(*TASK_CODES)
_TASK_START = np.cumsum([0] + [len(t) for t in TASK_CODES]).astype(np.int64)

_AGENT_ID = _text('{"id":')
_X = _text(',"x":')
_Y = _text(',"y":')
_HAS_FOOD = _text(',"has_food":')
_BATTERY = _text(',"battery":')
_HEADING = _text(',"heading":')
_TASK = _text(',"task":"')
_ACTION = _text('","action":')
_REWARD = _text(',"reward":')
_VIRTUAL_PERSONALITY = _text(',"virtual":false,"personality":')
_MEMORY = _text(',"memory":')
_MEM_SX = _text('{"last_success_x":')
_MEM_SY = _text(',"last_success_y":')
_MEM_FX = _text(',"last_failure_x":')
_MEM_FY = _text(',"last_failure_y":')
_MEM_DIR = _text(',"last_approach_dir":')
_STEP_OPEN = _text('{"step":')
_AGENTS = _text(',"agents":[')
_CLOSE_LIST = _text("]}")
_TRUE, _FALSE, _NULL = _text("true"), _text("false"), _text("null")
_KIND_GRAB = _text('{"kind":"grab","step":')
_KIND_DELIVERY = _text('{"kind":"delivery","step":')
_KIND_DIED = _text('{"kind":"battery_died","step":')
_KIND_PUSHED = _text('{"kind":"food_pushed","step":')
_KIND_HEADING = _text('{"kind":"heading_changed","step":')
_AGENT = _text(',"agent":')
_SUCCESS = _text(',"success":')
_FOOD_HEADING = _text(',"food_heading":')
_FOOD_X = _text(',"food_x":')
_FOOD_Y = _text(',"food_y":')
_FROM_X = _text(',"from_x":')
_FROM_Y = _text(',"from_y":')
_TO_X = _text(',"to_x":')
_TO_Y = _text(',"to_y":')
_OLD = _text(',"old":')
_NEW = _text(',"new":')
_KIND_GOAL = _text('{"kind":"goal_sampled","step":')
_KIND_APPROACH = _text('{"kind":"approach_sampled","step":')
_KIND_SEARCH_MPM = _text('{"kind":"search_mpm","step":')
_KIND_APPROACH_MPM = _text('{"kind":"approach_mpm","step":')
_DIRECTION = _text(',"direction":')
_WEIGHTS = _text(',"weights":[')
_EMPTY_GOALS = _text(',"empty_goals":')
_INTERACTION = _text('{"step":')
_LISTENER = _text(',"listener":')
_SPEAKER = _text(',"speaker":')
_SPEAKER_VIRTUAL = _text(',"speaker_virtual":')
_HEARD = _text(',"heard":')
_CLOSE = _text("}")
_COMMA = _text(",")
_POINT_ZERO = _text(".0")


@njit
def _put(buf, pos, text) -> int:
    for k in range(text.shape[0]):
        buf[pos + k] = text[k]
    return pos + text.shape[0]


@njit
def _put_block(buf, pos, text) -> int:
    """:func:`_put` for long texts: one block copy (a byte loop is faster for the short keys)."""
    end = pos + text.shape[0]
    buf[pos:end] = text
    return end


@njit
def _put_int(buf, pos, v) -> int:
    if v < 0:
        buf[pos] = 45  # '-'
        pos += 1
        v = -v
    if v < 10:
        buf[pos] = 48 + v
        return pos + 1
    if v < 100:
        buf[pos] = 48 + v // 10
        buf[pos + 1] = 48 + v % 10
        return pos + 2
    digits = 0
    t = v
    while t:
        digits += 1
        t //= 10
    end = pos + digits
    for k in range(end - 1, pos - 1, -1):
        buf[k] = 48 + v % 10
        v //= 10
    return end


@njit
def _put_bool(buf, pos, v) -> int:
    return _put(buf, pos, _TRUE if v else _FALSE)


@njit
def _put_opt(buf, pos, v) -> int:
    """An integer, or null when it is negative (an absent value)."""
    return _put(buf, pos, _NULL) if v < 0 else _put_int(buf, pos, v)


@njit
def _put_memory(buf, pos, m) -> int:
    pos = _put(buf, pos, _MEM_SX)
    pos = _put_int(buf, pos, m[0])
    pos = _put(buf, pos, _MEM_SY)
    pos = _put_int(buf, pos, m[1])
    pos = _put(buf, pos, _MEM_FX)
    pos = _put_int(buf, pos, m[2])
    pos = _put(buf, pos, _MEM_FY)
    pos = _put_int(buf, pos, m[3])
    pos = _put(buf, pos, _MEM_DIR)
    pos = _put_int(buf, pos, m[4])
    return _put(buf, pos, _CLOSE)


@njit
def _put_agent(buf, pos, agent, row) -> int:
    pos = _put(buf, pos, _AGENT_ID)
    pos = _put_int(buf, pos, agent)
    pos = _put(buf, pos, _X)
    pos = _put_int(buf, pos, row[S_X])
    pos = _put(buf, pos, _Y)
    pos = _put_int(buf, pos, row[S_Y])
    pos = _put(buf, pos, _HAS_FOOD)
    pos = _put_bool(buf, pos, row[S_HAS_FOOD])
    pos = _put(buf, pos, _BATTERY)
    pos = _put_int(buf, pos, row[S_BATTERY])
    pos = _put(buf, pos, _HEADING)
    pos = _put_int(buf, pos, row[S_HEADING])
    pos = _put(buf, pos, _TASK)
    task = row[S_TASK]
    pos = _put(buf, pos, _TASK_BYTES[_TASK_START[task] : _TASK_START[task + 1]])
    pos = _put(buf, pos, _ACTION)
    pos = _put_int(buf, pos, row[S_ACTION])
    pos = _put(buf, pos, _REWARD)
    pos = _put_int(buf, pos, row[S_REWARD])
    pos = _put(buf, pos, _VIRTUAL_PERSONALITY)
    pos = _put_int(buf, pos, row[S_PERSONALITY])
    pos = _put(buf, pos, _MEMORY)
    pos = _put_memory(buf, pos, row[S_MEMORY : S_MEMORY + 5])
    return _put(buf, pos, _CLOSE)


@njit
def _put_event(buf, pos, e) -> int:
    kind = e[0]
    head = _KIND_GRAB
    if kind == _EV_DELIVERY:
        head = _KIND_DELIVERY
    elif kind == _EV_DIED:
        head = _KIND_DIED
    elif kind == _EV_PUSHED:
        head = _KIND_PUSHED
    elif kind != _EV_GRAB:
        head = _KIND_HEADING
    pos = _put(buf, pos, head)
    pos = _put_int(buf, pos, e[1])
    pos = _put(buf, pos, _AGENT)
    pos = _put_int(buf, pos, e[2])
    if kind == _EV_GRAB or kind == _EV_DELIVERY or kind == _EV_DIED:
        pos = _put(buf, pos, _X)
        pos = _put_int(buf, pos, e[3])
        pos = _put(buf, pos, _Y)
        pos = _put_int(buf, pos, e[4])
    if kind == _EV_GRAB:
        pos = _put(buf, pos, _SUCCESS)
        pos = _put_bool(buf, pos, e[5])
        pos = _put(buf, pos, _FOOD_HEADING)
        pos = _put_opt(buf, pos, e[6])
    elif kind == _EV_DELIVERY:
        pos = _put(buf, pos, _FOOD_X)
        pos = _put_opt(buf, pos, e[5])
        pos = _put(buf, pos, _FOOD_Y)
        pos = _put_opt(buf, pos, e[6])
        pos = _put(buf, pos, _FOOD_HEADING)
        pos = _put_opt(buf, pos, e[7])
    elif kind == _EV_PUSHED:
        pos = _put(buf, pos, _FROM_X)
        pos = _put_int(buf, pos, e[3])
        pos = _put(buf, pos, _FROM_Y)
        pos = _put_int(buf, pos, e[4])
        pos = _put(buf, pos, _TO_X)
        pos = _put_int(buf, pos, e[5])
        pos = _put(buf, pos, _TO_Y)
        pos = _put_int(buf, pos, e[6])
    elif kind != _EV_DIED:
        pos = _put(buf, pos, _OLD)
        pos = _put_int(buf, pos, e[3])
        pos = _put(buf, pos, _NEW)
        pos = _put_int(buf, pos, e[4])
    return _put(buf, pos, _CLOSE)


@njit
def _put_note(buf, pos, note, weights) -> tuple[int, int]:
    """Encode a note row; returns ``(position, topic)`` (position −1: a weight that is not a whole number)."""
    kind = note[NOTE_KIND]
    if kind == HEARD:
        pos = _put(buf, pos, _INTERACTION)
        pos = _put_int(buf, pos, note[NOTE_STEP])
        pos = _put(buf, pos, _LISTENER)
        pos = _put_int(buf, pos, note[N_AGENT])
        pos = _put(buf, pos, _SPEAKER)
        pos = _put_int(buf, pos, note[N_A])
        pos = _put(buf, pos, _SPEAKER_VIRTUAL)
        pos = _put_bool(buf, pos, note[N_B])
        pos = _put(buf, pos, _HEARD)
        pos = _put_memory(buf, pos, note[N_MEMORY : N_MEMORY + 5])
        return _put(buf, pos, _CLOSE), TOPIC_INTERACTIONS
    head = _KIND_GOAL
    if kind == APPROACH_SAMPLED:
        head = _KIND_APPROACH
    elif kind == APPROACH_MPM:
        head = _KIND_APPROACH_MPM
    elif kind != GOAL_SAMPLED:
        head = _KIND_SEARCH_MPM
    pos = _put(buf, pos, head)
    pos = _put_int(buf, pos, note[NOTE_STEP])
    pos = _put(buf, pos, _AGENT)
    pos = _put_int(buf, pos, note[N_AGENT])
    if kind == GOAL_SAMPLED or kind == APPROACH_MPM:
        pos = _put(buf, pos, _X)
        pos = _put_int(buf, pos, note[N_A])
        pos = _put(buf, pos, _Y)
        pos = _put_int(buf, pos, note[N_B])
    elif kind == APPROACH_SAMPLED:
        pos = _put(buf, pos, _DIRECTION)
        pos = _put_int(buf, pos, note[N_A])
        pos = _put(buf, pos, _WEIGHTS)
        for j in range(8):
            w = weights[j]
            if j:
                pos = _put(buf, pos, _COMMA)
            if not (w == np.floor(w) and abs(w) < 1e15):
                return -1, TOPIC_ATE
            pos = _put_int(buf, pos, np.int64(w))
            pos = _put(buf, pos, _POINT_ZERO)
        pos = _put(buf, pos, _CLOSE_LIST[:1])
    else:
        pos = _put(buf, pos, _EMPTY_GOALS)
        pos = _put_int(buf, pos, note[N_A])
    return _put(buf, pos, _CLOSE), TOPIC_ATE


@njit
def encode_trial(
    steps: np.ndarray,
    agent_ids: np.ndarray,
    notes: np.ndarray,
    weights: np.ndarray,
    notes_end: np.ndarray,
    events: np.ndarray,
    events_end: np.ndarray,
    virtual_json: np.ndarray,
    virtual_start: np.ndarray,
    out: Messages,
) -> int:
    """Encode a trial's messages into ``out`` in file order; ``out.end[m]`` is where message m ends.

    ``steps[t, k]`` is agent k's step row, ``agent_ids[k]`` its id; the notes and events of step t
    are the log rows before ``notes_end[t]`` and ``events_end[t]``; ``virtual_json`` from
    ``virtual_start[t]`` to ``virtual_start[t + 1]`` is step t's replayed agents, encoded already.
    Returns the number of messages, or −1 when ``out`` is too small, −2 for a θ_A weight that is
    not a whole number.
    """
    steps, agent_ids, notes, weights, notes_end, events, events_end, virtual_json, virtual_start, out = borrowed(
        (steps, agent_ids, notes, weights, notes_end, events, events_end, virtual_json, virtual_start, out)
    )
    buf, msg_topic, msg_step, msg_end = out.buf, out.topic, out.step, out.end
    pos = 0
    m = 0
    note, event = 0, 0
    n_agents = steps.shape[1]
    for t in range(steps.shape[0]):
        if pos + 65536 > buf.shape[0]:
            return -1
        while note < notes_end[t]:
            if m >= msg_end.shape[0]:
                return -1
            pos, topic = _put_note(buf, pos, notes[note], weights[note])
            if pos < 0:
                return -2
            msg_topic[m], msg_step[m], msg_end[m] = topic, t, pos
            m += 1
            note += 1
            if pos + 65536 > buf.shape[0]:
                return -1
        while event < events_end[t]:
            if m >= msg_end.shape[0]:
                return -1
            pos = _put_event(buf, pos, events[event])
            msg_topic[m], msg_step[m], msg_end[m] = TOPIC_EVENTS, t, pos
            m += 1
            event += 1
            if pos + 65536 > buf.shape[0]:
                return -1
        vs, ve = virtual_start[t], virtual_start[t + 1]
        if pos + 1024 * n_agents + (ve - vs) + 64 > buf.shape[0] or m >= msg_end.shape[0]:
            return -1
        pos = _put(buf, pos, _STEP_OPEN)
        pos = _put_int(buf, pos, t)
        pos = _put(buf, pos, _AGENTS)
        for k in range(n_agents):
            if k:
                pos = _put(buf, pos, _COMMA)
            pos = _put_agent(buf, pos, agent_ids[k], steps[t, k])
        if ve > vs:
            pos = _put(buf, pos, _COMMA)
            pos = _put_block(buf, pos, virtual_json[vs:ve])
        pos = _put(buf, pos, _CLOSE_LIST)
        msg_topic[m], msg_step[m], msg_end[m] = TOPIC_STEP, t, pos
        m += 1
    return m
