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

The search is compiled (:mod:`policies.jit`): the tree lives in arrays — per node its state, its
visit count, per action n and q, and per (action, outcome) the child node — and the draws come
from a stream over the robot's generator (:mod:`policies.draws`), in the order listed above, so a
seed gives the same tree and the same actions as the step-by-step description. :class:`MCTS` is
the face that keeps the arrays, grows them and tops up the stream between iterations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..decision import Decision, FullMapObservation
from ..draws import STREAM_LEN, STREAM_POS, Draws, Streams, next_double, next_index
from ..jit import borrowed, njit
from .fsm import FSMArrays, fsm_act, fsm_reset
from .model import FullMapMDP

__all__ = ["MCTS", "MCTSAgent", "MCTSSettings", "SearchNode", "TabularModel"]

_ROLLOUTS = ("random", "safe-random", "fsm")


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
        if self.rollout not in _ROLLOUTS:
            raise ValueError(f"rollout must be 'random', 'safe-random' or 'fsm', got {self.rollout!r}")


class ModelArrays(NamedTuple):
    """An MDP in lookup form, as the compiled search takes it: per (state, action) both outcomes'
    next state, probability and reward (S × A × 2), the admissible and the "safe" actions (S × A),
    the terminal states, and the sizes that decode a state for the FSM rollout."""

    next: np.ndarray
    prob: np.ndarray
    reward: np.ndarray
    admissible: np.ndarray
    safe: np.ndarray
    terminal: np.ndarray
    dims: np.ndarray


class TabularModel:
    """An MDP in lookup form for the search: per (state, action) both outcomes' next state,
    probability and reward (``next``, ``prob``, ``reward``: S × A × 2), the admissible actions and
    the "safe" ones — none of whose outcomes is terminal, all admissible ones where no action is
    safe (S × A), the terminal states, and what the FSM rollout needs to decode a state."""

    def __init__(self, mdp: FullMapMDP) -> None:
        out = mdp.outcomes()
        adm = np.ascontiguousarray(mdp.admissible(), dtype=np.bool_)
        term = np.ascontiguousarray(mdp.terminal(), dtype=np.bool_)
        self.next = np.ascontiguousarray(np.stack([out.next1, out.next2], axis=-1), dtype=np.int64)
        self.prob = np.ascontiguousarray(np.stack([out.p1, out.p2], axis=-1), dtype=np.float64)
        self.reward = np.ascontiguousarray(np.stack([out.r1, out.r2], axis=-1), dtype=np.float64)
        self.admissible = adm
        self.terminal = term
        dies = term[out.next1] | ((out.p2 > 0) & term[out.next2])
        safe = adm & ~dies
        none_safe = ~safe.any(axis=1)
        safe[none_safe] = adm[none_safe]
        self.safe = np.ascontiguousarray(safe)
        self.dims = np.array([mdp.height, mdp.battery_size, mdp.num_masks], dtype=np.int64)
        self.fsm = FSMArrays.of(mdp.knowledge, "weighted")
        self.num_food = mdp.num_food
        #: The same arrays as one record, for the compiled search.
        self.packed = ModelArrays(self.next, self.prob, self.reward, adm, self.safe, term, self.dims)

    def actions(self, s: int) -> list[int]:
        """The admissible actions of state ``s``, in action order."""
        return np.flatnonzero(self.admissible[s]).tolist()

    def sample(self, s: int, a: int, u: float) -> tuple[int, float]:
        """The outcome of (s, a) for a uniform draw ``u``: (next state, reward)."""
        k = _outcome(self.prob, s, a, u)
        return int(self.next[s, a, k]), float(self.reward[s, a, k])


# -- the compiled search ---------------------------------------------------------------------------

# Rollout policies (MCTSSettings.rollout) and the search's answers.
_RANDOM, _SAFE_RANDOM, _FSM = 0, 1, 2
_DONE, _NEED_WORDS, _NEED_NODES, _EXHAUSTED, _NO_ACTION = 0, 1, 2, 3, 4
# The tree's counters (``meta``): nodes in use, the deepest simulation (samples drawn in one).
_COUNT, _DEEPEST = 0, 1


