"""The unknown-map swarm foraging world (25x25 maps; dissertation §4.8–4.16, spec ``foraging.md`` §2).

Rules (the simulator at HEAD unless an option says otherwise):

* **Perception** (§2.6): each robot sees the (2r+1)² square around it, r = ``perception_range``,
  scanned x then y; per cell a FOOD entry (with its heading), a HOME entry, an OBSTACLE entry
  for static obstacles and — ``out_of_map = "obstacle"``, since 2022-10-08 — for cells outside
  the map (``"omit"``: the earlier clipped window), and for another robot a ROBOT entry with its
  id, personality, has_food, battery and memory followed by an OBSTACLE entry unless it is a
  virtual agent. The same radius is the communication range.
* **Transition model B** (§2.8), robots one after another in id order, each seeing the moves of
  the robots before it: GRAB succeeds with the true probability of §2.1 (robot heading vs food
  heading) if the robot carries nothing, is alive and stands on food — a grab on an empty cell
  fails; DROP delivers when carrying at home (no battery condition); a dead robot cannot move; a
  move off the map does not move; a move into an obstacle or a real robot is refused (virtual
  agents never block).
* **Battery** (§2.8 step 7, §9 B17): decided by the cell *before* the move — on home it is
  refilled whatever the action, elsewhere every move action costs one even if the move was
  refused; so arriving home does not recharge until the next turn, and a robot reaching home with
  1 dies (−1000, once) and is revived on its next turn. A dead robot outside home stays where it is.
* **Food pushing** (§2.9, ``food_pushing``): a robot that actually moves onto food pushes it one
  cell further in its move direction with probability [0.5, 1, 0, 1, 0.5, 0, 1, 0][(d − h) mod 8]
  (d = move direction, h = its hidden heading), if that cell is inside the map, free of food,
  obstacles and real robots, and not home.
* **Heading changes** (§2.5): at the steps in ``heading_change_times``, at the start of its turn,
  a robot's hidden heading turns by +2 (90° CCW) with wrap (``heading_change = "plus4"``: the
  earlier +4 with a value above 8 reset to 1).
* **Reward and metrics**: as the full-map world (§2.11, §2.12).
* ``food_respawn``: after every step each empty original food cell gets its food back with
  probability 0.01 (no dissertation experiment uses it). ``terminal = "freeze"``: once every food
  is delivered (and respawn is off) the robots after the current one stop acting for good — the
  original's quirk, never reached on the 25x25 maps.
"""

from __future__ import annotations

from collections.abc import MutableMapping, Sequence

import numpy as np

from policies import DELTAS, Action, HomeArea
from policies.swarm import NO_MEMORY, Entry, EntryKind, PerceivedRobot, SharedMemory, SwarmObservation

from ..config.maps import GridMap
from ..config.scenario import HeadingChange, OutOfMap, SwarmScenario, Terminal
from ..episode.schema import BatteryDiedEvent, DeliveryEvent, Event, FoodPushedEvent, GrabEvent, HeadingChangedEvent
from .fullmap import true_grab_probability

__all__ = ["PUSH_PROBABILITY", "SwarmWorld", "heading_after_change", "heading_of", "listens"]

#: P(push) by (move direction − heading) mod 8 (§2.9).
PUSH_PROBABILITY = (0.5, 1.0, 0.0, 1.0, 0.5, 0.0, 1.0, 0.0)


def heading_of(personality: int) -> int:
    """The hidden heading of a swarm personality (§2.4): 13/16 → E (1), 14/17 → N (3), 15/18 → W (5)."""
    if not 13 <= personality <= 18:
        raise ValueError(f"swarm personalities are 13..18, got {personality}")
    return (1, 3, 5)[(personality - 13) % 3]


def listens(personality: int) -> bool:
    """Personalities 16–18 use local interactions; 13–15 are the baseline without them."""
    return personality >= 16


def heading_after_change(heading: int, rule: HeadingChange = "plus2") -> int:
    """The hidden heading after a heading change (§2.5)."""
    if rule == "plus2":
        h = heading + 2
        return h - 8 if h > 8 else h
    h = heading + 4
    return 1 if h > 8 else h


