"""The unknown-map swarm foraging world (25x25 maps; dissertation §4.8–4.16; docs/models.md).

Rules (the simulator at HEAD unless an option says otherwise):

* **Perception**: each robot sees the (2r+1)² square around it, r = ``perception_range``,
  scanned x then y; per cell a FOOD entry (with its heading), a HOME entry, an OBSTACLE entry
  for static obstacles and — ``out_of_map = "obstacle"``, since 2022-10-08 — for cells outside
  the map (``"omit"``: the earlier clipped window), and for another robot a ROBOT entry with its
  id, personality, has_food, battery and memory followed by an OBSTACLE entry unless it is a
  virtual agent. The same radius is the communication range.
* **Transition model B**, robots one after another in id order, each seeing the moves of
  the robots before it: GRAB succeeds with the true probability of the grab table (robot heading vs food
  heading) if the robot carries nothing, is alive and stands on food — a grab on an empty cell
  fails; DROP delivers when carrying at home (no battery condition); a dead robot cannot move; a
  move off the map does not move; a move into an obstacle or a real robot is refused (virtual
  agents never block).
* **Battery**: decided by the cell *before* the move — on home it is
  refilled whatever the action, elsewhere every move action costs one even if the move was
  refused; so arriving home does not recharge until the next turn, and a robot reaching home with
  1 dies (−1000, once) and is revived on its next turn. A dead robot outside home stays where it is.
  ``battery_rule = "after-move"``: the real robot's interface (dissertation §4.21; the same rule as
  :mod:`record.worlds.real`) — the cell the robot stands on *after* its action decides: arriving
  home refills at once, leaving home costs one.
* **Food pushing** (``food_pushing``): a robot that actually moves onto food pushes it one
  cell further in its move direction with probability [0.5, 1, 0, 1, 0.5, 0, 1, 0][(d − h) mod 8]
  (d = move direction, h = its hidden heading), if that cell is inside the map, free of food,
  obstacles and real robots, and not a home cell.
* **Heading changes**: at the steps in ``heading_change_times``, at the start of its turn,
  a robot's hidden heading turns by +2 (90° CCW) with wrap (``heading_change = "plus4"``: the
  earlier +4 with a value above 8 reset to 1).
* **Reward and metrics**: as the full-map world.
* ``food_respawn``: after every step each empty original food cell gets its food back with
  probability 0.01 (no dissertation experiment uses it). ``terminal = "freeze"``: once every food
  is delivered (and respawn is off) the robots after the current one stop acting for good — the
  original's quirk, never reached on the 25x25 maps.

The rules are compiled (:mod:`policies.jit`) over a :class:`SwarmArrays` — one bit-packed grid
(food heading, home, obstacle, outside the map, and the robot on each cell), one row per robot,
the world's switches — so a whole trial runs as one compiled loop (:mod:`record.run.loops.swarm`);
:mod:`record.worlds.swarm_world` drives the same rules from Python. The world draws from stream 0
of a :mod:`policies.draws` stream set (grab outcomes, pushes, respawn), in that order of need.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from policies import DX, DY, HomeArea, njit
from policies.draws import Draws, next_double
from policies.swarm.observation import (
    E_BATTERY,
    E_DX,
    E_DY,
    E_HAS_FOOD,
    E_HEADING,
    E_ID,
    E_KIND,
    E_MEMORY,
    E_PERSONALITY,
    E_VIRTUAL,
    ENTRY_FIELDS,
    K_FOOD,
    K_HOME,
    K_OBSTACLE,
    K_ROBOT,
)

from ..config.maps import GridMap
from ..config.scenario import BatteryRule, HeadingChange, OutOfMap, SwarmScenario, Terminal
from ..episode.schema import BatteryDiedEvent, DeliveryEvent, Event, FoodPushedEvent, GrabEvent, HeadingChangedEvent
from .fullmap import true_grab_probability

__all__ = [
    "PUSH_PROBABILITY",
    "EventLog",
    "SwarmArrays",
    "SwarmRules",
    "WorldArrays",
    "apply",
    "begin_turn",
    "end_step",
    "frozen",
    "heading_after_change",
    "heading_of",
    "listens",
    "perceive",
]

#: P(push) by (move direction − heading) mod 8.
PUSH_PROBABILITY = (0.5, 1.0, 0.0, 1.0, 0.5, 0.0, 1.0, 0.0)
_PUSH = np.array(PUSH_PROBABILITY)


def heading_of(personality: int) -> int:
    """The hidden heading of a swarm personality: 13/16 → E (1), 14/17 → N (3), 15/18 → W (5)."""
    if not 13 <= personality <= 18:
        raise ValueError(f"swarm personalities are 13..18, got {personality}")
    return (1, 3, 5)[(personality - 13) % 3]


def listens(personality: int) -> bool:
    """Personalities 16–18 use local interactions; 13–15 are the baseline without them."""
    return personality >= 16


@njit
def heading_after_change_code(heading: int, plus4: bool) -> int:
    """The hidden heading after a heading change: +2 with wrap, or the earlier +4 rule."""
    if not plus4:
        h = heading + 2
        return h - 8 if h > 8 else h
    h = heading + 4
    return 1 if h > 8 else h


def heading_after_change(heading: int, rule: HeadingChange = "plus2") -> int:
    """The hidden heading after a heading change."""
    return int(heading_after_change_code(heading, rule == "plus4"))


# -- the arrays ---------------------------------------------------------------------------------------

# Bit layout of a grid cell.
FOOD_BITS, HOME, OBSTACLE, OUTSIDE = 15, 1 << 4, 1 << 5, 1 << 6
ROBOT_SHIFT = 8  # robot id + 1 above the flags (0: no robot)

# robot columns
R_X, R_Y, R_HAS_FOOD, R_BATTERY, R_HEADING, R_PERSONALITY, R_CARRY, R_CARRY_X, R_CARRY_Y, R_CARRY_H = range(10)
N_ROBOT = 10
# switch and counter columns
P_WIDTH, P_HEIGHT, P_PAD, P_RANGE, P_BATTERY, P_PUSHING, P_PLUS4, P_OMIT, P_RESPAWN, P_FREEZE = range(10)
P_FALLTHROUGH, P_DELIVERED, P_FOODS, P_AFTER_MOVE = 10, 11, 12, 13
N_PARAMS = 14
# virtual-agent columns: cell, id, personality, has_food, battery, memory (5)
V_X, V_Y, V_ID, V_PERSONALITY, V_HAS_FOOD, V_BATTERY, V_MEMORY = 0, 1, 2, 3, 4, 5, 6
N_VIRTUAL = 11
# event log columns and kinds
EV_KIND, EV_STEP, EV_AGENT, EV_A, EV_B, EV_C, EV_D, EV_E = range(8)
N_EVENT = 8
GRAB, DELIVERY, BATTERY_DIED, FOOD_PUSHED, HEADING_CHANGED = range(5)


class EventLog(NamedTuple):
    """Events as rows (columns ``EV_…``; per kind: grab x, y, success, food heading (−1: none);
    delivery x, y, food x, y, heading; battery died x, y; food pushed from x, y, to x, y; heading
    changed old, new) and ``used``, their count (a one-element array). Compiled rules take it whole."""

    rows: np.ndarray
    used: np.ndarray

    @classmethod
    def empty(cls, capacity: int) -> EventLog:
        """A log with room for ``capacity`` events."""
        return cls(np.zeros((capacity, N_EVENT), dtype=np.int64), np.zeros(1, dtype=np.int64))

    def clear(self) -> None:
        self.used[0] = 0

    def events(self, start: int = 0, end: int | None = None) -> list[Event]:
        """The rows ``start … end − 1`` as event messages."""
        return events_of(self.rows, start, int(self.used[0]) if end is None else end)


def events_of(rows: np.ndarray, start: int, end: int) -> list[Event]:
    """Event rows as the episode's event messages."""
    out: list[Event] = []
    for kind, step, agent, a, b, c, d, e in rows[start:end].tolist():
        if kind == GRAB:
            out.append(GrabEvent(step=step, agent=agent, x=a, y=b, success=bool(c), food_heading=None if d < 0 else d))
        elif kind == DELIVERY:
            out.append(
                DeliveryEvent(
                    step=step,
                    agent=agent,
                    x=a,
                    y=b,
                    food_x=None if c < 0 else c,
                    food_y=None if d < 0 else d,
                    food_heading=None if e < 0 else e,
                )
            )
        elif kind == BATTERY_DIED:
            out.append(BatteryDiedEvent(step=step, agent=agent, x=a, y=b))
        elif kind == FOOD_PUSHED:
            out.append(FoodPushedEvent(step=step, agent=agent, from_x=a, from_y=b, to_x=c, to_y=d))
        else:
            out.append(HeadingChangedEvent(step=step, agent=agent, old=a, new=b))
    return out


