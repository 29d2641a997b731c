"""Groundhog Day in the recorder: the seam a live trial sees its replayed agents through, and the
virtual swarm that serves them from prior episodes.

* :mod:`.virtual_agents` — the seam (:class:`VirtualAgents`, :class:`VirtualAgentsLoader`),
  declared once and typed; the world and the trial loops depend only on it;
* :mod:`.virtual_swarm` — recorded episodes served step by step as virtual agents
  (:class:`VirtualSwarm`, opened by :func:`load_virtual_swarm`).
"""

from .virtual_agents import VirtualAgents, VirtualAgentsLoader, VirtualNeighbour
from .virtual_swarm import REPLAYABLE_WORLDS, VirtualAgentState, VirtualSwarm, load_virtual_swarm

__all__ = [
    "REPLAYABLE_WORLDS",
    "VirtualAgentState",
    "VirtualAgents",
    "VirtualAgentsLoader",
    "VirtualNeighbour",
    "VirtualSwarm",
    "load_virtual_swarm",
]
