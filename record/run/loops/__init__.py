"""The trial loop of each world: full-map (:mod:`.fullmap`; a lone MDP or multi-model MDP robot's
trial compiled, :mod:`.fullmap_tables`), swarm, compiled (:mod:`.swarm`), traffic (:mod:`.traffic`).

Each loop gets the arm, its scenario, an open episode writer and the trial's generators, runs the
steps, writes their messages as they happen and returns the trial's summary.
"""

from .fullmap import act_fullmap, food_on_map, fullmap_summary, run_fullmap
from .steps import FoxgloveTopics, arbitration_message, note_message, write_step
from .swarm import SwarmKit, run_swarm
from .traffic import run_traffic, traffic_summary

__all__ = [
    "FoxgloveTopics",
    "SwarmKit",
    "act_fullmap",
    "arbitration_message",
    "food_on_map",
    "fullmap_summary",
    "note_message",
    "run_fullmap",
    "run_swarm",
    "run_traffic",
    "traffic_summary",
    "write_step",
]
