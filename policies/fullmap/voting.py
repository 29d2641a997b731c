"""Multi-model MDP: belief of the uncertainty model (BUM) and arbitration (docs/models.md, “Multi-model MDP”).

Every model T_k is solved offline into a policy; at run time each step

1. the BUM is updated with the executed transition: ``b_k <- b_k * T_k(s_prev, a_prev, s)``,
   then normalised. There is no floor: a model that gives the observed transition probability 0 is
   eliminated for good — T4 after a successful grab in the west cluster;
2. the models vote: majority vote (MV, +1 per model), weighted majority vote (WMV, +b_k),
   highest preference (HP, sum of Q_k) or weighted highest preference (WHP, sum of b_k Q_k), and
   the argmax is played, lowest action index on ties. HP/WHP read the Q entries of inadmissible
   actions as 0, as the original does, so they can pick GRAB while carrying.

The dissertation reports MV and WMV only; HP and WHP are extra arms.

A lone robot's recorded trial runs these rules compiled (:mod:`.compiled`), the same operations
in the same order; this class is the step-by-step face the environments drive.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..actions import Action
from ..bum import bum_update
from ..decision import Arbitration, Decision, FullMapObservation
from .model import FullMapMDP

__all__ = ["ARBITRATIONS", "MultiModelMDP", "SolvedModel"]

ARBITRATIONS = ("mv", "wmv", "hp", "whp")
_NUM_ACTIONS = len(Action)


@dataclass(frozen=True)
class SolvedModel:
    """One decision-maker of a multi-model MDP: its model and solved policy and Q values."""

    name: str
    mdp: FullMapMDP
    pi: np.ndarray
    Q: np.ndarray


class MultiModelMDP:
    """A multi-model MDP robot (personality 10).

    Args:
        models: the decision-makers (same state space), in vote order.
        arbitration: ``"mv"``, ``"wmv"``, ``"hp"`` or ``"whp"``.
    """

    def __init__(self, models: Sequence[SolvedModel], *, arbitration: str) -> None:
        if arbitration not in ARBITRATIONS:
            raise ValueError(f"arbitration must be one of {ARBITRATIONS}, got {arbitration!r}")
        if not models:
            raise ValueError("a multi-model MDP needs at least one model")
        sizes = {m.mdp.num_states for m in models}
        if len(sizes) != 1:
            raise ValueError(f"models disagree on the number of states: {sorted(sizes)}")
        self.models = tuple(models)
        self.arbitration = arbitration
        self._encoder = models[0].mdp
        # votes[s] = the action of every model's policy in state s
        self._votes: list[tuple[int, ...]] = list(zip(*(m.pi.tolist() for m in models), strict=True))
        # Each model's outcome arrays, read per step for the BUM update (not stacked: a stacked copy
        # of five models' outcomes costs 56 MB per decision-maker on the 5x5 map).
        self._outcomes = [(o.next1, o.p1, o.next2, o.p2) for o in (m.mdp.outcomes() for m in models)]
        self._weights: tuple[float, ...] = ()
        self._prev_state = -1
        self._prev_action = int(Action.STAY)

    @property
    def weights(self) -> tuple[float, ...]:
        """The current BUM."""
        return self._weights

    def reset(self, *, rng: np.random.Generator) -> None:
        """Uniform BUM, previous action STAY; the first observation sets the previous state."""
        n = len(self.models)
        self._weights = tuple([1.0 / n] * n)
        self._prev_state = -1
        self._prev_action = int(Action.STAY)

    def _likelihoods(self, s: int, a: int, s_next: int) -> list[float]:
        """T_k(s, a, s') of every model k (the sum over the outcomes landing in s')."""
        out = []
        for next1, p1, next2, p2 in self._outcomes:
            p = p1.item(s, a) if next1.item(s, a) == s_next else 0.0
            if next2.item(s, a) == s_next and p2.item(s, a) > 0.0:
                p += p2.item(s, a)
            out.append(p)
        return out

    def act(self, obs: FullMapObservation) -> Decision:
        s = self._encoder.index(obs.x, obs.y, obs.has_food, obs.battery, obs.food_mask)
        if self._prev_state < 0:
            self._prev_state = s  # the initial state is the stored previous state
        self._weights = bum_update(self._weights, self._likelihoods(self._prev_state, self._prev_action, s))
        votes = self._votes[s]
        scores = [0.0] * _NUM_ACTIONS
        method = self.arbitration
        if method == "mv":
            for a in votes:
                scores[a] += 1.0
        elif method == "wmv":
            for a, b in zip(votes, self._weights, strict=True):
                scores[a] += b
        else:
            for model, b in zip(self.models, self._weights, strict=True):
                scale = 1.0 if method == "hp" else b
                q = model.Q[s]
                for a in range(_NUM_ACTIONS):
                    scores[a] += scale * float(q[a])
        best = max(scores)
        chosen = scores.index(best)  # lowest index on ties
        self._prev_state = s
        self._prev_action = chosen
        info = Arbitration(method, votes, self._weights, tuple(scores), chosen)
        return Decision(chosen, None, info)