class Knobs(NamedTuple):
    """The search's settings as numbers: maximum depth M, exploration C, discount γ, the rollout
    policy's code and whether a value leaf is added at the depth limit."""

    depth: int
    exploration: float
    gamma: float
    rollout: int
    use_leaf: bool


class Tree(NamedTuple):
    """The search tree in arrays: per node its state, visit count, per action n and q, per (action,
    outcome) the child node (−1: none); ``meta`` the counters (nodes in use, deepest simulation)."""

    state: np.ndarray
    visits: np.ndarray
    n: np.ndarray
    q: np.ndarray
    child: np.ndarray
    meta: np.ndarray

    @classmethod
    def empty(cls, capacity: int, actions: int, meta: np.ndarray) -> Tree:
        """Room for ``capacity`` nodes of ``actions`` actions, counting into ``meta``."""
        return cls(
            np.zeros(capacity, dtype=np.int64),
            np.zeros(capacity, dtype=np.int64),
            np.zeros((capacity, actions), dtype=np.int64),
            np.zeros((capacity, actions), dtype=np.float64),
            np.full((capacity, actions, 2), -1, dtype=np.int64),
            meta,
        )


class Rollout(NamedTuple):
    """What a rollout reads besides the model: the leaf values V, and the FSM's state row and
    facts (the ``fsm`` rollout)."""

    values: np.ndarray
    fsm: np.ndarray
    fsm_arrays: FSMArrays


class SimPath(NamedTuple):
    """One simulation's path through the tree: per level the node, the action and the reward."""

    node: np.ndarray
    action: np.ndarray
    reward: np.ndarray


@njit
def _outcome(prob: np.ndarray, s: int, a: int, u: float) -> int:
    """Outcome 1 (index 0) when ``u`` falls under its probability or outcome 2 is impossible."""
    return 0 if u < prob[s, a, 0] or prob[s, a, 1] <= 0.0 else 1


@njit
def _kth(flags: np.ndarray, s: int, k: int) -> int:
    """The k-th action a with ``flags[s, a]``."""
    for a in range(flags.shape[1]):
        if flags[s, a]:
            if k == 0:
                return a
            k -= 1
    return -1


@njit
def _new_node(s: int, tree: Tree) -> int:
    meta = tree.meta
    i = meta[_COUNT]
    meta[_COUNT] = i + 1
    tree.state[i], tree.visits[i] = s, 0
    tree.n[i, :] = 0
    tree.q[i, :] = 0.0
    tree.child[i, :, :] = -1
    return i


@njit
def _select(node: int, st: int, adm: np.ndarray, tree: Tree, c: float, draws: Draws) -> int:
    """An untried action (uniformly among them, no draw when one is left), else the UCB1 argmax
    (first on ties); −1 when the stream ran out, −2 when the state has no action."""
    n, q = tree.n, tree.q
    untried = 0
    first_untried = -1
    for a in range(adm.shape[1]):
        if adm[st, a] and n[node, a] == 0:
            if untried == 0:
                first_untried = a
            untried += 1
    if untried == 1:
        return first_untried
    if untried > 1:
        j = next_index(draws, 0, untried)
        if j < 0:
            return -1
        for a in range(adm.shape[1]):
            if adm[st, a] and n[node, a] == 0:
                if j == 0:
                    return a
                j -= 1
    log_n = math.log(tree.visits[node])
    best, best_a = -math.inf, _kth(adm, st, 0)
    if best_a < 0:
        return -2
    for a in range(adm.shape[1]):
        if adm[st, a]:
            score = q[node, a] / n[node, a] + c * math.sqrt(log_n / n[node, a])
            if score > best:
                best, best_a = score, a
    return best_a


