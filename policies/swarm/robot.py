"""One AT&E robot driven step by step from Python (the live recorder, tests, ``check_policy``).

:class:`ATESearch` keeps one robot's state in a :class:`~policies.swarm.state.SwarmState` and runs
the compiled rules of :mod:`policies.swarm.ate` on each observation, so it decides exactly as the
robots of a compiled swarm trial do. Its draws come from the generator handed to :meth:`reset`
through a :class:`~policies.draws.Streams` (which reads raw words ahead from it).
"""

from __future__ import annotations

import numpy as np

from ..decision import Decision
from ..draws import Streams
from .ate import EXHAUSTED, LOG_FULL, STUCK, Scratch, SwarmTask, act
from .knowledge import ATEOptions, SwarmKnowledge
from .notes import NoteLog
from .observation import SharedMemory, Sight, SwarmObservation, entry_rows
from .state import (
    S_CELL_X,
    S_CELL_Y,
    S_FAILED_N,
    S_FAILED_SEARCHES,
    S_G_VALID,
    S_GOAL_X,
    S_GOAL_Y,
    S_HAS_GOAL,
    S_HAS_TARGET,
    S_HEARD_N,
    S_LOCAL,
    S_MEMORY,
    S_REACHED,
    S_TARGET_X,
    S_TARGET_Y,
    S_TASK,
    TASK_NAMES,
    SwarmState,
)
from .theta import search_weight

__all__ = ["ATESearch"]

_TASKS = [SwarmTask(name) for name in TASK_NAMES]
_SPEAKERS = 64


class ATESearch:
    """The AT&E search FSM of one robot (see :mod:`policies.swarm.ate` for the rules).

    Args:
        knowledge: the robot's static knowledge.
        options: behaviour switches (defaults: the code at HEAD, with local interactions).
    """

    def __init__(self, knowledge: SwarmKnowledge, options: ATEOptions | None = None) -> None:
        self.knowledge = knowledge
        self.options = options or ATEOptions()
        self._swarm = SwarmState([knowledge], [self.options], _SPEAKERS)
        self._notes = NoteLog.empty(256)
        self._streams: Streams | None = None
        side = 2 * knowledge.perception_range + 1
        self._capacity = side * side * 8 + 8
        self._scratch = Scratch.empty(self._capacity)

    def reset(self, *, rng: np.random.Generator) -> None:
        """Start a trial in SEARCH with empty memories; draws come from ``rng``."""
        self._streams = Streams([rng])
        self._swarm.reset()

    def act(self, obs: SwarmObservation) -> Decision:
        if self._streams is None:
            raise RuntimeError("call reset(rng=...) before act()")
        rows, n = entry_rows(obs.entries, self._capacity)
        if rows.shape[0] > self._scratch.visible.shape[0]:
            self._scratch = Scratch.empty(rows.shape[0])
        self._streams.ensure()
        self._notes.clear()
        draws = self._streams.draws
        action, task = act(
            0,
            obs.x,
            obs.y,
            obs.has_food,
            obs.battery,
            Sight(rows, n),
            0,
            self._swarm.packed,
            draws,
            0,
            self._notes,
            self._scratch,
        )
        if action == STUCK:
            raise RuntimeError(f"the AT&E FSM did not emit an action (stuck in {self.task})")
        if action in (EXHAUSTED, LOG_FULL):
            raise RuntimeError("the AT&E decision ran out of draws or note space")
        notes = tuple(note for _step, _agent, note in self._notes.notes())
        return Decision(int(action), TASK_NAMES[task], None, notes, self.memory)

    # -- the robot's state, read and written as Python values ---------------------------------------
    @property
    def _row(self) -> np.ndarray:
        return self._swarm.state[0]

    @property
    def task(self) -> SwarmTask:
        return _TASKS[int(self._row[S_TASK])]

    @task.setter
    def task(self, value: SwarmTask) -> None:
        self._row[S_TASK] = TASK_NAMES.index(value.value)

    @property
    def memory(self) -> SharedMemory:
        """What the robot shares: its last success and failure cells and its approach direction."""
        return SharedMemory(*(int(v) for v in self._row[S_MEMORY : S_MEMORY + 5]))

    @memory.setter
    def memory(self, value: SharedMemory) -> None:
        m = value
        self._row[S_MEMORY : S_MEMORY + 5] = (
            m.last_success_x,
            m.last_success_y,
            m.last_failure_x,
            m.last_failure_y,
            m.last_approach_dir,
        )
        self._row[S_G_VALID] = 0

    @property
    def heard(self) -> dict[int, SharedMemory]:
        """Speaker id → the memory taken from it, in the order first heard."""
        s = self._swarm
        return {
            int(s.heard_ids[0, k]): SharedMemory(*(int(v) for v in s.heard_memory[0, k]))
            for k in range(int(self._row[S_HEARD_N]))
        }

    @property
    def use_local_influence(self) -> bool:
        return bool(self._row[S_LOCAL])

    @property
    def failed_searches(self) -> int:
        return int(self._row[S_FAILED_SEARCHES])

    @property
    def failed_food(self) -> list[tuple[int, int]]:
        h = self.knowledge.height
        return [(int(c) // h, int(c) % h) for c in self._swarm.failed[0, : int(self._row[S_FAILED_N])]]

    @property
    def goal(self) -> tuple[int, int] | None:
        r = self._row
        return (int(r[S_GOAL_X]), int(r[S_GOAL_Y])) if r[S_HAS_GOAL] else None

    @property
    def target(self) -> tuple[int, int] | None:
        r = self._row
        return (int(r[S_TARGET_X]), int(r[S_TARGET_Y])) if r[S_HAS_TARGET] else None

    @target.setter
    def target(self, value: tuple[int, int] | None) -> None:
        r = self._row
        r[S_HAS_TARGET] = value is not None
        if value is not None:
            r[S_TARGET_X], r[S_TARGET_Y] = value

    @property
    def approach_cell(self) -> tuple[int, int]:
        return int(self._row[S_CELL_X]), int(self._row[S_CELL_Y])

    @approach_cell.setter
    def approach_cell(self, value: tuple[int, int]) -> None:
        self._row[S_CELL_X], self._row[S_CELL_Y] = value

    @property
    def reached(self) -> bool:
        return bool(self._row[S_REACHED])

    @reached.setter
    def reached(self, value: bool) -> None:
        self._row[S_REACHED] = value

    def _weights(self, obs: SwarmObservation) -> tuple[np.ndarray, np.ndarray]:
        """The θ_G map g and the search weights around the robot at (obs.x, obs.y) (for inspection)."""
        from .ate import _ensure_g

        s = self._swarm
        _ensure_g(0, s.packed)
        g = s.g[0].copy()
        w = np.array([[search_weight(g, x, y, obs.x, obs.y) for y in range(g.shape[1])] for x in range(g.shape[0])])
        return g, w
