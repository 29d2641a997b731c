"""Monte Carlo tree search with UCB1 (UCT) for MDPs (dissertation §3.3.4, Alg. 3.3–3.5).

Each decision runs ``iterations`` simulations from the current state through a tree of decision
nodes (states) and their actions' explicit outcome (chance) children:

* **selection** — at a node whose every admissible action has been tried, the action maximising
  UCB1, ``q/n + C · sqrt(ln N / n)`` (the factor 2 of some texts is absorbed into C); an untried
  action (n = 0) always comes first, chosen uniformly among the untried ones;
* the action's outcome is drawn from the decision-maker's own model; an outcome not yet in the
  tree is **expanded** (a new node), and its value estimated by a **rollout** with the rollout
  policy (uniform over admissible actions by default) to the maximum depth M, plus a leaf
  heuristic (0 by default);
* **backup** — the discounted return is added to every (node, action) on the path.

The action played is the root child with the best *mean* value (``final = "mean"``) or the most
visits (``"visits"``) — not the summed q of Alg. 3.5, which with negative rewards favours the
least-visited child (spec note on the pseudo-code). After the real step, the subtree under the
realised (action, next state) becomes the new root and the rest is discarded (:meth:`advance`).
Returns are discounted by γ (default 0.9, the γ of the value iteration it is compared with;
γ = 1 gives the dissertation's undiscounted rollouts).

Rollouts: ``random`` (uniform over admissible actions), ``safe-random`` (uniform over the actions
none of whose outcomes is terminal, the default) or ``fsm`` (the single-robot FSM baseline acting
on decoded states); an optional leaf value at the depth limit (``leaf = "value-iteration"``: the
model's own VI values, i.e. MCTS as a sampled lookahead on top of value iteration).

The model is any MDP given by two-outcome arrays (:class:`policies.fullmap.model.ModelOutcomes`):
next states, probabilities and rewards of outcome 1 and 2, admissible actions and terminal states.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ..decision import Decision, FullMapObservation
from .model import FullMapMDP

__all__ = ["FSMRollout", "MCTS", "MCTSAgent", "MCTSSettings", "RolloutPolicy", "TabularModel"]


@dataclass(frozen=True)
class MCTSSettings:
    """UCT's knobs (spec names: N iterations, C, M maximum depth)."""

    iterations: int = 1000
    exploration: float = 50.0
    depth: int = 20
    gamma: float = 0.9
    final: str = "mean"
    rollout: str = "safe-random"
    leaf: str = "none"

    def __post_init__(self) -> None:
        if self.iterations < 1 or self.depth < 1:
            raise ValueError("iterations and depth must be at least 1")
        if self.final not in ("mean", "visits"):
            raise ValueError(f"final must be 'mean' or 'visits', got {self.final!r}")
        if not 0 < self.gamma <= 1:
            raise ValueError(f"gamma must lie in (0, 1], got {self.gamma}")
        if self.leaf not in ("none", "value-iteration"):
            raise ValueError(f"leaf must be 'none' or 'value-iteration', got {self.leaf!r}")
        if self.rollout not in ("random", "safe-random", "fsm"):
            raise ValueError(f"rollout must be 'random', 'safe-random' or 'fsm', got {self.rollout!r}")


class RolloutPolicy(Protocol):
    """A default policy for rollouts: ``begin`` starts a rollout, ``act`` picks the action of a state."""

    def begin(self, rng: np.random.Generator) -> None: ...

    def act(self, s: int) -> int: ...


class FSMRollout:
    """Roll out with the full-map FSM (the single-robot baseline) acting on decoded states."""

    def __init__(self, mdp: FullMapMDP) -> None:
        from .fsm import ForagingFSM

        self.mdp = mdp
        self.fsm = ForagingFSM(mdp.knowledge)

    def begin(self, rng: np.random.Generator) -> None:
        self.fsm.reset(rng=rng)

    def act(self, s: int) -> int:
        return int(self.fsm.act(FullMapObservation(*self.mdp.decode(s))).action)


class TabularModel:
    """An MDP in lookup form: per state, the admissible actions and each action's outcomes."""

    def __init__(self, mdp: FullMapMDP) -> None:
        out = mdp.outcomes()
        adm = mdp.admissible()
        term = mdp.terminal()
        self.terminal = term.tolist()
        self.actions = [np.flatnonzero(row).tolist() for row in adm]
        # Actions none of whose outcomes is terminal (the "safe" rollout's choices; all if none is).
        dies = term[out.next1] | ((out.p2 > 0) & term[out.next2])
        self.safe_actions = [
            np.flatnonzero(a & ~d).tolist() or np.flatnonzero(a).tolist() for a, d in zip(adm, dies, strict=True)
        ]
        self._n1, self._p1, self._r1 = out.next1.tolist(), out.p1.tolist(), out.r1.tolist()
        self._n2, self._p2, self._r2 = out.next2.tolist(), out.p2.tolist(), out.r2.tolist()

    def sample(self, s: int, a: int, u: float) -> tuple[int, float]:
        """The outcome of (s, a) for a uniform draw ``u``: (next state, reward)."""
        if u < self._p1[s][a] or self._p2[s][a] <= 0.0:
            return self._n1[s][a], self._r1[s][a]
        return self._n2[s][a], self._r2[s][a]


