"""The finite-state-machine baseline of the single-robot study (Table 4.5.2).

Implements personality 1 of the dissertation code as it ran in April 2022 (docs/models.md,
“FSM baseline”), including its quirks, which produced the published baseline:

* SELECT_TARGET weighs every remaining food by ``1 / (d + 1)`` (Chebyshev distance) and samples
  one; the failed-location exclusion list exists but is disabled, and cluster knowledge is unused.
* "Two failed attempts" is effectively one: CONFIRM_COLLECT re-enters itself in the same step and
  increments the counter twice.
* The battery threshold is ``battery_size // 2``; below it the robot goes home.

``selection="nearest"`` gives personality 0 (deterministic nearest food, first in food order).
The full-map world has no obstacles or other robots, so obstacle avoidance never triggers and is
not applied here.

The machine itself is one compiled function over arrays (:func:`fsm_act`), so the UCT search's
FSM rollouts (:mod:`policies.fullmap.mcts`) run the very rule the baseline robot runs;
:class:`ForagingFSM` is its face for the step-by-step world loop.
"""

from __future__ import annotations

from enum import Enum, unique
from typing import NamedTuple

import numpy as np

from ..actions import Action
from ..decision import Decision, FullMapObservation
from ..draws import Draws, Streams
from ..geometry import chebyshev, move_toward
from ..jit import njit
from ..sampling import weighted_index
from .knowledge import FullMapKnowledge

__all__ = ["FSMArrays", "FSMTask", "ForagingFSM", "fsm_act", "fsm_reset"]


@unique
class FSMTask(Enum):
    SELECT_TARGET = "SELECT_TARGET"
    APPROACH = "APPROACH"
    GO_HOME = "GO_HOME"
    CONFIRM_COLLECT = "CONFIRM_COLLECT"
    GO_TO_INIT = "GO_TO_INIT"


#: Task codes of the compiled machine: the index in this tuple.
TASKS: tuple[FSMTask, ...] = tuple(FSMTask)
_SELECT_TARGET, _APPROACH, _GO_HOME, _CONFIRM_COLLECT, _GO_TO_INIT = range(5)
_SELECTIONS = ("weighted", "nearest")

# Columns of the machine's state row (``fsm``) and of its facts (``facts``).
_TASK, _FAILED, _TARGET = 0, 1, 2
_HOME_X, _HOME_Y, _INIT_X, _INIT_Y, _THRESHOLD, _NEAREST = range(6)
#: :func:`fsm_act`'s action when its draw stream ran out.
FSM_EXHAUSTED = -1