class CellGrid(MutableMapping):
    """A mapping cell → non-negative int kept, bit-packed, in a padded numpy grid shared by layers.

    The world's food (cell → heading), occupancy (cell → robot id) and static cells (home,
    obstacle, outside the map) share one ``int32`` grid, so the perception window is one slice of
    one array rather than (2r+1)² dictionary look-ups. A layer stores ``value + offset`` in the
    bits ``shift .. shift + bits``; 0 there means empty.
    """

    def __init__(self, array: np.ndarray, pad: int, *, shift: int, bits: int, offset: int = 0) -> None:
        self.array = array
        self.pad = pad
        self.shift = shift
        self.offset = offset
        self._mask = ((1 << bits) - 1) << shift
        self._limit = (1 << bits) - 1 - offset
        self._cells: dict[tuple[int, int], int] = {}

    def __getitem__(self, cell: tuple[int, int]) -> int:
        return self._cells[cell]

    def __setitem__(self, cell: tuple[int, int], value: int) -> None:
        if not 0 <= value <= self._limit:
            raise ValueError(f"value {value} does not fit the grid layer (0..{self._limit})")
        self._cells[cell] = value
        i, j = cell[0] + self.pad, cell[1] + self.pad
        self.array[i, j] = (int(self.array[i, j]) & ~self._mask) | ((value + self.offset) << self.shift)

    def __delitem__(self, cell: tuple[int, int]) -> None:
        del self._cells[cell]
        i, j = cell[0] + self.pad, cell[1] + self.pad
        self.array[i, j] = int(self.array[i, j]) & ~self._mask

    def __contains__(self, cell: object) -> bool:
        return cell in self._cells

    def get(self, cell, default=None):
        return self._cells.get(cell, default)

    def __iter__(self):
        return iter(self._cells)

    def __len__(self) -> int:
        return len(self._cells)


# Bit layout of the shared cell grid.
_FOOD_SHIFT, _FOOD_BITS = 0, 4
_HOME, _OBSTACLE, _OUTSIDE = 1 << 4, 1 << 5, 1 << 6
_ROBOT_SHIFT, _ROBOT_BITS = 8, 16


class _Robot:
    __slots__ = ("battery", "carrying", "has_food", "heading", "memory", "personality", "x", "y")

    def __init__(self, x: int, y: int, battery: int, heading: int, personality: int) -> None:
        self.x = x
        self.y = y
        self.has_food = False
        self.battery = battery
        self.heading = heading
        self.personality = personality
        self.memory: SharedMemory = NO_MEMORY
        self.carrying: tuple[int, int, int] | None = None  # origin cell and heading of the food carried


