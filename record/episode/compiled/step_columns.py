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

__all__ = ["COLUMNS", "StepColumns", "load_parser", "parse_spans", "parse_steps", "step_columns"]

#: The columns :func:`step_columns` returns, in order.
COLUMNS = ("step", "agent", "x", "y", "has_food", "battery", "heading", "task", "action", "reward", "virtual")

_MAX_TASKS, _MAX_TASK_LEN = 64, 64
_INT_MIN, _INT_MAX = -(2**62), 2**62  # well inside int64: larger values take the strict path


def _text(s: str) -> np.ndarray:
    return np.frombuffer(s.encode(), dtype=np.uint8).copy()


_STEP = _text('{"step":')
_AGENTS = _text(',"agents":[')


def _table(keys: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """The keys' bytes one after another, and where each starts (one more entry: the end)."""
    texts = [k.encode() for k in keys]
    return np.frombuffer(b"".join(texts), dtype=np.uint8).copy(), np.cumsum([0, *map(len, texts)]).astype(np.int64)


# The agent object, key by key: the key's bytes (with the ',' or '{' before it) and what follows it.
_INT, _BOOL, _TASK, _PERSONALITY, _MEMORY, _MEMORY_INT = 0, 1, 2, 3, 4, 5
_FIELDS = (
    ('{"id":', _INT, 1),
    (',"x":', _INT, 2),
    (',"y":', _INT, 3),
    (',"has_food":', _BOOL, 4),
    (',"battery":', _INT, 5),
    (',"heading":', _INT, 6),
    (',"task":', _TASK, 7),
    (',"action":', _INT, 8),
    (',"reward":', _INT, 9),
    (',"virtual":', _BOOL, 10),
    (',"personality":', _PERSONALITY, -1),
    (',"memory":', _MEMORY, -1),
    ('{"last_success_x":', _MEMORY_INT, -1),
    (',"last_success_y":', _MEMORY_INT, -1),
    (',"last_failure_x":', _MEMORY_INT, -1),
    (',"last_failure_y":', _MEMORY_INT, -1),
    (',"last_approach_dir":', _MEMORY_INT, -1),
)
_KEY_BYTES, _KEY_AT = _table([f[0] for f in _FIELDS])
_KIND = np.array([f[1] for f in _FIELDS], dtype=np.int64)
_COLUMN = np.array([f[2] for f in _FIELDS], dtype=np.int64)
_N_FIELDS = len(_FIELDS)
_TRUE, _FALSE, _NULL = _text("true"), _text("false"), _text("null")


@njit
def _expect(data, pos, end, text) -> int:
    """Position after ``text`` at ``pos``, or −1 when the bytes differ."""
    n = text.shape[0]
    if pos + n > end:
        return -1
    for k in range(n):
        if data[pos + k] != text[k]:
            return -1
    return pos + n


@njit
def _int(data, pos, end) -> tuple[int, int]:
    """A canonical JSON integer at ``pos``: (position after it, value); position −1 if not one."""
    negative = False
    if pos < end and data[pos] == 45:  # '-'
        negative = True
        pos += 1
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
    p = _expect(data, pos, end, _FALSE)
    return p, 0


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

    One pass over the fields in their order (:data:`_FIELDS`), each value read where its key ends,
    in one function: a call per field would cost more than reading it, and numba's inlining of
    helpers costs more to compile than it saves (half a minute and a gigabyte, measured)."""
    cols[0, row] = step
    memory = False  # the memory is an object (not null): its '}' closes it after its fields
    k = 0
    while k < _N_FIELDS:
        start, n = _KEY_AT[k], _KEY_AT[k + 1] - _KEY_AT[k]
        if pos + n > end:
            return -1
        for q in range(n):
            if data[pos + q] != _KEY_BYTES[start + q]:
                return -1
        pos += n
        kind = _KIND[k]
        k += 1
        if kind >= _TASK and kind <= _MEMORY and _expect(data, pos, end, _NULL) >= 0:
            pos += 4
            if kind == _TASK:
                cols[7, row] = -1
            elif kind == _PERSONALITY:
                personality[row] = -1
            else:
                k = _N_FIELDS  # no memory fields
            continue
        if kind == _MEMORY:
            memory = True  # its fields follow: the next key opens the object
        elif kind == _BOOL:
            pos, flag = _bool(data, pos, end)
            if pos < 0:
                return -1
            cols[_COLUMN[k - 1], row] = flag
        elif kind == _TASK:
            pos, code = _task(data, pos, end, table, lengths, count)
            if pos < 0:
                return -1
            cols[7, row] = code
        else:  # a canonical JSON integer (:func:`_int`, written out here: it is read 14 times an agent)
            negative = pos < end and data[pos] == 45  # '-'
            pos += negative
            digits = pos
            value = 0
            while pos < end and 48 <= data[pos] <= 57:
                value = value * 10 + (data[pos] - 48)
                pos += 1
                if value > _INT_MAX:
                    return -1
            if pos == digits or (data[digits] == 48 and pos - digits > 1) or (negative and value == 0):
                return -1
            if kind == _INT:
                cols[_COLUMN[k - 1], row] = -value if negative else value
            elif kind == _PERSONALITY:
                if negative:  # a negative personality would read as null
                    return -1
                personality[row] = value
    if memory:
        if pos >= end or data[pos] != 125:  # '}' closes the memory
            return -1
        pos += 1
    if pos >= end or data[pos] != 125:  # '}' ends the agent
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
    lengths = np.array(list(map(len, payloads)), dtype=np.int64)
    ends = np.cumsum(lengths)
    return parse_spans(np.frombuffer(b"".join(payloads) or b" ", dtype=np.uint8), ends - lengths, ends)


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
    from ..container.message_list import MessageList
    from .chunk_walk import walk_chunks

    parse_steps([b"{}"])  # not a /step message: parsed (and refused) at once
    walk_chunks([(0, b"")], set(), lambda raw, pos: pos, MessageList())
