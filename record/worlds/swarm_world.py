"""The swarm world of :mod:`record.worlds.swarm` driven from Python, one robot and call at a time.

:class:`SwarmWorld` holds the same arrays the compiled trial loop runs on and calls the same
compiled rules (perception, a robot's action, the end of a step), with dictionary-like views of
the grid's food and robot layers — for tests, the live recorder and anyone exploring the rules
interactively. There is one implementation of each rule: the one in :mod:`record.worlds.swarm`.
"""

from __future__ import annotations

from collections.abc import Iterator, MutableMapping, Sequence

import numpy as np
from msgspec.structs import astuple

from policies import HomeArea
from policies.draws import Streams
from policies.swarm import PerceivedRobot, SharedMemory, SwarmObservation, entries_of
from policies.swarm.observation import ENTRY_FIELDS

from ..config.maps import GridMap
from ..config.scenario import SwarmScenario
from ..episode.schema import Event
from .swarm import (
    FOOD_BITS,
    HOME,
    N_VIRTUAL,
    P_DELIVERED,
    P_PAD,
    R_BATTERY,
    R_HAS_FOOD,
    R_HEADING,
    R_PERSONALITY,
    R_X,
    R_Y,
    ROBOT_SHIFT,
    EventLog,
    SwarmArrays,
    SwarmRules,
    apply,
    begin_turn,
    end_step,
    frozen,
    heading_of,
    perceive,
)

__all__ = ["SwarmWorld"]


class _Layer(MutableMapping):
    """A view of one layer of the grid as a mapping cell → value (food heading, robot id)."""

    def __init__(self, world: SwarmWorld, shift: int, mask: int, offset: int) -> None:
        self._world, self._shift, self._mask, self._offset = world, shift, mask, offset

    def _code(self, cell: tuple[int, int]) -> int:
        w = self._world
        if not w.inside(*cell):
            return 0
        return int(w.arrays.cells[cell[0] + w.pad, cell[1] + w.pad])

    def __getitem__(self, cell: tuple[int, int]) -> int:
        v = (self._code(cell) >> self._shift) & self._mask
        if not v:
            raise KeyError(cell)
        return v - self._offset

    def __setitem__(self, cell: tuple[int, int], value: int) -> None:
        w = self._world
        i, j = cell[0] + w.pad, cell[1] + w.pad
        cells = w.arrays.cells
        cells[i, j] = (cells[i, j] & ~(self._mask << self._shift)) | ((value + self._offset) << self._shift)

    def __delitem__(self, cell: tuple[int, int]) -> None:
        if cell not in self:
            raise KeyError(cell)
        w = self._world
        w.arrays.cells[cell[0] + w.pad, cell[1] + w.pad] &= ~(self._mask << self._shift)

    def __contains__(self, cell: object) -> bool:
        return isinstance(cell, tuple) and bool((self._code(cell) >> self._shift) & self._mask)

    def __iter__(self) -> Iterator[tuple[int, int]]:
        w = self._world
        inner = w.arrays.cells[w.pad : w.pad + w.width, w.pad : w.pad + w.height]
        cells = np.argwhere((inner >> self._shift) & self._mask).tolist()
        return iter([(x, y) for x, y in cells])

    def __len__(self) -> int:
        return sum(1 for _ in self)


class _Robot:
    """A view of one robot's row."""

    def __init__(self, world: SwarmWorld, i: int) -> None:
        self._w, self._i = world, i

    def _get(self, col: int) -> int:
        return int(self._w.arrays.robots[self._i, col])

    def _set(self, col: int, value: int) -> None:
        self._w.arrays.robots[self._i, col] = int(value)

    x = property(lambda s: s._get(R_X), lambda s, v: s._set(R_X, v))
    y = property(lambda s: s._get(R_Y), lambda s, v: s._set(R_Y, v))
    battery = property(lambda s: s._get(R_BATTERY), lambda s, v: s._set(R_BATTERY, v))
    heading = property(lambda s: s._get(R_HEADING), lambda s, v: s._set(R_HEADING, v))
    personality = property(lambda s: s._get(R_PERSONALITY))
    has_food = property(lambda s: bool(s._get(R_HAS_FOOD)), lambda s, v: s._set(R_HAS_FOOD, v))

    @property
    def memory(self) -> SharedMemory:
        return SharedMemory(*(int(v) for v in self._w.arrays.memory[self._i]))

    @memory.setter
    def memory(self, m: SharedMemory) -> None:
        self._w.arrays.memory[self._i] = astuple(m)