@dataclass(frozen=True)
class SwarmRules:
    """The switches of a swarm world (see the module): battery levels B (full = B − 1), the
    perception (and communication) radius, food pushing, heading changes, cells outside the map,
    food respawn, the terminal quirk, the fall-through reward and the battery rule."""

    battery_size: int = 50
    perception_range: int = 2
    food_pushing: bool = True
    heading_change_times: tuple[int, ...] = ()
    heading_change: HeadingChange = "plus2"
    out_of_map: OutOfMap = "obstacle"
    food_respawn: bool = False
    terminal: Terminal = "freeze"
    reward_fallthrough: int = 0
    battery_rule: BatteryRule = "before-move"

    @classmethod
    def of(cls, sc: SwarmScenario) -> SwarmRules:
        """The rules a swarm scenario sets."""
        return cls(
            battery_size=sc.battery_size,
            perception_range=sc.perception_range,
            food_pushing=sc.food_pushing,
            heading_change_times=tuple(sc.heading_change_times),
            heading_change=sc.heading_change,
            out_of_map=sc.out_of_map,
            food_respawn=sc.food_respawn,
            terminal=sc.terminal,
            reward_fallthrough=sc.reward_fallthrough,
            battery_rule=sc.battery_rule,
        )


class WorldArrays(NamedTuple):
    """The arrays of a swarm world as one record, the way the compiled rules take them: ``cells``
    (the padded bit-packed grid), ``robots`` (columns ``R_…``), ``memory`` (what each robot
    shares), ``params`` (switches and counters, columns ``P_…``), ``home_x`` / ``home_y`` (the "at
    home" test), ``food`` (the original food cells and headings, map order) and ``change_at`` (1 at
    the steps of a heading change)."""

    cells: np.ndarray
    robots: np.ndarray
    memory: np.ndarray
    params: np.ndarray
    home_x: np.ndarray
    home_y: np.ndarray
    food: np.ndarray
    change_at: np.ndarray