class SwarmWorld:
    """True dynamics of an unknown-map foraging trial.

    Args:
        grid: the map with the robots' start cells.
        battery_size: battery levels B (full = B − 1).
        personalities: personality of each robot, in id order.
        headings: hidden true heading of each robot.
        perception_range: radius r of the perception (and communication) window.
        rng: the world's generator (grabs, pushes, respawn).
        food_pushing, heading_change_times, heading_change, out_of_map, food_respawn, terminal,
        reward_fallthrough: the options of the module docstring.
    """

    def __init__(
        self,
        grid: GridMap,
        *,
        battery_size: int,
        personalities: Sequence[int],
        headings: Sequence[int],
        perception_range: int,
        rng: np.random.Generator,
        food_pushing: bool = True,
        heading_change_times: Sequence[int] = (),
        heading_change: HeadingChange = "plus2",
        out_of_map: OutOfMap = "obstacle",
        food_respawn: bool = False,
        terminal: Terminal = "freeze",
        reward_fallthrough: int = 0,
    ) -> None:
        n = len(grid.robots)
        if len(personalities) != n or len(headings) != n:
            raise ValueError(
                f"map {grid.name} has {n} robots, got {len(personalities)} personalities and {len(headings)} headings"
            )
        self.grid = grid
        self.width, self.height = grid.width, grid.height
        self.battery_size = battery_size
        self.perception_range = perception_range
        self.rng = rng
        self.food_pushing = food_pushing
        self.heading_change_times = frozenset(heading_change_times)
        self.heading_change = heading_change
        self.out_of_map = out_of_map
        self.food_respawn = food_respawn
        self.terminal = terminal
        self.reward_fallthrough = reward_fallthrough
        self.home = frozenset(grid.home)
        self.home_area = HomeArea(grid.home)
        #: The "at home" test (:class:`policies.HomeArea`).
        self.at_home = self.home_area.contains
        self.obstacles = frozenset(grid.obstacles)
        self.original_food = {(x, y): h for x, y, h in grid.food}
        pad = max(2, perception_range)
        self._pad = pad
        cells = np.full((self.width + 2 * pad, self.height + 2 * pad), _OUTSIDE, dtype=np.int32)
        cells[pad : pad + self.width, pad : pad + self.height] = 0
        for x, y in self.home:
            cells[x + pad, y + pad] |= _HOME
        for x, y in self.obstacles:
            cells[x + pad, y + pad] |= _OBSTACLE
        self._cells = cells
        self.food = CellGrid(cells, pad, shift=_FOOD_SHIFT, bits=_FOOD_BITS)
        for cell, h in self.original_food.items():
            self.food[cell] = h
        self.robots = [
            _Robot(x, y, battery_size - 1, h, p)
            for (x, y), h, p in zip(grid.robots, headings, personalities, strict=True)
        ]
        self.occupied = CellGrid(cells, pad, shift=_ROBOT_SHIFT, bits=_ROBOT_BITS, offset=1)
        for i, r in enumerate(self.robots):
            self.occupied[(r.x, r.y)] = i
        self.delivered = 0
        #: Replayed agents (Groundhog Day): (cell, perceived state); never obstacles, never moved here.
        self.virtual: Sequence[tuple[tuple[int, int], PerceivedRobot]] = ()

    @classmethod
    def for_scenario(cls, grid: GridMap, sc: SwarmScenario, rng: np.random.Generator) -> SwarmWorld:
        """The world a swarm scenario describes: its robots' personalities (and so hidden headings),
        perception range, battery and every world switch of the scenario."""
        personalities = sc.personalities
        return cls(
            grid, battery_size=sc.battery_size, personalities=personalities,
            headings=[heading_of(p) for p in personalities], perception_range=sc.perception_range, rng=rng,
            food_pushing=sc.food_pushing, heading_change_times=sc.heading_change_times,
            heading_change=sc.heading_change, out_of_map=sc.out_of_map, food_respawn=sc.food_respawn,
            terminal=sc.terminal, reward_fallthrough=sc.reward_fallthrough,
        )  # fmt: skip

    def inside(self, x: int, y: int) -> bool:
        return 0 <= x < self.width and 0 <= y < self.height

    # -- perception ---------------------------------------------------------------------------------
    def observe(self, robot: int) -> SwarmObservation:
        r = self.robots[robot]
        return SwarmObservation(r.x, r.y, r.has_food, r.battery, self.submap(r.x, r.y, self.perception_range, robot))

    def submap(self, qx: int, qy: int, radius: int, query: int = -1) -> tuple[Entry, ...]:
        """The perception entries around (qx, qy) (§2.6); ``query`` is the perceiving robot."""
        p = self._pad
        if radius > p:
            raise ValueError(f"perception radius {radius} exceeds the world's padding {p}")
        window = self._cells[qx + p - radius : qx + p + radius + 1, qy + p - radius : qy + p + radius + 1]
        side = 2 * radius + 1
        codes = window.ravel().tolist()
        nonempty = [k for k, code in enumerate(codes) if code]  # (numpy per-call overhead on 25 cells)
        virtual: dict[tuple[int, int], list[PerceivedRobot]] = {}
        if self.virtual:
            x0, x1, y0, y1 = qx - radius, qx + radius, qy - radius, qy + radius
            for (x, y), agent in self.virtual:
                if x0 <= x <= x1 and y0 <= y <= y1 and (x != qx or y != qy):
                    virtual.setdefault((x - qx, y - qy), []).append(agent)
            if virtual:
                nonempty = sorted(set(nonempty) | {(dx + radius) * side + dy + radius for dx, dy in virtual})
        entries: list[Entry] = []
        append = entries.append
        omit = self.out_of_map == "omit"
        for k in nonempty:
            dx, dy = k // side - radius, k % side - radius
            code = codes[k]
            if code & _OUTSIDE:
                if not omit:
                    append(Entry(dx, dy, EntryKind.OBSTACLE))
                continue
            h = code & 15
            if h:
                append(Entry(dx, dy, EntryKind.FOOD, h))
            if code & _HOME:
                append(Entry(dx, dy, EntryKind.HOME))
            if code & _OBSTACLE:
                append(Entry(dx, dy, EntryKind.OBSTACLE))
            other = (code >> _ROBOT_SHIFT) - 1
            if other >= 0 and other != query:
                o = self.robots[other]
                seen = PerceivedRobot(other, o.personality, o.has_food, o.battery, o.memory, False)
                append(Entry(dx, dy, EntryKind.ROBOT, seen))
                append(Entry(dx, dy, EntryKind.OBSTACLE))
            if virtual:
                for agent in virtual.get((dx, dy), ()):
                    append(Entry(dx, dy, EntryKind.ROBOT, agent))
        return tuple(entries)

    # -- dynamics -------------------------------------------------------------------------------------
    def _blocked(self, cell: tuple[int, int]) -> bool:
        return not self.inside(*cell) or cell in self.obstacles or cell in self.occupied

    def begin_turn(self, robot: int, step: int, events: list[Event]) -> None:
        """Heading change at the start of the robot's turn, if ``step`` is a change time."""
        if step in self.heading_change_times:
            r = self.robots[robot]
            old = r.heading
            r.heading = heading_after_change(old, self.heading_change)
            events.append(HeadingChangedEvent(step=step, agent=robot, old=old, new=r.heading))

    def apply(self, robot: int, action: int, step: int, events: list[Event]) -> int:
        """Execute ``action`` for ``robot`` with transition model B; append events; return the reward."""
        r = self.robots[robot]
        battery, had_food = r.battery, r.has_food
        start = (r.x, r.y)
        start_home = self.at_home(*start)
        if action == Action.GRAB:
            if not had_food and battery > 0 and start in self.food:
                heading = self.food[start]
                success = self.rng.random() < true_grab_probability(r.heading, heading)
                events.append(
                    GrabEvent(step=step, agent=robot, x=start[0], y=start[1], success=success, food_heading=heading)
                )
                if success:
                    r.has_food = True
                    del self.food[start]
                    r.carrying = (start[0], start[1], heading)
            elif not had_food:
                events.append(
                    GrabEvent(step=step, agent=robot, x=start[0], y=start[1], success=False, food_heading=None)
                )
        elif action == Action.DROP:
            if had_food and start_home:
                r.has_food = False
                self.delivered += 1
                fx, fy, fh = r.carrying if r.carrying is not None else (None, None, None)
                events.append(
                    DeliveryEvent(step=step, agent=robot, x=start[0], y=start[1], food_x=fx, food_y=fy, food_heading=fh)
                )
                r.carrying = None
        elif 1 <= action <= 8 and battery > 0:
            dx, dy = DELTAS[action]
            target = (start[0] + dx, start[1] + dy)
            if self.inside(*target) and target not in self.obstacles and target not in self.occupied:
                del self.occupied[start]
                self.occupied[target] = robot
                r.x, r.y = target
                if self.food_pushing and target in self.food:
                    self._push(robot, r, action, target, step, events)
        # Battery: decided by the cell before the move.
        if start_home:
            r.battery = self.battery_size - 1
        elif 1 <= action <= 8:
            r.battery = max(battery - 1, 0)
        # Reward (§2.11), first match wins.
        if r.battery == 0:
            if battery > 0:
                events.append(BatteryDiedEvent(step=step, agent=robot, x=r.x, y=r.y))
                return -1000
            return 0
        if 1 <= action <= 8:
            return -1
        if action == Action.STAY:
            return 0
        if action == Action.GRAB:
            if not r.has_food:
                return -20
            return 20 if not had_food else self.reward_fallthrough
        if action == Action.DROP and had_food and not r.has_food and start_home:
            return 100
        return self.reward_fallthrough

    def _push(
        self, index: int, r: _Robot, direction: int, cell: tuple[int, int], step: int, events: list[Event]
    ) -> None:
        p = PUSH_PROBABILITY[(direction - r.heading) % 8]
        u = self.rng.random()
        if u >= p:
            return
        dx, dy = DELTAS[direction]
        dest = (cell[0] + dx, cell[1] + dy)
        if dest in self.food or self._blocked(dest) or dest in self.home:
            return
        self.food[dest] = self.food.pop(cell)
        events.append(
            FoodPushedEvent(step=step, agent=index, from_x=cell[0], from_y=cell[1], to_x=dest[0], to_y=dest[1])
        )

    def frozen(self) -> bool:
        """The original's terminal quirk: everything delivered, no respawn → later robots stop acting."""
        return self.terminal == "freeze" and not self.food_respawn and self.delivered >= len(self.original_food)

    def end_step(self) -> None:
        """Food respawn after every robot has acted (if enabled)."""
        if self.food_respawn:
            for cell, heading in self.original_food.items():
                if cell not in self.food and self.rng.random() < 0.01:
                    self.food[cell] = heading
