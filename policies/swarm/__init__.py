"""The swarm decision-maker: Ambiguity Trial and Error (AT&E) and its baseline (dissertation §4.8–4.20).

The robot does not know the map. Each step it receives a :class:`SwarmObservation` (its own state
and the perception submap around it) and answers with an action, the task of its search FSM, what
it wants recorded about the decision (:mod:`.notes`) and the memory it now shares with neighbours.
"""

from .ate import SwarmTask, act
from .avoidance import AVOIDANCE_MODES, AvoidanceMode, avoid, blocked_directions, random_move
from .knowledge import AfterDrop, ATEOptions, ListenRule, SearchMPMRule, SwarmKnowledge, ThetaG
from .notes import ApproachMPM, ApproachSampled, GoalSampled, Heard, Note, NoteLog, SearchMPM, notes_of
from .observation import (
    ENTRY_FIELDS,
    NO_MEMORY,
    Entry,
    EntryKind,
    PerceivedRobot,
    SharedMemory,
    SwarmObservation,
    entries_of,
    entry_rows,
)
from .robot import ATESearch
from .state import TASK_NAMES, SwarmState

__all__ = [
    "ENTRY_FIELDS",
    "NoteLog",
    "SwarmState",
    "TASK_NAMES",
    "act",
    "entries_of",
    "entry_rows",
    "notes_of",
    "AfterDrop",
    "ATEOptions",
    "AvoidanceMode",
    "ListenRule",
    "SearchMPMRule",
    "ThetaG",
    "ATESearch",
    "AVOIDANCE_MODES",
    "ApproachMPM",
    "ApproachSampled",
    "Entry",
    "EntryKind",
    "GoalSampled",
    "Heard",
    "SharedMemory",
    "NO_MEMORY",
    "Note",
    "PerceivedRobot",
    "SearchMPM",
    "SwarmKnowledge",
    "SwarmObservation",
    "SwarmTask",
    "avoid",
    "blocked_directions",
    "random_move",
]