class SwarmArrays:
    """The state of a swarm world in arrays (the fields of :class:`WorldArrays`, and ``packed``:
    them as one record), built from the map, each robot's personality and hidden heading, and the
    rules."""

    def __init__(self, grid: GridMap, personalities: Sequence[int], headings: Sequence[int], rules: SwarmRules) -> None:
        battery_size, perception_range = rules.battery_size, rules.perception_range
        n = len(grid.robots)
        if len(personalities) != n or len(headings) != n:
            raise ValueError(
                f"map {grid.name} has {n} robots, got {len(personalities)} personalities and {len(headings)} headings"
            )
        width, height = grid.width, grid.height
        pad = max(2, perception_range)
        self.grid = grid
        self.cells = np.full((width + 2 * pad, height + 2 * pad), OUTSIDE, dtype=np.int64)
        self.cells[pad : pad + width, pad : pad + height] = 0
        for x, y in grid.home:
            self.cells[x + pad, y + pad] |= HOME
        for x, y in grid.obstacles:
            self.cells[x + pad, y + pad] |= OBSTACLE
        self.food = np.array([[x, y, h] for x, y, h in grid.food] or np.zeros((0, 3)), dtype=np.int64).reshape(-1, 3)
        self.params = np.zeros(N_PARAMS, dtype=np.int64)
        self.params[:] = (
            width,
            height,
            pad,
            perception_range,
            battery_size,
            rules.food_pushing,
            rules.heading_change == "plus4",
            rules.out_of_map == "omit",
            rules.food_respawn,
            rules.terminal == "freeze",
            rules.reward_fallthrough,
            0,
            len(self.food),
            rules.battery_rule == "after-move",
        )
        area = HomeArea(grid.home)
        self.home_x = np.zeros(width, dtype=np.uint8)
        self.home_y = np.zeros(height, dtype=np.uint8)
        self.home_x[list(area.xs)] = 1
        self.home_y[list(area.ys)] = 1
        times = [t for t in rules.heading_change_times if t >= 0]
        self.change_at = np.zeros(max(times, default=0) + 1, dtype=np.uint8)
        self.change_at[times] = 1
        self.robots = np.zeros((n, N_ROBOT), dtype=np.int64)
        self.memory = np.zeros((n, 5), dtype=np.int64)
        self._start = [(x, y, h, p) for (x, y), h, p in zip(grid.robots, headings, personalities, strict=True)]
        self.packed = WorldArrays(
            self.cells, self.robots, self.memory, self.params, self.home_x, self.home_y, self.food, self.change_at
        )
        self.reset()

    def reset(self) -> None:
        """The world at the start of a trial: the map's food, robots on their start cells, full batteries."""
        pad, battery = int(self.params[P_PAD]), int(self.params[P_BATTERY])
        inner = self.cells[pad:-pad, pad:-pad]
        inner &= HOME | OBSTACLE
        for x, y, h in self.food.tolist():
            inner[x, y] |= h
        for i, (x, y, h, p) in enumerate(self._start):
            self.robots[i] = (x, y, 0, battery - 1, h, p, 0, 0, 0, 0)
            inner[x, y] |= (i + 1) << ROBOT_SHIFT
        self.memory[:] = -1
        self.params[P_DELIVERED] = 0


