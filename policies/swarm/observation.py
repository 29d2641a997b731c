"""What an unknown-map (swarm) robot perceives each step (spec ``foraging.md`` §2.6).

The world builds, around the robot's cell, the (2r+1)² square of cells scanned x ascending then
y ascending, and lists for every cell what is there, in this order: a FOOD entry (with the food's
heading), a HOME entry, an OBSTACLE entry (static obstacles, and cells outside the map), and for
another robot a ROBOT entry carrying what it shares followed — unless it is a virtual (Groundhog
Day) agent — by an OBSTACLE entry. The order matters: obstacle avoidance (§3.1) processes the
blocked directions in submap order, duplicates included.
"""

from __future__ import annotations

from enum import IntEnum, unique
from typing import NamedTuple

import msgspec

__all__ = ["NO_MEMORY", "Entry", "EntryKind", "PerceivedRobot", "SharedMemory", "SwarmObservation"]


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
