"""The single MDP robot of Table 4.5.2 (personality 7; docs/models.md, “MDP and value iteration”).

Each step it encodes its true state (the food bitmask refreshed from the map) and plays the solved
policy's action. Its hidden heading is invisible to it. A lone robot's recorded trial makes the
same lookup compiled (:mod:`.compiled`).
"""

from __future__ import annotations

import numpy as np

from ..decision import Decision, FullMapObservation
from .model import FullMapMDP

__all__ = ["MDPAgent"]


class MDPAgent:
    """Play a solved policy ``pi`` of ``mdp``."""

    def __init__(self, mdp: FullMapMDP, pi: np.ndarray) -> None:
        if pi.shape != (mdp.num_states,):
            raise ValueError(f"policy must have shape ({mdp.num_states},), got {pi.shape}")
        self.mdp = mdp
        #: The solved policy: the action of every state.
        self.pi = pi
        self._pi = [int(a) for a in pi]

    def reset(self, *, rng: np.random.Generator) -> None:
        """Deterministic policy: nothing to reset (``rng`` is accepted for a uniform interface)."""

    def act(self, obs: FullMapObservation) -> Decision:
        s = self.mdp.index(obs.x, obs.y, obs.has_food, obs.battery, obs.food_mask)
        return Decision(self._pi[s])