# -- the rules ------------------------------------------------------------------------------------------


@njit
def _row(entries: np.ndarray, n: int, dx: int, dy: int, kind: int) -> int:
    for c in range(ENTRY_FIELDS):
        entries[n, c] = 0
    entries[n, E_DX], entries[n, E_DY], entries[n, E_KIND] = dx, dy, kind
    return n + 1


@njit
def _perceive_virtual(
    entries: np.ndarray, n: int, dx: int, dy: int, cell: tuple[int, int], virtual: np.ndarray, n_virtual: int
) -> int:
    """The ROBOT entries of the virtual agents on ``cell`` (offset dx, dy); the new row count."""
    for j in range(n_virtual):
        if virtual[j, V_X] == cell[0] and virtual[j, V_Y] == cell[1]:
            n = _row(entries, n, dx, dy, K_ROBOT)
            k = n - 1
            entries[k, E_ID], entries[k, E_PERSONALITY] = virtual[j, V_ID], virtual[j, V_PERSONALITY]
            entries[k, E_HAS_FOOD], entries[k, E_BATTERY] = virtual[j, V_HAS_FOOD], virtual[j, V_BATTERY]
            for c in range(5):
                entries[k, E_MEMORY + c] = virtual[j, V_MEMORY + c]
            entries[k, E_VIRTUAL] = 1
    return n


@njit
def perceive(i: int, world: WorldArrays, virtual: np.ndarray, n_virtual: int, entries: np.ndarray) -> int:
    """Robot i's perception submap as entry rows; returns the number of rows."""
    cells, robots, memory, params = world.cells, world.robots, world.memory, world.params
    pad, r, omit = params[P_PAD], params[P_RANGE], params[P_OMIT] != 0
    qx, qy = robots[i, R_X], robots[i, R_Y]
    n = 0
    for dx in range(-r, r + 1):
        for dy in range(-r, r + 1):
            code = cells[qx + pad + dx, qy + pad + dy]
            seen_virtual = False
            if n_virtual and (dx != 0 or dy != 0):
                for j in range(n_virtual):
                    if virtual[j, V_X] == qx + dx and virtual[j, V_Y] == qy + dy:
                        seen_virtual = True
                        break
            if code == 0 and not seen_virtual:
                continue
            if code & OUTSIDE:
                if not omit:
                    n = _row(entries, n, dx, dy, K_OBSTACLE)
                continue
            if code & FOOD_BITS:
                n = _row(entries, n, dx, dy, K_FOOD)
                entries[n - 1, E_HEADING] = code & FOOD_BITS
            if code & HOME:
                n = _row(entries, n, dx, dy, K_HOME)
            if code & OBSTACLE:
                n = _row(entries, n, dx, dy, K_OBSTACLE)
            other = (code >> ROBOT_SHIFT) - 1
            if other >= 0 and other != i:
                n = _row(entries, n, dx, dy, K_ROBOT)
                k = n - 1
                entries[k, E_ID], entries[k, E_PERSONALITY] = other, robots[other, R_PERSONALITY]
                entries[k, E_HAS_FOOD], entries[k, E_BATTERY] = robots[other, R_HAS_FOOD], robots[other, R_BATTERY]
                for c in range(5):
                    entries[k, E_MEMORY + c] = memory[other, c]
                n = _row(entries, n, dx, dy, K_OBSTACLE)
            if seen_virtual:
                n = _perceive_virtual(entries, n, dx, dy, (qx + dx, qy + dy), virtual, n_virtual)
    return n


