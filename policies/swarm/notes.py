"""What the AT&E search reports about its decisions (recorded on ``/ate`` and ``/interactions``)."""

from __future__ import annotations

from typing import NamedTuple

from .observation import SharedMemory

__all__ = ["ApproachMPM", "ApproachSampled", "GoalSampled", "Heard", "Note", "SearchMPM"]


class GoalSampled(NamedTuple):
    """A θ_G search goal was drawn."""

    x: int
    y: int


class ApproachSampled(NamedTuple):
    """θ_A was drawn with these weights over directions 1..8."""

    direction: int
    weights: tuple[float, ...]


class SearchMPM(NamedTuple):
    """The search MPM fired after ``empty_goals`` goals without food."""

    empty_goals: int


class ApproachMPM(NamedTuple):
    """θ_A was forgotten after a failed grab at (x, y)."""

    x: int
    y: int


class Heard(NamedTuple):
    """A snapshot of a neighbour's memory was taken."""

    speaker: int
    virtual: bool
    memory: SharedMemory


#: Anything the AT&E search reports about a decision.
Note = GoalSampled | ApproachSampled | SearchMPM | ApproachMPM | Heard
