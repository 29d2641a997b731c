"""The finite-state-machine baseline of the single-robot study (Table 4.5.2).

Implements personality 1 of the dissertation code as it ran in April 2022 (spec ``foraging.md``
§3.2), including its quirks, which produced the published baseline (§9 B10):

* SELECT_TARGET weighs every remaining food by ``1 / (d + 1)`` (Chebyshev distance) and samples
  one; the failed-location exclusion list exists but is disabled, and cluster knowledge is unused.
* "Two failed attempts" is effectively one: CONFIRM_COLLECT re-enters itself in the same step and
  increments the counter twice.
* The battery threshold is ``battery_size // 2``; below it the robot goes home.

``selection="nearest"`` gives personality 0 (deterministic nearest food, first in food order).
The full-map world has no obstacles or other robots, so obstacle avoidance never triggers and is
not applied here.
"""

from __future__ import annotations

from enum import Enum, unique

import numpy as np

from ..actions import Action
from ..decision import Decision, FullMapObservation
from ..geometry import chebyshev, move_toward
from ..sampling import weighted_index
from .knowledge import FullMapKnowledge

__all__ = ["FSMTask", "ForagingFSM"]


@unique
class FSMTask(Enum):
    SELECT_TARGET = "SELECT_TARGET"
    APPROACH = "APPROACH"
    GO_HOME = "GO_HOME"
    CONFIRM_COLLECT = "CONFIRM_COLLECT"
    GO_TO_INIT = "GO_TO_INIT"


_SELECTIONS = ("weighted", "nearest")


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
        self._rng: np.random.Generator | None = None
        self._task = FSMTask.SELECT_TARGET
        self._failed = 0
        self._target = -1

    def reset(self, *, rng: np.random.Generator) -> None:
        """Start a trial: FSM in SELECT_TARGET, draws from ``rng``."""
        self._rng = rng
        self._task = FSMTask.SELECT_TARGET
        self._failed = 0
        self._target = -1

    def act(self, obs: FullMapObservation) -> Decision:
        """Iterate the FSM until it emits an action."""
        if self._rng is None:
            raise RuntimeError("call reset(rng=...) before act()")
        k = self.knowledge
        T = FSMTask
        while True:
            task = self._task
            if task is T.SELECT_TARGET:
                self._failed = 0
                target = self._select(obs)
                if target >= 0:
                    self._target = target
                    self._task = T.APPROACH
                else:
                    self._task = T.GO_TO_INIT
            elif task is T.APPROACH:
                if obs.battery < self.battery_threshold:
                    self._task = T.GO_HOME
                elif not (obs.food_mask >> self._target) & 1:
                    self._task = T.SELECT_TARGET
                else:
                    tx, ty = k.food_cells[self._target]
                    if (obs.x, obs.y) == (tx, ty):
                        self._task = T.CONFIRM_COLLECT
                        return Decision(Action.GRAB, task.value)
                    return Decision(move_toward(obs.x, obs.y, tx, ty), task.value)
            elif task is T.GO_HOME:
                self._failed = 0
                if k.at_home(obs.x, obs.y):
                    self._task = T.SELECT_TARGET
                    return Decision(Action.DROP if obs.has_food else Action.STAY, task.value)
                hx, hy = k.home_pos
                return Decision(move_toward(obs.x, obs.y, hx, hy), task.value)
            elif task is T.CONFIRM_COLLECT:
                if obs.has_food:
                    self._task = T.GO_HOME
                else:
                    self._failed += 1
                    if self._failed >= 2:
                        self._task = T.SELECT_TARGET
            else:  # GO_TO_INIT
                if obs.battery > 1:
                    ix, iy = k.init_pos
                    return Decision(move_toward(obs.x, obs.y, ix, iy), task.value)
                return Decision(Action.STAY, task.value)

    def _select(self, obs: FullMapObservation) -> int:
        present = [i for i in range(self.knowledge.num_food) if (obs.food_mask >> i) & 1]
        if not present:
            return -1
        cells = self.knowledge.food_cells
        if self.selection == "nearest":
            return min(present, key=lambda i: chebyshev(obs.x, obs.y, *cells[i]))
        weights = [1.0 / (chebyshev(obs.x, obs.y, *cells[i]) + 1) for i in present]
        assert self._rng is not None
        return present[weighted_index(self._rng, weights)]