@njit
def _event(
    events: EventLog, kind: int, step: int, agent: int, a: int, b: int, c: int = 0, d: int = 0, e: int = 0
) -> bool:
    count = events.used
    k = count[0]
    if k >= events.rows.shape[0]:
        return False
    ev = events.rows[k]
    ev[EV_KIND], ev[EV_STEP], ev[EV_AGENT], ev[EV_A], ev[EV_B], ev[EV_C], ev[EV_D], ev[EV_E] = (
        kind,
        step,
        agent,
        a,
        b,
        c,
        d,
        e,
    )
    count[0] = k + 1
    return True


@njit
def begin_turn(i: int, step: int, world: WorldArrays, events: EventLog) -> bool:
    """A heading change at the start of robot i's turn, if ``step`` is a change time; False when
    the event log is full."""
    change_at, robots = world.change_at, world.robots
    if step < change_at.shape[0] and change_at[step]:
        old = robots[i, R_HEADING]
        robots[i, R_HEADING] = heading_after_change_code(old, world.params[P_PLUS4] != 0)
        return _event(events, HEADING_CHANGED, step, i, old, robots[i, R_HEADING])
    return True


@njit
def _push(i: int, direction: int, x: int, y: int, step: int, world: WorldArrays, draws: Draws, events: EventLog) -> int:
    """Food on (x, y), just entered by robot i moving in ``direction``, is pushed one cell further;
    1 on success or no push, 0 when the draw stream ran out, −1 when the log is full."""
    cells = world.cells
    p = _PUSH[((direction - world.robots[i, R_HEADING]) % 8 + 8) % 8]
    u = next_double(draws, 0)
    if u < 0.0:
        return 0
    if u >= p:
        return 1
    pad = world.params[P_PAD]
    tx, ty = x + DX[direction], y + DY[direction]
    dest = cells[tx + pad, ty + pad]
    if dest & (FOOD_BITS | OUTSIDE | OBSTACLE | HOME) or dest >> ROBOT_SHIFT:
        return 1
    food = cells[x + pad, y + pad] & FOOD_BITS
    cells[x + pad, y + pad] &= ~FOOD_BITS
    cells[tx + pad, ty + pad] |= food
    return 1 if _event(events, FOOD_PUSHED, step, i, x, y, tx, ty) else -1


@njit
def _grab(i: int, step: int, world: WorldArrays, draws: Draws, events: EventLog) -> int:
    """GRAB: succeeds with the true grab probability on food, carrying nothing, alive; a grab on an
    empty cell fails (logged). 1, 0 when the draw stream ran out, −1 when the log is full."""
    r, cells = world.robots[i], world.cells
    pad = world.params[P_PAD]
    x, y = r[R_X], r[R_Y]
    had_food = r[R_HAS_FOOD] != 0
    food = cells[x + pad, y + pad] & FOOD_BITS
    if not had_food and r[R_BATTERY] > 0 and food:
        u = next_double(draws, 0)
        if u < 0.0:
            return 0
        success = u < true_grab_probability(r[R_HEADING], food)
        logged = _event(events, GRAB, step, i, x, y, 1 if success else 0, food)
        if success:
            r[R_HAS_FOOD] = 1
            cells[x + pad, y + pad] &= ~FOOD_BITS
            r[R_CARRY], r[R_CARRY_X], r[R_CARRY_Y], r[R_CARRY_H] = 1, x, y, food
        return 1 if logged else -1
    if not had_food:
        return 1 if _event(events, GRAB, step, i, x, y, 0, -1) else -1
    return 1