@njit
def _rollout_action(s: int, kind: int, model: ModelArrays, rollout: Rollout, draws: Draws) -> int:
    """The rollout policy's action in ``s`` (−1 when the stream ran out)."""
    if kind == _FSM:
        dims = model.dims
        rest, mask = divmod(s, dims[2])
        rest, battery = divmod(rest, dims[1])
        rest, has_food = divmod(rest, 2)
        x, y = divmod(rest, dims[0])
        a, _task = fsm_act(x, y, has_food == 1, battery, mask, rollout.fsm, rollout.fsm_arrays, draws, 0)
        return a
    flags = model.safe if kind == _SAFE_RANDOM else model.admissible
    count = 0
    for b in range(flags.shape[1]):
        if flags[s, b]:
            count += 1
    j = next_index(draws, 0, count)
    if j < 0:
        return -1
    return _kth(flags, s, j)


@njit
def _rollout(s: int, depth: int, knobs: Knobs, model: ModelArrays, rollout: Rollout, draws: Draws) -> tuple[float, int]:
    """The discounted return of ``depth`` rollout steps from ``s`` (stopping at a terminal state),
    plus γ^depth · V at the depth limit with a value leaf, and the steps taken (−1 when the stream
    ran out)."""
    total, discount = 0.0, 1.0
    kind = knobs.rollout
    if kind == _FSM:
        fsm_reset(rollout.fsm)
    term = model.terminal
    for step in range(depth):
        if term[s]:
            return total, step
        a = _rollout_action(s, kind, model, rollout, draws)
        if a < 0:
            return total, -1
        u = next_double(draws, 0)
        if u < 0.0:
            return total, -1
        k = _outcome(model.prob, s, a, u)
        r = model.reward[s, a, k]
        s = model.next[s, a, k]
        total += discount * r
        discount *= knobs.gamma
    if knobs.use_leaf and not term[s]:
        total += discount * rollout.values[s]
    return total, depth


@njit
def _back_up(ret: float, level: int, gamma: float, tree: Tree, path: SimPath) -> None:
    """Add the discounted return to every (node, action) on the path, deepest first."""
    for i in range(level - 1, -1, -1):
        if i < level - 1:
            ret = path.reward[i] + gamma * ret
        p, a = path.node[i], path.action[i]
        tree.visits[p] += 1
        tree.n[p, a] += 1
        tree.q[p, a] += ret


@njit
def _simulate(
    root: int, knobs: Knobs, model: ModelArrays, rollout: Rollout, tree: Tree, path: SimPath, draws: Draws
) -> bool:
    """One simulation from ``root``: select down the tree, expand one outcome and roll out from it
    (or stop at a terminal state or the depth limit), back the discounted return up the path.
    False when the stream ran out (or a state has no action)."""
    nxt, term, gamma = model.next, model.terminal, knobs.gamma
    node, d, level = root, knobs.depth, 0
    ret = 0.0
    samples = 0
    while True:
        st = tree.state[node]
        a = _select(node, st, model.admissible, tree, knobs.exploration, draws)
        if a < 0:
            return False
        u = next_double(draws, 0)
        if u < 0.0:
            return False
        k = _outcome(model.prob, st, a, u)
        s2, r = nxt[st, a, k], model.reward[st, a, k]
        samples += 1
        path.node[level], path.action[level], path.reward[level] = node, a, r
        level += 1
        slot = 0 if s2 == nxt[st, a, 0] else 1
        nxt_node = tree.child[node, a, slot]
        if term[s2]:
            ret = r
        elif d <= 1:
            ret = r + (gamma * rollout.values[s2] if knobs.use_leaf else 0.0)
        elif nxt_node < 0:
            tree.child[node, a, slot] = _new_node(s2, tree)
            tail, steps = _rollout(s2, d - 1, knobs, model, rollout, draws)
            if steps < 0:
                return False
            ret = r + gamma * tail
            samples += steps
        else:
            node, d = nxt_node, d - 1
            continue
        break
    tree.meta[_DEEPEST] = max(tree.meta[_DEEPEST], samples)
    _back_up(ret, level, gamma, tree, path)
    return True