class SwarmWorld:
    """True dynamics of an unknown-map foraging trial, driven from Python (same rules as the
    compiled trial loop).

    Args:
        grid: the map with the robots' start cells.
        rules: the world's switches (battery, perception range, pushing, heading changes, …).
        personalities: personality of each robot, in id order.
        headings: hidden true heading of each robot.
        rng: the world's generator (grabs, pushes, respawn).
    """

    def __init__(
        self,
        grid: GridMap,
        rules: SwarmRules,
        *,
        personalities: Sequence[int],
        headings: Sequence[int],
        rng: np.random.Generator,
    ) -> None:
        self.arrays = SwarmArrays(grid, personalities, headings, rules)
        self.rules = rules
        self.grid = grid
        self.width, self.height = grid.width, grid.height
        perception_range = rules.perception_range
        self.perception_range = perception_range
        self.pad = int(self.arrays.params[P_PAD])
        self.home_area = HomeArea(grid.home)
        #: The "at home" test (:class:`policies.HomeArea`).
        self.at_home = self.home_area.contains
        self.original_food = {(x, y): h for x, y, h in grid.food}
        self.food: MutableMapping[tuple[int, int], int] = _Layer(self, 0, FOOD_BITS, 0)
        self.occupied: MutableMapping[tuple[int, int], int] = _Layer(self, ROBOT_SHIFT, 0xFFFF, 1)
        self.robots = [_Robot(self, i) for i in range(len(grid.robots))]
        #: Replayed agents (Groundhog Day): (cell, perceived state); never obstacles, never moved here.
        self.virtual: Sequence[tuple[tuple[int, int], PerceivedRobot]] = ()
        self._streams = Streams([rng])
        side = 2 * perception_range + 1
        self._entries = np.zeros((side * side * 4, ENTRY_FIELDS), dtype=np.int64)
        self._events = EventLog.empty(64)

    @classmethod
    def for_scenario(cls, grid: GridMap, sc: SwarmScenario, rng: np.random.Generator) -> SwarmWorld:
        """The world a swarm scenario describes: its robots' personalities (and so hidden headings),
        perception range, battery and every world switch of the scenario."""
        personalities = sc.personalities
        headings = [heading_of(p) for p in personalities]
        return cls(grid, SwarmRules.of(sc), personalities=personalities, headings=headings, rng=rng)

    @property
    def home(self) -> frozenset[tuple[int, int]]:
        """The home cells of the map (a pushed food never lands on one)."""
        inner = self.arrays.cells[self.pad : self.pad + self.width, self.pad : self.pad + self.height]
        return frozenset((x, y) for x, y in np.argwhere(inner & HOME).tolist())

    @home.setter
    def home(self, cells: frozenset[tuple[int, int]]) -> None:
        inner = self.arrays.cells[self.pad : self.pad + self.width, self.pad : self.pad + self.height]
        inner &= ~HOME
        for x, y in cells:
            inner[x, y] |= HOME

    @property
    def delivered(self) -> int:
        return int(self.arrays.params[P_DELIVERED])

    def inside(self, x: int, y: int) -> bool:
        return 0 <= x < self.width and 0 <= y < self.height

    def _virtual_rows(self) -> np.ndarray:
        rows = np.zeros((max(1, len(self.virtual)), N_VIRTUAL), dtype=np.int64)
        for j, ((x, y), a) in enumerate(self.virtual):
            rows[j] = (x, y, a.id, a.personality, a.has_food, a.battery, *astuple(a.memory))
        return rows

    def observe(self, robot: int) -> SwarmObservation:
        need = self._entries.shape[0] + (2 * self.perception_range + 1) ** 2 * len(self.virtual)
        if need > self._entries.shape[0]:
            self._entries = np.zeros((need, ENTRY_FIELDS), dtype=np.int64)
        n = perceive(robot, self.arrays.packed, self._virtual_rows(), len(self.virtual), self._entries)
        r = self.arrays.robots[robot]
        entries = entries_of(self._entries, n)
        return SwarmObservation(int(r[R_X]), int(r[R_Y]), bool(r[R_HAS_FOOD]), int(r[R_BATTERY]), entries)

    def _drain(self, events: list[Event]) -> None:
        events.extend(self._events.events())
        self._events.clear()

    def begin_turn(self, robot: int, step: int, events: list[Event]) -> None:
        """Heading change at the start of the robot's turn, if ``step`` is a change time."""
        begin_turn(robot, step, self.arrays.packed, self._events)
        self._drain(events)

    def apply(self, robot: int, action: int, step: int, events: list[Event]) -> int:
        """Execute ``action`` for ``robot`` with transition model B; append events; return the reward."""
        self._streams.ensure()
        reward, status = apply(robot, action, step, self.arrays.packed, self._streams.draws, self._events)
        if status <= 0:
            raise RuntimeError("the world ran out of draws or event space")
        self._drain(events)
        return int(reward)

    def frozen(self) -> bool:
        """The original's terminal quirk: everything delivered, no respawn → later robots stop acting."""
        return bool(frozen(self.arrays.params))

    def end_step(self) -> None:
        """Food respawn after every robot has acted (if enabled)."""
        self._streams.ensure(len(self.arrays.food) + 1)
        if not end_step(self.arrays.packed, self._streams.draws):
            raise RuntimeError("the world ran out of draws")
