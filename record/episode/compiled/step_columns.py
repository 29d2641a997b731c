"""The ``/step`` messages of an episode as columns, parsed by compiled code (the steps table's fast path).

Building the steps table decodes every agent of every step: 2,400 rows per 8-robot trial. Decoding
them into message objects and reading the objects back field by field costs about a microsecond
per row; :func:`step_columns` parses the JSON straight into columns instead. It accepts only the
exact encoding Groundhog writes — the keys of :class:`record.episode.AgentStep` in their order, no
spaces, no escapes, every value of its declared type — and returns None for anything else, so the
caller falls back to the strict decoder, which decides (a valid file written another way still
converts; an invalid one is reported). Both paths give the same rows for every file both accept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from policies import njit
from policies.jit import borrowed

from ..container.message_list import MessageList, joined

__all__ = ["COLUMNS", "StepColumns", "load_parser", "parse_spans", "parse_steps", "step_columns"]

#: The columns :func:`step_columns` returns, in order.
COLUMNS = ("step", "agent", "x", "y", "has_food", "battery", "heading", "task", "action", "reward", "virtual")

_MAX_TASKS, _MAX_TASK_LEN = 64, 64
_INT_MIN, _INT_MAX = -(2**62), 2**62  # well inside int64: larger values take the strict path


def _text(s: str) -> np.ndarray:
    return np.frombuffer(s.encode(), dtype=np.uint8).copy()


_STEP = _text('{"step":')
_AGENTS = _text(',"agents":[')


# The agent object's keys in their order, each with the ',' or '{' before it.
_ID, _X, _Y, _HAS_FOOD, _BATTERY, _HEADING = (
    _text(k) for k in ('{"id":', ',"x":', ',"y":', ',"has_food":', ',"battery":', ',"heading":')
)
_TASK, _ACTION, _REWARD, _VIRTUAL = (_text(k) for k in (',"task":', ',"action":', ',"reward":', ',"virtual":'))
_PERSONALITY, _MEMORY = _text(',"personality":'), _text(',"memory":')
_MEMORY_KEYS = (
    '{"last_success_x":',
    ',"last_success_y":',
    ',"last_failure_x":',
    ',"last_failure_y":',
    ',"last_approach_dir":',
)
_SUCCESS_X, _SUCCESS_Y, _FAILURE_X, _FAILURE_Y, _APPROACH = (_text(k) for k in _MEMORY_KEYS)
_TRUE, _FALSE, _NULL = _text("true"), _text("false"), _text("null")

# Each reader below takes a position and returns the position after what it read, −1 when the
# bytes there are not what it reads — and passes a −1 it is given on, so that a field is read as
# one chain of calls and checked once at the end of the agent: 1.7× as fast as the one loop over
# a table of keys and kinds it replaced (measured), at the same compile time. (The helpers stay
# calls; compiling them into the agent with numba's inlining was no faster and took 2–8 s more.)


@njit
def _expect(data, pos, end, text) -> int:
    """Position after ``text`` at ``pos``, or −1 when the bytes differ."""
    n = text.shape[0]
    if pos < 0 or pos + n > end:
        return -1
    for k in range(n):
        if data[pos + k] != text[k]:
            return -1
    return pos + n


@njit
def _int(data, pos, end) -> tuple[int, int]:
    """A canonical JSON integer at ``pos``: (position after it, value); position −1 if not one."""
    if pos < 0:
        return -1, 0
    negative = pos < end and data[pos] == 45  # '-'
    pos += negative
    start = pos
    value = 0
    while pos < end and 48 <= data[pos] <= 57:
        value = value * 10 + (data[pos] - 48)
        pos += 1
        if value > _INT_MAX:
            return -1, 0
    if pos == start or (data[start] == 48 and pos - start > 1) or (negative and value == 0):
        return -1, 0  # no digits, a leading zero, or "-0"
    return pos, -value if negative else value


@njit
def _bool(data, pos, end) -> tuple[int, int]:
    p = _expect(data, pos, end, _TRUE)
    if p >= 0:
        return p, 1
    return _expect(data, pos, end, _FALSE), 0


@njit
def _null(data, pos, end) -> bool:
    return _expect(data, pos, end, _NULL) >= 0


@njit
def _task(data, pos, end, table, lengths, count) -> tuple[int, int]:
    """A task string (letters, digits, '_'): (position after it, its code in the table)."""
    if pos >= end or data[pos] != 34:  # '"'
        return -1, 0
    start = pos + 1
    pos = start
    while pos < end and data[pos] != 34:
        c = data[pos]
        if not (65 <= c <= 90 or 97 <= c <= 122 or 48 <= c <= 57 or c == 95):
            return -1, 0  # anything else (escapes, non-ASCII) takes the strict path
        pos += 1
    n = pos - start
    if pos >= end or n > _MAX_TASK_LEN:
        return -1, 0
    for t in range(count[0]):
        if lengths[t] == n:
            same = True
            for k in range(n):
                if table[t, k] != data[start + k]:
                    same = False
                    break
            if same:
                return pos + 1, t
    t = count[0]
    if t >= _MAX_TASKS:
        return -1, 0
    for k in range(n):
        table[t, k] = data[start + k]
    lengths[t] = n
    count[0] = t + 1
    return pos + 1, t


@njit
def _agent(data, pos, end, step, row, cols, personality, table, lengths, count) -> int:
    """One agent object at ``pos`` into row ``row``; the position after it (−1: not canonical).

    The keys of :class:`record.episode.AgentStep` in their order, each value read where its key
    ends: ``task``, ``personality`` and ``memory`` may be null; the memory's fields are read (they
    must be canonical integers) but not kept."""
    cols[0, row] = step
    pos, cols[1, row] = _int(data, _expect(data, pos, end, _ID), end)
    pos, cols[2, row] = _int(data, _expect(data, pos, end, _X), end)
    pos, cols[3, row] = _int(data, _expect(data, pos, end, _Y), end)
    pos, cols[4, row] = _bool(data, _expect(data, pos, end, _HAS_FOOD), end)
    pos, cols[5, row] = _int(data, _expect(data, pos, end, _BATTERY), end)
    pos, cols[6, row] = _int(data, _expect(data, pos, end, _HEADING), end)
    pos = _expect(data, pos, end, _TASK)
    if _null(data, pos, end):
        pos, cols[7, row] = pos + 4, -1
    elif pos >= 0:
        pos, cols[7, row] = _task(data, pos, end, table, lengths, count)
    pos, cols[8, row] = _int(data, _expect(data, pos, end, _ACTION), end)
    pos, cols[9, row] = _int(data, _expect(data, pos, end, _REWARD), end)
    pos, cols[10, row] = _bool(data, _expect(data, pos, end, _VIRTUAL), end)
    pos = _expect(data, pos, end, _PERSONALITY)
    if _null(data, pos, end):
        pos, personality[row] = pos + 4, -1
    elif pos >= 0:
        if pos < end and data[pos] == 45:  # a negative personality would read as null
            return -1
        pos, personality[row] = _int(data, pos, end)
    pos = _expect(data, pos, end, _MEMORY)
    if _null(data, pos, end):
        pos += 4
    elif pos >= 0:
        pos, _value = _int(data, _expect(data, pos, end, _SUCCESS_X), end)
        pos, _value = _int(data, _expect(data, pos, end, _SUCCESS_Y), end)
        pos, _value = _int(data, _expect(data, pos, end, _FAILURE_X), end)
        pos, _value = _int(data, _expect(data, pos, end, _FAILURE_Y), end)
        pos, _value = _int(data, _expect(data, pos, end, _APPROACH), end)
        if pos < 0 or pos >= end or data[pos] != 125:  # '}' closes the memory
            return -1
        pos += 1
    if pos < 0 or pos >= end or data[pos] != 125:  # '}' ends the agent
        return -1
    return pos + 1


@njit
def _parse(data, starts, ends, cols, personality, table, lengths, count, message_steps, message_rows) -> int:
    """Parse every message ``data[starts[m]:ends[m]]`` into rows of ``cols`` (one column per
    :data:`COLUMNS` entry) and ``personality`` (−1: null), and each message's step number and number
    of agents; return the rows, or −1 at the first deviation from the canonical encoding."""
    data, starts, ends, cols, personality, table, lengths, count, message_steps, message_rows = borrowed(
        (data, starts, ends, cols, personality, table, lengths, count, message_steps, message_rows)
    )
    row = 0
    for m in range(starts.shape[0]):
        pos, end = starts[m], ends[m]
        first_row = row
        pos = _expect(data, pos, end, _STEP)
        if pos < 0:
            return -1
        pos, step = _int(data, pos, end)
        if pos < 0:
            return -1
        message_steps[m] = step
        pos = _expect(data, pos, end, _AGENTS)
        if pos < 0:
            return -1
        first = True
        while True:
            if pos < end and data[pos] == 93:  # ']' ends the agents
                pos += 1
                break
            if not first:
                if pos >= end or data[pos] != 44:  # ','
                    return -1
                pos += 1
            first = False
            if row >= cols.shape[1]:
                return -1
            pos = _agent(data, pos, end, step, row, cols, personality, table, lengths, count)
            if pos < 0:
                return -1
            row += 1
        if pos >= end or data[pos] != 125 or pos + 1 != end:  # '}' ends the message
            return -1
        message_rows[m] = row - first_row
    return row


@dataclass(frozen=True)
class StepColumns:
    """The ``/step`` messages of an episode as columns.

    Attributes:
        columns: ``int64``, :data:`COLUMNS` × rows (one row per agent per step; ``task`` as a code
            into ``tasks``, −1 for null).
        personality: each row's personality (−1: null).
        tasks: the task names the codes stand for.
        message_steps, message_rows: each message's ``step`` and number of agents.
    """

    columns: np.ndarray
    personality: np.ndarray
    tasks: list[str | None]
    message_steps: np.ndarray
    message_rows: np.ndarray

    def within_declared_ranges(self) -> bool:
        """Whether every value lies in the range its field declares (:func:`record.episode.schema.field_ranges`).

        Together with the canonical encoding :func:`parse_steps` accepts, this makes the parse a
        proof: msgspec's strict decoder accepts the same messages and reads the same values (the
        fields without a declared range — ``reward``, the memory — are plain integers, and the
        parser takes only integers well inside ``int64``)."""
        checks = [(self.columns[k], low, high) for k, low, high in _RANGES]
        checks.append((self.message_steps, *_STEP_RANGE))
        checks.append((self.personality[self.personality >= 0], *_PERSONALITY_RANGE))
        for values, low, high in checks:
            if values.size and ((low is not None and values.min() < low) or (high is not None and values.max() > high)):
                return False
        return True


Bound = float | None


def _declared_ranges() -> tuple[list[tuple[int, Bound, Bound]], tuple[Bound, Bound], tuple[Bound, Bound]]:
    """The declared ranges by column (``id`` is the ``agent`` column), of ``step``, of ``personality``."""
    from ..schema import AgentStep, Step, field_ranges

    agent = field_ranges(AgentStep)
    personality = agent.pop("personality", (None, None))
    columns = [(COLUMNS.index("agent" if name == "id" else name), low, high) for name, (low, high) in agent.items()]
    return columns, field_ranges(Step).get("step", (None, None)), personality


_RANGES, _STEP_RANGE, _PERSONALITY_RANGE = _declared_ranges()


def parse_steps(payloads: list[bytes]) -> StepColumns | None:
    """The ``/step`` messages ``payloads`` as columns, or None when one is not in Groundhog's own
    encoding (the caller then decodes them strictly)."""
    return parse_spans(*joined(payloads))


def parse_spans(data: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> StepColumns | None:
    """:func:`parse_steps` of the messages ``data[starts[m]:ends[m]]`` (bytes as ``uint8``; the
    spans :meth:`record.episode.Episode.payload_spans` gives, read where they lie)."""
    messages = starts.shape[0]
    # a /step message of n agents is at least 150 bytes per agent: this bounds the rows
    capacity = int((ends - starts).sum() // 100 + messages + 1)
    cols = np.empty((len(COLUMNS), capacity), dtype=np.int64)  # every row that counts is written in full
    personality = np.empty(capacity, dtype=np.int64)
    table = np.zeros((_MAX_TASKS, _MAX_TASK_LEN), dtype=np.uint8)
    task_lengths = np.zeros(_MAX_TASKS, dtype=np.int64)
    count = np.zeros(1, dtype=np.int64)
    message_steps = np.zeros(messages, dtype=np.int64)
    message_rows = np.zeros(messages, dtype=np.int64)
    rows = _parse(data, starts, ends, cols, personality, table, task_lengths, count, message_steps, message_rows)
    if rows < 0:
        return None
    tasks: list[str | None] = [bytes(table[t, : task_lengths[t]]).decode() for t in range(int(count[0]))]
    return StepColumns(cols[:, :rows], personality[:rows], tasks, message_steps, message_rows)


def step_columns(payloads: list[bytes]) -> tuple[np.ndarray, np.ndarray, list[str | None]] | None:
    """The rows of ``/step`` messages: ``(columns, personality, tasks)`` of :func:`parse_steps`, or
    None when a message is not in Groundhog's own encoding."""
    parsed = parse_steps(payloads)
    return None if parsed is None else (parsed.columns, parsed.personality, parsed.tasks)


def load_parser() -> None:
    """Load (or compile) the machine code of the parser and of the chunk walk that feeds it
    (:mod:`.chunk_walk`) in this process, so that worker processes forked afterwards share it
    instead of each loading numba's compiler and LLVM again."""
    from .chunk_walk import walk_chunks

    parse_steps([b"{}"])  # not a /step message: parsed (and refused) at once
    walk_chunks([(0, b"")], set(), lambda raw, pos: pos, MessageList())
