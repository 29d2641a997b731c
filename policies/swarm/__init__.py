"""The swarm decision-maker: Ambiguity Trial and Error (AT&E) and its baseline (dissertation §4.8–4.20).

The robot does not know the map. Each step it receives a :class:`SwarmObservation` (its own state
and the perception submap around it) and answers with an action, the task of its search FSM, what
it wants recorded about the decision (:mod:`.notes`) and the memory it now shares with neighbours.
The rules are compiled (:mod:`.ate`, :mod:`.avoidance`, :mod:`.theta`) over the arrays of
:class:`SwarmState`; :class:`ATESearch` runs them for one robot from Python. The compiled modules
are imported on first use of their names, so the observation and memory types stay light.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from .knowledge import (
    AVOIDANCE_MODES,
    AfterDrop,
    ATEOptions,
    AvoidanceMode,
    ListenRule,
    SearchMPMRule,
    SwarmKnowledge,
    ThetaG,
)
from .notes import ApproachMPM, ApproachSampled, GoalSampled, Heard, Note, NoteLog, SearchMPM, notes_of
from .observation import (
    ENTRY_FIELDS,
    NO_MEMORY,
    Entry,
    EntryKind,
    PerceivedRobot,
    SharedMemory,
    Sight,
    SwarmObservation,
    entries_of,
    entry_rows,
)
from .state import TASK_NAMES, ATEArrays, SwarmState

if TYPE_CHECKING:
    from .ate import SwarmTask, act
    from .avoidance import avoid, blocked_directions, random_move
    from .robot import ATESearch

_LAZY = {
    "ATESearch": "robot",
    "SwarmTask": "ate",
    "act": "ate",
    "avoid": "avoidance",
    "blocked_directions": "avoidance",
    "random_move": "avoidance",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'policies.swarm' has no attribute {name!r}")
    return getattr(importlib.import_module(f".{module}", __name__), name)


__all__ = [
    "AVOIDANCE_MODES",
    "ENTRY_FIELDS",
    "NO_MEMORY",
    "TASK_NAMES",
    "ATEArrays",
    "ATEOptions",
    "ATESearch",
    "AfterDrop",
    "ApproachMPM",
    "ApproachSampled",
    "AvoidanceMode",
    "Entry",
    "EntryKind",
    "GoalSampled",
    "Heard",
    "ListenRule",
    "Note",
    "NoteLog",
    "PerceivedRobot",
    "SearchMPM",
    "SearchMPMRule",
    "SharedMemory",
    "Sight",
    "SwarmKnowledge",
    "SwarmObservation",
    "SwarmState",
    "SwarmTask",
    "ThetaG",
    "act",
    "avoid",
    "blocked_directions",
    "entries_of",
    "entry_rows",
    "notes_of",
    "random_move",
]