@njit
def _drop(i: int, step: int, start_home: bool, world: WorldArrays, events: EventLog) -> bool:
    """DROP: delivers when carrying at home (no battery condition); False when the log is full."""
    r = world.robots[i]
    if not (r[R_HAS_FOOD] != 0 and start_home):
        return True
    r[R_HAS_FOOD] = 0
    world.params[P_DELIVERED] += 1
    x, y = r[R_X], r[R_Y]
    if r[R_CARRY]:
        logged = _event(events, DELIVERY, step, i, x, y, r[R_CARRY_X], r[R_CARRY_Y], r[R_CARRY_H])
    else:  # food it did not pick up here (a robot placed carrying food)
        logged = _event(events, DELIVERY, step, i, x, y, -1, -1, -1)
    r[R_CARRY] = 0
    return logged


@njit
def _step_to(i: int, action: int, step: int, world: WorldArrays, draws: Draws, events: EventLog) -> int:
    """A move: refused off the map, into an obstacle or a real robot; entering food may push it.
    1, 0 when the draw stream ran out, −1 when the log is full."""
    r, cells = world.robots[i], world.cells
    pad = world.params[P_PAD]
    x, y = r[R_X], r[R_Y]
    tx, ty = x + DX[action], y + DY[action]
    target = cells[tx + pad, ty + pad]
    if target & (OUTSIDE | OBSTACLE) or target >> ROBOT_SHIFT:
        return 1
    cells[x + pad, y + pad] &= (1 << ROBOT_SHIFT) - 1
    cells[tx + pad, ty + pad] |= (i + 1) << ROBOT_SHIFT
    r[R_X], r[R_Y] = tx, ty
    if world.params[P_PUSHING] and target & FOOD_BITS:
        return _push(i, action, tx, ty, step, world, draws, events)
    return 1


@njit
def apply(i: int, action: int, step: int, world: WorldArrays, draws: Draws, events: EventLog) -> tuple[int, int]:
    """Execute robot i's action with transition model B; ``(reward, status)`` with status 1
    on success, 0 when the world's draw stream ran out and −1 when the event log is full."""
    r, params, home_x, home_y = world.robots[i], world.params, world.home_x, world.home_y
    battery, had_food = r[R_BATTERY], r[R_HAS_FOOD] != 0
    start_home = home_x[r[R_X]] != 0 and home_y[r[R_Y]] != 0
    status = 1
    if action == 9:  # GRAB
        status = _grab(i, step, world, draws, events)
    elif action == 10:  # DROP
        status = 1 if _drop(i, step, start_home, world, events) else -1
    elif 1 <= action <= 8 and battery > 0:
        status = _step_to(i, action, step, world, draws, events)
    if status <= 0:
        return 0, status
    # Battery: decided by the cell before the move (model B), or by the cell after it (the robot's interface).
    if (home_x[r[R_X]] != 0 and home_y[r[R_Y]] != 0) if params[P_AFTER_MOVE] else start_home:
        r[R_BATTERY] = params[P_BATTERY] - 1
    elif 1 <= action <= 8:
        r[R_BATTERY] = max(battery - 1, 0)
    # Reward, first match wins.
    if r[R_BATTERY] == 0:
        if battery > 0:
            if not _event(events, BATTERY_DIED, step, i, r[R_X], r[R_Y]):
                return 0, -1
            return -1000, 1
        return 0, 1
    if 1 <= action <= 8:
        return -1, 1
    if action == 0:
        return 0, 1
    if action == 9:
        if not r[R_HAS_FOOD]:
            return -20, 1
        return (20 if not had_food else params[P_FALLTHROUGH]), 1
    if action == 10 and had_food and not r[R_HAS_FOOD] and start_home:
        return 100, 1
    return params[P_FALLTHROUGH], 1


@njit
def frozen(params: np.ndarray) -> bool:
    """The original's terminal quirk: everything delivered, no respawn → later robots stop acting."""
    return params[P_FREEZE] != 0 and params[P_RESPAWN] == 0 and params[P_DELIVERED] >= params[P_FOODS]


@njit
def end_step(world: WorldArrays, draws: Draws) -> bool:
    """Food respawn after every robot has acted (if enabled); False when the draw stream ran out."""
    cells, params, food = world.cells, world.params, world.food
    if params[P_RESPAWN]:
        pad = params[P_PAD]
        for k in range(food.shape[0]):
            x, y = food[k, 0], food[k, 1]
            if not cells[x + pad, y + pad] & FOOD_BITS:
                u = next_double(draws, 0)
                if u < 0.0:
                    return False
                if u < 0.01:
                    cells[x + pad, y + pad] |= food[k, 2]
    return True
