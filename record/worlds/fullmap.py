"""The full-map foraging world of the single-robot studies (Tables 4.5.2 and 4.7.2).

Rules (docs/models.md, “Full-map foraging world”; dissertation §4.4–4.7, code as of April 2022 where it matters):

* every robot is told the exact food bitmask each step (full map) and moves by **transition
  model A**: moves off the map in either axis do not move at all; a dead robot (battery 0)
  cannot move; the battery is refilled to ``battery_size - 1`` when the cell *after* the move is
  home (STAY on home recharges) and otherwise drops by one only when the robot actually moved;
* GRAB succeeds with the **true** probability of the grab table below, which depends on the hidden difference
  between the robot's heading and the food's heading (0.9 aligned, 0.5 at 45°, 0.1 at 90°, 0
  beyond) — the ambiguity the robot does not model; GRAB and DROP cost no battery;
* DROP at home while carrying delivers the food (it leaves the world);
* reward, first match wins: battery just died −1000, already dead 0, move −1, STAY 0,
  failed or empty GRAB −20, successful GRAB +20, delivery +100, anything else
  ``reward_fallthrough`` (0 at HEAD; −10000 in the April-2022 code);
* robots act one after another in id order and do not collide (only single robots are studied).

The world draws its random numbers (grab outcomes) from its own generator; one uniform draw per
GRAB on a cell that still holds food.

:class:`FullMapWorld` applies these rules step by step (the environments and every decision-maker
use it); :func:`apply_compiled` is the same rules on arrays, for the compiled trial of the table
robots (:mod:`record.run.loops.fullmap_tables`) — the same draws from the same generator, the
same rewards and events (the golden episodes and a test compare the two).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from policies import DELTAS, DX, DY, Action, FullMapObservation, HomeArea, njit
from policies.fullmap import FullMapKnowledge

from ..config.maps import GridMap
from ..episode.schema import BatteryDiedEvent, DeliveryEvent, Event, GrabEvent

__all__ = [
    "E_DIED",
    "E_DELIVERY",
    "E_GRAB",
    "FullMapRules",
    "FullMapWorld",
    "apply_compiled",
    "fullmap_knowledge",
    "full_map_rules",
    "true_grab_probability",
]

# P(grab) by heading difference −4..4.
_P_GRAB = np.array([0.0, 0.0, 0.1, 0.5, 0.9, 0.5, 0.1, 0.0, 0.0])


@njit
def true_grab_probability(robot_heading: int, food_heading: int) -> float:
    """The true grab success probability for a robot and a food heading (1..8)."""
    diff = robot_heading - food_heading
    if diff > 4:
        diff -= 8
    elif diff < -4:
        diff += 8
    return float(_P_GRAB[diff + 4])


#: Columns of a robot's state row in :func:`apply_compiled`.
R_X, R_Y, R_HAS_FOOD, R_BATTERY, R_HEADING, R_MASK = range(6)
#: Event kinds of :func:`apply_compiled`'s log (columns: step, kind, agent, x, y, success, food heading or −1).
E_DIED, E_GRAB, E_DELIVERY = range(3)


class FullMapRules(NamedTuple):
    """A map's rules as arrays: ``home_x[x] & home_y[y]`` the home test (:class:`HomeArea`),
    ``food_at[x, y]`` the food index of a cell or −1, ``food_heading[i]``, and ``sizes`` =
    (width, height, battery size, reward of the fall-through row)."""

    home_x: np.ndarray
    home_y: np.ndarray
    food_at: np.ndarray
    food_heading: np.ndarray
    sizes: np.ndarray


def full_map_rules(grid: GridMap, *, battery_size: int, reward_fallthrough: int) -> FullMapRules:
    """The arrays of :class:`FullMapRules` for ``grid``."""
    home_x = np.zeros(grid.width, dtype=np.bool_)
    home_y = np.zeros(grid.height, dtype=np.bool_)
    for x, y in grid.home:
        home_x[x] = True
        home_y[y] = True
    food_at = np.full((grid.width, grid.height), -1, dtype=np.int64)
    for i, (x, y, _h) in enumerate(grid.food):
        food_at[x, y] = i  # the last of two foods on one cell wins, as FullMapWorld's index
    heading = np.array([h for _x, _y, h in grid.food], dtype=np.int64)
    sizes = np.array([grid.width, grid.height, battery_size, reward_fallthrough], dtype=np.int64)
    return FullMapRules(home_x, home_y, food_at, heading, sizes)


@njit
def apply_compiled(
    rules: FullMapRules,
    robot: np.ndarray,
    agent: int,
    action: int,
    step: int,
    rng: np.random.Generator,
    events: np.ndarray,
    n_events: int,
) -> tuple[int, int]:
    """:meth:`FullMapWorld.apply` on a robot's state row (``R_…`` columns, the food mask
    included), its events appended to ``events`` from row ``n_events``; returns the reward and
    the new number of events."""
    width, height, battery_size, fallthrough = rules.sizes[0], rules.sizes[1], rules.sizes[2], rules.sizes[3]
    x, y, battery = robot[R_X], robot[R_Y], robot[R_BATTERY]
    if action <= 8:
        if battery > 0 and action > 0:
            nx, ny = x + DX[action], y + DY[action]
            if 0 <= nx < width and 0 <= ny < height:
                robot[R_X], robot[R_Y] = nx, ny
        moved = robot[R_X] != x or robot[R_Y] != y
        if rules.home_x[robot[R_X]] and rules.home_y[robot[R_Y]]:
            robot[R_BATTERY] = battery_size - 1
        elif moved:
            robot[R_BATTERY] = battery - 1
        if robot[R_BATTERY] == 0:
            if battery > 0:
                _event(events, n_events, step, E_DIED, agent, robot[R_X], robot[R_Y], 0, -1)
                return -1000, n_events + 1
            return 0, n_events
        return (-1 if action > 0 else 0), n_events
    if battery == 0:
        return 0, n_events
    if action == 9:  # GRAB
        if robot[R_HAS_FOOD]:
            return fallthrough, n_events
        i = rules.food_at[x, y]
        if i >= 0 and (robot[R_MASK] >> i) & 1:
            heading = rules.food_heading[i]
            success = rng.random() < true_grab_probability(robot[R_HEADING], heading)
            _event(events, n_events, step, E_GRAB, agent, x, y, 1 if success else 0, heading)
            if success:
                robot[R_HAS_FOOD] = 1
                robot[R_MASK] &= ~(1 << i)
                return 20, n_events + 1
            return -20, n_events + 1
        _event(events, n_events, step, E_GRAB, agent, x, y, 0, -1)
        return -20, n_events + 1
    if action != 10:
        raise ValueError("unknown action")
    if robot[R_HAS_FOOD] and rules.home_x[x] and rules.home_y[y]:
        robot[R_HAS_FOOD] = 0
        _event(events, n_events, step, E_DELIVERY, agent, x, y, 0, -1)
        return 100, n_events + 1
    return fallthrough, n_events


@njit
def _event(
    events: np.ndarray, n: int, step: int, kind: int, agent: int, x: int, y: int, success: int, heading: int
) -> None:
    row = events[n]
    row[0], row[1], row[2], row[3], row[4], row[5], row[6] = step, kind, agent, x, y, success, heading


def fullmap_knowledge(grid: GridMap, *, battery_size: int, robot: int) -> FullMapKnowledge:
    """The static facts a full-map robot is given about ``grid``."""
    food_cells = tuple((x, y) for x, y, _ in grid.food)
    return FullMapKnowledge(
        width=grid.width,
        height=grid.height,
        home_cells=grid.home,
        home_pos=grid.home_pos,
        food_cells=food_cells,
        food_clusters=tuple(grid.food_cluster(x) for x, _ in food_cells),
        init_pos=grid.robots[robot],
        battery_size=battery_size,
    )


class _Robot:
    __slots__ = ("battery", "has_food", "heading", "x", "y")

    def __init__(self, x: int, y: int, battery: int, heading: int) -> None:
        self.x = x
        self.y = y
        self.has_food = False
        self.battery = battery
        self.heading = heading


class FullMapWorld:
    """True dynamics of a full-map foraging trial.

    Args:
        grid: the map (food with headings, home, robot start cells).
        battery_size: battery levels B (full = B − 1).
        headings: the hidden true heading of each robot, in id order.
        rng: the world's generator (grab outcomes).
        reward_fallthrough: reward of the "anything else" row (0 HEAD, −10000 April 2022).
    """

    def __init__(
        self,
        grid: GridMap,
        *,
        battery_size: int,
        headings: Sequence[int],
        rng: np.random.Generator,
        reward_fallthrough: int = 0,
    ) -> None:
        if len(headings) != len(grid.robots):
            raise ValueError(f"map {grid.name} has {len(grid.robots)} robots, got {len(headings)} headings")
        for h in headings:
            if not 1 <= h <= 8:
                raise ValueError(f"robot headings must be 1..8, got {h}")
        self.grid = grid
        self.width = grid.width
        self.height = grid.height
        self.battery_size = battery_size
        self.rng = rng
        self.reward_fallthrough = reward_fallthrough
        self.home_area = HomeArea(grid.home)
        #: The "at home" test (:class:`policies.HomeArea`).
        self.at_home = self.home_area.contains
        self.food_cells = tuple((x, y) for x, y, _ in grid.food)
        self.food_headings = tuple(h for _, _, h in grid.food)
        self._food_index = {cell: i for i, cell in enumerate(self.food_cells)}
        self.food_mask = (1 << len(self.food_cells)) - 1
        self.robots = [_Robot(x, y, battery_size - 1, h) for (x, y), h in zip(grid.robots, headings, strict=True)]
        self.delivered = 0

    def knowledge(self, robot: int) -> FullMapKnowledge:
        """What robot ``robot`` is told before the trial."""
        return fullmap_knowledge(self.grid, battery_size=self.battery_size, robot=robot)

    def observe(self, robot: int) -> FullMapObservation:
        r = self.robots[robot]
        return FullMapObservation(r.x, r.y, r.has_food, r.battery, self.food_mask)

    def apply(self, robot: int, action: int, step: int, events: list[Event]) -> int:
        """Execute ``action`` for ``robot`` (model A); append events; return the reward."""
        r = self.robots[robot]
        battery = r.battery
        if action <= 8:
            x, y = r.x, r.y
            if battery > 0 and action > 0:
                dx, dy = DELTAS[action]
                nx, ny = x + dx, y + dy
                if 0 <= nx < self.width and 0 <= ny < self.height:
                    r.x, r.y = nx, ny
            moved = r.x != x or r.y != y
            if self.at_home(r.x, r.y):
                r.battery = self.battery_size - 1
            elif moved:
                r.battery = battery - 1
            if r.battery == 0:
                if battery > 0:
                    events.append(BatteryDiedEvent(step=step, agent=robot, x=r.x, y=r.y))
                    return -1000
                return 0
            return -1 if action > 0 else 0
        if battery == 0:
            return 0
        if action == Action.GRAB:
            if r.has_food:
                return self.reward_fallthrough
            i = self._food_index.get((r.x, r.y), -1)
            if i >= 0 and (self.food_mask >> i) & 1:
                heading = self.food_headings[i]
                success = self.rng.random() < true_grab_probability(r.heading, heading)
                events.append(GrabEvent(step=step, agent=robot, x=r.x, y=r.y, success=success, food_heading=heading))
                if success:
                    r.has_food = True
                    self.food_mask &= ~(1 << i)
                    return 20
                return -20
            events.append(GrabEvent(step=step, agent=robot, x=r.x, y=r.y, success=False, food_heading=None))
            return -20
        if action == Action.DROP:
            if r.has_food and self.at_home(r.x, r.y):
                r.has_food = False
                self.delivered += 1
                events.append(DeliveryEvent(step=step, agent=robot, x=r.x, y=r.y))
                return 100
            return self.reward_fallthrough
        raise ValueError(f"unknown action {action}")