class FSMArrays(NamedTuple):
    """The facts the compiled machine reads, as one record of arrays: ``facts`` (home target,
    start cell, battery threshold, selection), ``food`` (F × 2 cells in food order), ``home_x`` /
    ``home_y`` (the home area's membership per coordinate, see :class:`policies.actions.HomeArea`)
    and ``weights`` (scratch for the selection's draw)."""

    facts: np.ndarray
    food: np.ndarray
    home_x: np.ndarray
    home_y: np.ndarray
    weights: np.ndarray

    @classmethod
    def of(cls, knowledge: FullMapKnowledge, selection: str) -> FSMArrays:
        """The arrays of a robot that knows ``knowledge`` and selects food by ``selection``."""
        hx, hy = knowledge.home_pos
        ix, iy = knowledge.init_pos
        nearest = int(selection == "nearest")
        facts = np.array([hx, hy, ix, iy, knowledge.battery_size // 2, nearest], dtype=np.int64)
        food = np.array(knowledge.food_cells, dtype=np.int64).reshape(-1, 2)
        home_x = np.zeros(knowledge.width, dtype=np.bool_)
        home_y = np.zeros(knowledge.height, dtype=np.bool_)
        for x, y in knowledge.home_cells:
            home_x[x], home_y[y] = True, True
        weights = np.zeros(max(1, len(knowledge.food_cells)), dtype=np.float64)
        return cls(facts, food, home_x, home_y, weights)


@njit
def fsm_reset(fsm: np.ndarray) -> None:
    """Start a trial (or a rollout): SELECT_TARGET, no failures, no target."""
    fsm[_TASK], fsm[_FAILED], fsm[_TARGET] = _SELECT_TARGET, 0, -1


@njit
def _select(x: int, y: int, mask: int, arrays: FSMArrays, draws: Draws, k: int) -> int:
    """SELECT_TARGET's choice among the foods still present: −1 when none is; nearest (first in
    food order on ties) or drawn with weight 1 / (d + 1); ``FSM_EXHAUSTED - 1`` when the stream ran
    out."""
    facts, food, weights = arrays.facts, arrays.food, arrays.weights
    count = 0
    best, best_d = -1, 0
    for i in range(food.shape[0]):
        if (mask >> i) & 1:
            d = chebyshev(x, y, food[i, 0], food[i, 1])
            if best < 0 or d < best_d:
                best, best_d = i, d
            weights[count] = 1.0 / (d + 1)
            count += 1
    if count == 0 or facts[_NEAREST]:
        return best
    j = weighted_index(draws, k, weights, count)
    if j < 0:
        return FSM_EXHAUSTED - 1
    for i in range(food.shape[0]):  # the j-th present food
        if (mask >> i) & 1:
            if j == 0:
                return i
            j -= 1
    return -1


@njit
def fsm_act(
    x: int, y: int, has_food: bool, battery: int, mask: int, fsm: np.ndarray, arrays: FSMArrays, draws: Draws, k: int
) -> tuple[int, int]:
    """Iterate the machine ``fsm`` (its state row) on the robot's state until it emits an action:
    ``(action, code of the task it was emitted from)``; action :data:`FSM_EXHAUSTED` when draw
    stream ``k`` ran out."""
    facts, food = arrays.facts, arrays.food
    while True:
        task = fsm[_TASK]
        if task == _SELECT_TARGET:
            fsm[_FAILED] = 0
            target = _select(x, y, mask, arrays, draws, k)
            if target < -1:
                return FSM_EXHAUSTED, task
            if target >= 0:
                fsm[_TARGET] = target
                fsm[_TASK] = _APPROACH
            else:
                fsm[_TASK] = _GO_TO_INIT
        elif task == _APPROACH:
            target = fsm[_TARGET]
            if battery < facts[_THRESHOLD]:
                fsm[_TASK] = _GO_HOME
            elif not (mask >> target) & 1:
                fsm[_TASK] = _SELECT_TARGET
            else:
                tx, ty = food[target, 0], food[target, 1]
                if x == tx and y == ty:
                    fsm[_TASK] = _CONFIRM_COLLECT
                    return 9, task  # GRAB
                return move_toward(x, y, tx, ty), task
        elif task == _GO_HOME:
            fsm[_FAILED] = 0
            if arrays.home_x[x] and arrays.home_y[y]:
                fsm[_TASK] = _SELECT_TARGET
                return (10 if has_food else 0), task  # DROP / STAY
            return move_toward(x, y, facts[_HOME_X], facts[_HOME_Y]), task
        elif task == _CONFIRM_COLLECT:
            if has_food:
                fsm[_TASK] = _GO_HOME
            else:
                fsm[_FAILED] += 1
                if fsm[_FAILED] >= 2:
                    fsm[_TASK] = _SELECT_TARGET
        else:  # GO_TO_INIT
            if battery > 1:
                return move_toward(x, y, facts[_INIT_X], facts[_INIT_Y]), task
            return 0, task  # STAY


class ForagingFSM:
    """FSM baseline for full-map foraging.

    Args:
        knowledge: the map facts the robot is given.
        selection: ``"weighted"`` (personality 1, default) or ``"nearest"`` (personality 0).
    """

    def __init__(self, knowledge: FullMapKnowledge, *, selection: str = "weighted") -> None:
        if selection not in _SELECTIONS:
            raise ValueError(f"selection must be one of {_SELECTIONS}, got {selection!r}")
        self.knowledge = knowledge
        self.selection = selection
        self.battery_threshold = knowledge.battery_size // 2
        self.arrays = FSMArrays.of(knowledge, selection)
        self._fsm = np.zeros(3, dtype=np.int64)
        self._streams: Streams | None = None
        fsm_reset(self._fsm)

    @property
    def _target(self) -> int:
        return int(self._fsm[_TARGET])

    @property
    def _failed(self) -> int:
        return int(self._fsm[_FAILED])

    def reset(self, *, rng: np.random.Generator) -> None:
        """Start a trial: FSM in SELECT_TARGET, draws from ``rng`` (read ahead through a stream)."""
        self._streams = Streams([rng], words=64)
        fsm_reset(self._fsm)

    def act(self, obs: FullMapObservation) -> Decision:
        """Iterate the FSM until it emits an action."""
        streams = self._streams
        if streams is None:
            raise RuntimeError("call reset(rng=...) before act()")
        streams.ensure(self.knowledge.num_food + 2)  # at most one draw per food still present
        action, task = fsm_act(
            obs.x, obs.y, bool(obs.has_food), obs.battery, obs.food_mask, self._fsm, self.arrays, streams.draws, 0
        )
        if action < 0:
            raise RuntimeError("the FSM's draw stream ran out")  # ensure() above rules this out
        return Decision(Action(action), TASKS[task].value)
