"""The worlds: the true dynamics each decision-maker faces (it never sees them).

* :mod:`.fullmap` — the 5x5 single-robot world (transition model A, dissertation §4.4–4.7);
* :mod:`.swarm` — the 25x25 unknown-map swarm world (transition model B, §4.8–4.20);
* :mod:`.real` — the real robot's interface rules: metric poses to cells, batteries, rewards (§4.21–4.22);
* :mod:`.traffic` — the traffic-signal intersection (Appendix A).
"""

from .fullmap import FullMapWorld, fullmap_knowledge, true_grab_probability
from .real import CELL_SIZE, ROBOT_Y_OFFSET, PoseGrid, RealOutcome, real_outcome
from .swarm import PUSH_PROBABILITY, SwarmRules, heading_after_change, heading_of, listens
from .swarm_world import SwarmWorld
from .traffic import TrafficWorld

__all__ = [
    "CELL_SIZE",
    "PUSH_PROBABILITY",
    "ROBOT_Y_OFFSET",
    "FullMapWorld",
    "PoseGrid",
    "RealOutcome",
    "SwarmRules",
    "SwarmWorld",
    "TrafficWorld",
    "fullmap_knowledge",
    "heading_after_change",
    "heading_of",
    "listens",
    "real_outcome",
    "true_grab_probability",
]