@njit
def _iterate(
    iterations: int,
    need: int,
    root: int,
    knobs: Knobs,
    model: ModelArrays,
    rollout: Rollout,
    tree: Tree,
    path: SimPath,
    draws: Draws,
) -> tuple[int, int]:
    """Run up to ``iterations`` simulations: (status, simulations run). Stops early, before a
    simulation, when the tree has no room for a node or the stream fewer than ``need`` words."""
    knobs, model, rollout, tree, path, draws = borrowed((knobs, model, rollout, tree, path, draws))
    streams = draws.state
    for it in range(iterations):
        if tree.meta[_COUNT] >= tree.state.shape[0]:
            return _NEED_NODES, it
        if streams[0, STREAM_LEN] - streams[0, STREAM_POS] < need:
            return _NEED_WORDS, it
        if not _simulate(root, knobs, model, rollout, tree, path, draws):
            return _EXHAUSTED, it
    return _DONE, iterations


@njit
def _best(node: int, st: int, adm: np.ndarray, tree: Tree, by_visits: bool) -> int:
    """The tried root action with the best mean (ties: more visits), or the most visits (ties:
    better mean) with ``by_visits``; the first such action on full ties; −1 if none was tried."""
    n, q = tree.n, tree.q
    best_a, key1, key2 = -1, 0.0, 0.0
    for a in range(adm.shape[1]):
        if adm[st, a] and n[node, a] > 0:
            mean = q[node, a] / n[node, a]
            k1, k2 = (float(n[node, a]), mean) if by_visits else (mean, float(n[node, a]))
            if best_a < 0 or k1 > key1 or (k1 == key1 and k2 > key2):
                best_a, key1, key2 = a, k1, k2
    return best_a


class SearchNode:
    """A read-only view of one node of a search tree (for inspecting a search)."""

    __slots__ = ("_search", "index")

    def __init__(self, search: MCTS, index: int) -> None:
        self._search, self.index = search, index

    @property
    def state(self) -> int:
        return int(self._search.tree.state[self.index])

    @property
    def visits(self) -> int:
        return int(self._search.tree.visits[self.index])

    @property
    def n(self) -> dict[int, int]:
        """Visits of each tried action."""
        row = self._search.tree.n[self.index]
        return {int(a): int(row[a]) for a in np.flatnonzero(row)}

    @property
    def q(self) -> dict[int, float]:
        """Summed return of each tried action."""
        tree = self._search.tree
        row, q = tree.n[self.index], tree.q[self.index]
        return {int(a): float(q[a]) for a in np.flatnonzero(row)}

    @property
    def children(self) -> dict[tuple[int, int], SearchNode]:
        """The expanded outcomes: (action, next state) → node."""
        search, out = self._search, {}
        child, nxt = search.tree.child, search.model.next
        for a, k in zip(*np.nonzero(child[self.index] >= 0), strict=True):
            out[(int(a), int(nxt[self.state, a, k]))] = SearchNode(search, int(child[self.index, a, k]))
        return out

    def __eq__(self, other: object) -> bool:
        return isinstance(other, SearchNode) and other._search is self._search and other.index == self.index

    def __hash__(self) -> int:
        return hash((id(self._search), self.index))


