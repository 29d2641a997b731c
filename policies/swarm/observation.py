"""What an unknown-map (swarm) robot perceives each step (docs/models.md, “Swarm foraging world”).

The world builds, around the robot's cell, the (2r+1)² square of cells scanned x ascending then
y ascending, and lists for every cell what is there, in this order: a FOOD entry (with the food's
heading), a HOME entry, an OBSTACLE entry (static obstacles, and cells outside the map), and for
another robot a ROBOT entry carrying what it shares followed — unless it is a virtual (Groundhog
Day) agent — by an OBSTACLE entry. The order matters: obstacle avoidance processes the
blocked directions in submap order, duplicates included.

The compiled rules exchange the submap as rows of an ``int64`` array, one row per entry, columns
:data:`E_DX` … :data:`E_VIRTUAL` (a ROBOT row carries what the robot shares); :func:`entry_rows`
and :func:`entries_of` convert between rows and :class:`Entry` tuples.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from enum import IntEnum, unique
from typing import NamedTuple

import msgspec
import numpy as np

__all__ = [
    "ENTRY_FIELDS",
    "NO_MEMORY",
    "Entry",
    "EntryKind",
    "PerceivedRobot",
    "SharedMemory",
    "Sight",
    "SwarmObservation",
    "entries_of",
    "entry_rows",
]

#: Columns of an entry row: offset, kind, food heading; for a ROBOT: id, personality, has_food,
#: battery, the five memory fields and whether it is virtual.
E_DX, E_DY, E_KIND, E_HEADING, E_ID, E_PERSONALITY, E_HAS_FOOD, E_BATTERY, E_MEMORY, E_VIRTUAL = (
    0,
    1,
    2,
    3,
    4,
    5,
    6,
    7,
    8,
    13,
)
ENTRY_FIELDS = 14
#: Entry kinds as numbers (the values of :class:`EntryKind`).
K_FOOD, K_HOME, K_OBSTACLE, K_ROBOT = 0, 1, 2, 3


@unique
class EntryKind(IntEnum):
    FOOD = 0
    HOME = 1
    OBSTACLE = 2
    ROBOT = 3


class SharedMemory(msgspec.Struct, frozen=True, forbid_unknown_fields=True, gc=False):
    """An AT&E robot's memory as other robots can read it (−1 = unset)."""

    last_success_x: int
    last_success_y: int
    last_failure_x: int
    last_failure_y: int
    last_approach_dir: int


# SharedMemory is also the recorded type (``memory`` of ``/step``, ``heard`` of ``/interactions``):
# its name, fields and docstring are part of the embedded JSON Schema of every episode.

#: Nothing remembered yet.
NO_MEMORY = SharedMemory(-1, -1, -1, -1, -1)


class PerceivedRobot(NamedTuple):
    """Another robot in the perception window, with its current true shared state."""

    id: int
    personality: int
    has_food: bool
    battery: int
    memory: SharedMemory
    virtual: bool


class Entry(NamedTuple):
    """One submap entry: relative position, kind, and the food heading or the perceived robot."""

    dx: int
    dy: int
    kind: EntryKind
    value: int | PerceivedRobot | None = None


class SwarmObservation(NamedTuple):
    """The robot's own true state (pass-through estimation) and its perception submap."""

    x: int
    y: int
    has_food: bool
    battery: int
    entries: tuple[Entry, ...]


class Sight(NamedTuple):
    """What a robot perceives, as the compiled rules take it: the first ``n`` rows of ``entries``
    (columns ``E_…``)."""

    entries: np.ndarray
    n: int


def entry_rows(entries: Iterable[Entry], capacity: int = 0) -> tuple[np.ndarray, int]:
    """The entries as rows (at least ``capacity`` rows allocated) and their number."""
    items = list(entries)
    rows = np.zeros((max(capacity, len(items), 1), ENTRY_FIELDS), dtype=np.int64)
    for k, e in enumerate(items):
        rows[k, E_DX], rows[k, E_DY], rows[k, E_KIND] = e.dx, e.dy, int(e.kind)
        if e.kind is EntryKind.FOOD:
            rows[k, E_HEADING] = int(e.value)  # type: ignore[arg-type]
        elif e.kind is EntryKind.ROBOT:
            r = e.value
            assert isinstance(r, PerceivedRobot)
            rows[k, E_ID], rows[k, E_PERSONALITY] = r.id, r.personality
            rows[k, E_HAS_FOOD], rows[k, E_BATTERY], rows[k, E_VIRTUAL] = r.has_food, r.battery, r.virtual
            rows[k, E_MEMORY : E_MEMORY + 5] = msgspec.structs.astuple(r.memory)
    return rows, len(items)


def entries_of(rows: np.ndarray, n: int) -> tuple[Entry, ...]:
    """The first ``n`` rows as :class:`Entry` tuples."""
    out: list[Entry] = []
    for row in rows[:n].tolist():
        kind = EntryKind(row[E_KIND])
        value: int | PerceivedRobot | None = None
        if kind is EntryKind.FOOD:
            value = row[E_HEADING]
        elif kind is EntryKind.ROBOT:
            memory = SharedMemory(*row[E_MEMORY : E_MEMORY + 5])
            value = PerceivedRobot(
                row[E_ID], row[E_PERSONALITY], bool(row[E_HAS_FOOD]), row[E_BATTERY], memory, bool(row[E_VIRTUAL])
            )
        out.append(Entry(row[E_DX], row[E_DY], kind, value))
    return tuple(out)


def memory_row(memory: SharedMemory) -> Sequence[int]:
    """The five memory fields in order."""
    return msgspec.structs.astuple(memory)
