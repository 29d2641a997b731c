"""What the AT&E search reports about its decisions (recorded on ``/ate`` and ``/interactions``).

The compiled rules append notes to a log (:func:`policies.swarm.ate.log_note`) — rows of an
``int64`` array, columns :data:`N_KIND` … (the θ_A weights of an ``ApproachSampled`` note in a
parallel ``float64`` array) — and :func:`notes_of` turns rows back into the named tuples below.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .observation import SharedMemory

__all__ = [
    "NOTE_FIELDS",
    "ApproachMPM",
    "ApproachSampled",
    "GoalSampled",
    "Heard",
    "Note",
    "NoteLog",
    "SearchMPM",
    "notes_of",
]

#: Note kinds in the log.
GOAL_SAMPLED, APPROACH_SAMPLED, SEARCH_MPM, APPROACH_MPM, HEARD = 0, 1, 2, 3, 4
#: Columns of a note row: kind, step, agent, then per kind — goal x, y; direction; empty goals;
#: failure x, y; speaker, virtual and the five memory fields heard.
N_KIND, N_STEP, N_AGENT, N_A, N_B, N_MEMORY = 0, 1, 2, 3, 4, 5
NOTE_FIELDS = 10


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


class NoteLog(NamedTuple):
    """A log of notes: ``rows`` (int64, :data:`NOTE_FIELDS` columns), ``weights`` (float64, 8 per
    row, for θ_A draws) and ``used`` (a one-element array: rows used). Compiled rules take it whole."""

    rows: np.ndarray
    weights: np.ndarray
    used: np.ndarray

    @classmethod
    def empty(cls, capacity: int) -> NoteLog:
        """A log with room for ``capacity`` notes."""
        return cls(
            np.zeros((capacity, NOTE_FIELDS), dtype=np.int64),
            np.zeros((capacity, 8), dtype=np.float64),
            np.zeros(1, dtype=np.int64),
        )

    def clear(self) -> None:
        self.used[0] = 0

    def notes(self, start: int = 0) -> list[tuple[int, int, Note]]:
        """``(step, agent, note)`` of the rows from ``start`` on."""
        return notes_of(self.rows, self.weights, start, int(self.used[0]))


def notes_of(rows: np.ndarray, weights: np.ndarray, start: int, end: int) -> list[tuple[int, int, Note]]:
    """``(step, agent, note)`` of log rows ``start … end − 1``."""
    out: list[tuple[int, int, Note]] = []
    for k in range(start, end):
        kind, step, agent, a, b = (int(v) for v in rows[k, :5])
        note: Note
        if kind == GOAL_SAMPLED:
            note = GoalSampled(a, b)
        elif kind == APPROACH_SAMPLED:
            note = ApproachSampled(a, tuple(weights[k].tolist()))
        elif kind == SEARCH_MPM:
            note = SearchMPM(a)
        elif kind == APPROACH_MPM:
            note = ApproachMPM(a, b)
        else:
            note = Heard(a, bool(b), SharedMemory(*(int(v) for v in rows[k, N_MEMORY : N_MEMORY + 5])))
        out.append((step, agent, note))
    return out