class MCTS:
    """UCT over a :class:`TabularModel`; the tree persists between decisions (re-rooted by :meth:`advance`).

    Args:
        model: the decision-maker's model.
        settings: the search's knobs.
        rng: the generator every draw of the search comes from (read ahead through a stream: give
            the search a generator of its own).
        values: V of the model's value iteration: a simulation reaching the depth limit adds
            γ^M · V(s) (``leaf = "value-iteration"``); None: no leaf value.
    """

    def __init__(
        self, model: TabularModel, settings: MCTSSettings, rng: np.random.Generator, *, values: np.ndarray | None = None
    ) -> None:
        self.model, self.settings = model, settings
        kind = _ROLLOUTS.index(settings.rollout)
        self._knobs = Knobs(settings.depth, settings.exploration, settings.gamma, kind, values is not None)
        leaf = np.zeros(1, dtype=np.float64) if values is None else np.ascontiguousarray(values, dtype=np.float64)
        self._rollout = Rollout(leaf, np.zeros(3, dtype=np.int64), model.fsm)
        per_step = 3 + model.num_food if kind == _FSM else 2
        # Words one simulation may need beyond PCG64's rare rejections (one draw each), with room.
        self._need = settings.depth * per_step + 64
        self._streams = Streams([rng], words=max(4096, 4 * self._need))
        depth = settings.depth
        self._path = SimPath(
            np.zeros(depth, dtype=np.int64), np.zeros(depth, dtype=np.int64), np.zeros(depth, dtype=np.float64)
        )
        actions = model.admissible.shape[1]
        #: The search tree (grown when full).
        self.tree = Tree.empty(max(256, settings.iterations + 1), actions, np.zeros(2, dtype=np.int64))
        self._root = -1

    def _grow(self) -> None:
        old = self.tree
        self.tree = Tree.empty(2 * old.state.shape[0], old.n.shape[1], old.meta)
        for new, was in zip(self.tree[:5], old[:5], strict=True):
            new[: was.shape[0]] = was

    @property
    def root(self) -> SearchNode | None:
        """The current root (None before a search, or after re-rooting on an outcome never seen)."""
        return SearchNode(self, self._root) if self._root >= 0 else None

    @property
    def deepest(self) -> int:
        """The most samples any simulation of this tree drew (never more than the depth)."""
        return int(self.tree.meta[_DEEPEST])

    def search(self, s: int) -> int:
        """Run the simulations from ``s`` (re-using the tree if its root is ``s``) and choose an action."""
        model, settings = self.model, self.settings
        if self._root < 0 or self.tree.state[self._root] != s:
            if self.tree.meta[_COUNT] >= self.tree.state.shape[0]:
                self._grow()
            self._root = _new_node(s, self.tree)
        if model.terminal[s] or not model.admissible[s].any():
            return 0
        left = settings.iterations
        while left > 0:
            status, done = _iterate(
                left,
                self._need,
                self._root,
                self._knobs,
                model.packed,
                self._rollout,
                self.tree,
                self._path,
                self._streams.draws,
            )
            left -= done
            if status == _NEED_NODES:
                self._grow()
            elif status == _NEED_WORDS:
                self._streams.ensure(4 * self._need)
            elif status != _DONE:
                raise RuntimeError("the search's draw stream ran out within one simulation")
        a = _best(self._root, s, model.admissible, self.tree, settings.final == "visits")
        if a < 0:
            raise RuntimeError("no root action was tried")
        return a

    def advance(self, action: int, s_next: int) -> None:
        """Keep the subtree of the realised (action, next state); discard the rest."""
        root = self._root
        if root < 0:
            return
        st = self.tree.state[root]
        nxt, child = self.model.next, self.tree.child
        if nxt[st, action, 0] == s_next:
            self._root = int(child[root, action, 0])
        elif nxt[st, action, 1] == s_next:
            self._root = int(child[root, action, 1])
        else:
            self._root = -1


class MCTSAgent:
    """A full-map robot deciding by UCT on its own model (the decision-maker's T0 model by default).

    Args:
        mdp: the decision-maker's model.
        settings: the search's knobs; with ``leaf = "value-iteration"`` a simulation that reaches
            the depth limit adds γ^M · V(s) of ``values`` (the model's value-iteration solution).
        values: V of the model's value iteration (required for that leaf).
    """

    def __init__(
        self,
        mdp: FullMapMDP,
        settings: MCTSSettings,
        *,
        model: TabularModel | None = None,
        values: np.ndarray | None = None,
    ) -> None:
        if settings.leaf == "value-iteration" and values is None:
            raise ValueError("a value-iteration leaf needs the model's values")
        self.mdp = mdp
        self.settings = settings
        self.model = model if model is not None else TabularModel(mdp)
        self._values = values if settings.leaf == "value-iteration" else None
        self._search: MCTS | None = None
        self._last: int | None = None

    def reset(self, *, rng: np.random.Generator) -> None:
        self._search = MCTS(self.model, self.settings, rng, values=self._values)
        self._last = None

    def act(self, obs: FullMapObservation) -> Decision:
        assert self._search is not None, "reset() the agent first"
        s = self.mdp.index(obs.x, obs.y, obs.has_food, obs.battery, obs.food_mask)
        if self._last is not None:
            self._search.advance(self._last, s)  # re-root on what really happened
        a = self._search.search(s)
        self._last = a
        return Decision(a)