@dataclass
class _Node:
    state: int
    actions: list[int]
    visits: int = 0
    n: dict[int, int] = field(default_factory=dict)
    q: dict[int, float] = field(default_factory=dict)
    children: dict[tuple[int, int], _Node] = field(default_factory=dict)


class MCTS:
    """UCT over a :class:`TabularModel`; the tree persists between decisions (re-rooted by :meth:`advance`)."""

    def __init__(
        self,
        model: TabularModel,
        settings: MCTSSettings,
        rng: np.random.Generator,
        *,
        rollout: RolloutPolicy | None = None,
        heuristic: Callable[[int], float] | None = None,
    ) -> None:
        self.model, self.settings, self.rng = model, settings, rng
        self._rollout_policy = rollout
        self._heuristic = heuristic
        self.root: _Node | None = None

    def _node(self, s: int) -> _Node:
        return _Node(s, list(self.model.actions[s]))

    def search(self, s: int) -> int:
        """Run the simulations from ``s`` (re-using the tree if its root is ``s``) and choose an action."""
        if self.root is None or self.root.state != s:
            self.root = self._node(s)
        root = self.root
        if self.model.terminal[s] or not root.actions:
            return 0
        for _ in range(self.settings.iterations):
            self._simulate(root, self.settings.depth)
        return self.best(root)

    def best(self, node: _Node) -> int:
        tried = [a for a in node.actions if node.n.get(a)]
        if self.settings.final == "visits":
            return max(tried, key=lambda a: (node.n[a], node.q[a] / node.n[a]))
        return max(tried, key=lambda a: (node.q[a] / node.n[a], node.n[a]))

    def advance(self, action: int, s_next: int) -> None:
        """Keep the subtree of the realised (action, next state); discard the rest."""
        child = self.root.children.get((action, s_next)) if self.root is not None else None
        self.root = child

    def _select(self, node: _Node) -> int:
        untried = [a for a in node.actions if a not in node.n]
        if untried:
            return untried[int(self.rng.integers(len(untried)))] if len(untried) > 1 else untried[0]
        c, log_n = self.settings.exploration, math.log(node.visits)
        best, best_a = -math.inf, node.actions[0]
        for a in node.actions:
            n = node.n[a]
            score = node.q[a] / n + c * math.sqrt(log_n / n)
            if score > best:
                best, best_a = score, a
        return best_a

    def _simulate(self, node: _Node, depth: int) -> float:
        model, gamma = self.model, self.settings.gamma
        a = self._select(node)
        s2, r = model.sample(node.state, a, self.rng.random())
        key = (a, s2)
        child = node.children.get(key)
        if model.terminal[s2]:
            ret = r
        elif depth <= 1:
            ret = r + (gamma * self._heuristic(s2) if self._heuristic is not None else 0.0)
        elif child is None:
            child = node.children[key] = self._node(s2)
            ret = r + gamma * self._rollout(s2, depth - 1)
        else:
            ret = r + gamma * self._simulate(child, depth - 1)
        node.visits += 1
        node.n[a] = node.n.get(a, 0) + 1
        node.q[a] = node.q.get(a, 0.0) + ret
        return ret

    def _rollout(self, s: int, depth: int) -> float:
        model, gamma, rng = self.model, self.settings.gamma, self.rng
        total, discount = 0.0, 1.0
        safe = self.settings.rollout == "safe-random"
        policy = self._rollout_policy
        if policy is not None:
            policy.begin(rng)
        for _ in range(depth):
            if model.terminal[s]:
                return total
            actions = model.safe_actions[s] if safe else model.actions[s]
            a = policy.act(s) if policy is not None else actions[int(rng.integers(len(actions)))]
            s, r = model.sample(s, a, rng.random())
            total += discount * r
            discount *= gamma
        if self._heuristic is not None and not model.terminal[s]:
            total += discount * self._heuristic(s)
        return total


class MCTSAgent:
    """A full-map robot deciding by UCT on its own model (the decision-maker's T0 model by default).

    Args:
        mdp: the decision-maker's model.
        settings: the search's knobs; with ``leaf = "value-iteration"`` a simulation that reaches
            the depth limit adds γ^M · V(s) of ``values`` (the model's value-iteration solution).
        values: V of the model's value iteration (required for that leaf).
    """

    def __init__(self, mdp: FullMapMDP, settings: MCTSSettings, *, model: TabularModel | None = None,
                 values: np.ndarray | None = None) -> None:  # fmt: skip
        if settings.leaf == "value-iteration" and values is None:
            raise ValueError("a value-iteration leaf needs the model's values")
        self.mdp = mdp
        self.settings = settings
        self.model = model if model is not None else TabularModel(mdp)
        self._values = values.tolist() if values is not None else None
        self._search: MCTS | None = None
        self._last: int | None = None

    def reset(self, *, rng: np.random.Generator) -> None:
        rollout = FSMRollout(self.mdp) if self.settings.rollout == "fsm" else None
        values = self._values
        heuristic = values.__getitem__ if values is not None and self.settings.leaf == "value-iteration" else None
        self._search = MCTS(self.model, self.settings, rng, rollout=rollout, heuristic=heuristic)
        self._last = None

    def act(self, obs: FullMapObservation) -> Decision:
        assert self._search is not None, "reset() the agent first"
        s = self.mdp.index(obs.x, obs.y, obs.has_food, obs.battery, obs.food_mask)
        if self._last is not None:
            self._search.advance(self._last, s)  # re-root on what really happened
        a = self._search.search(s)
        self._last = a
        return Decision(a)
