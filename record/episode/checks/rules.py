"""The world's rules replayed over a simulated trial's steps: every step follows from the one before.

For an episode Groundhog simulated (full-map or swarm world, no ``source``), each agent's state
after step *t* — the next step's row, or the summary's final state after the last — is what the
world's rules make of its state, its action and the step's events
(:mod:`record.worlds.fullmap`, :mod:`record.worlds.swarm`):

* **start** — every robot on its map start cell, empty-handed, with a full battery (B − 1);
* **cells** — never on an obstacle; a move lands on the cell in its direction or (the swarm world:
  blocked by an obstacle, a robot or the map's edge) stays; any other action, and a dead robot,
  stays; the full-map world has no obstacles or collisions, so its moves are exact;
* **battery** — the full-map world refills on the home cell an action (other than GRAB and DROP)
  ends on and otherwise costs one per cell moved; the swarm world refills when the cell it
  leaves (``battery_rule = "before-move"``) or reaches (``"after-move"``) is home and otherwise
  costs one per move action, refused or not; a battery reaching 0 is exactly one
  ``battery_died`` event;
* **carrying** — ``has_food`` turns true only with a successful grab event and false only with a
  delivery event, and never changes otherwise;
* **food** (unless it respawns) — the map's food, followed through the events: a successful grab
  takes food of the recorded heading from its cell, a failed one finds food of that heading (or
  none, recorded as none), a push moves food to a free cell, a delivery hands over the food its
  agent picked up;
* a robot past the first that stops acting for good (the swarm world's terminal quirk, task
  ``FROZEN``) keeps its state.

Replayed (virtual) agents are recordings of other trials: on the map, off obstacles, batteries in
range, recorded as replayed (task ``REPLAY``, action 0, reward 0); whether they are those
recordings is ``replay verify``'s to prove.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from policies import DX, DY, HomeArea

from ...config.maps import GridMap
from ...errors import EpisodeError
from ..schema import NS_PER_STEP, BatteryDiedEvent, DeliveryEvent, FoodPushedEvent, GrabEvent

__all__ = ["RuleWorld", "VirtualRows", "check_rules", "check_virtual"]


@dataclass(frozen=True)
class RuleWorld:
    """What the rules of a simulated foraging world depend on."""

    kind: str  # foraging-fullmap | foraging-swarm
    grid: GridMap
    home: HomeArea
    battery_size: int
    after_move: bool = False  # the swarm world's battery_rule
    respawn: bool = False  # food comes back: the food layer is not followed


@dataclass(frozen=True)
class VirtualRows:
    """The replayed agents of every step, ``(steps, agents)`` arrays (``replay``: the task is ``REPLAY``)."""

    ids: list[int]
    x: np.ndarray
    y: np.ndarray
    battery: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    replay: np.ndarray


def _fail(path: Path, t: int, k: int, ids: Sequence[int], detail: str, topic: str = "/step") -> EpisodeError:
    return EpisodeError(path, f"agent {ids[k]}: {detail}", topic=topic, log_time=t * NS_PER_STEP)


def _first(mask: np.ndarray) -> tuple[int, int]:
    t, k = np.argwhere(mask)[0]
    return int(t), int(k)


def _obstacle_mask(grid: GridMap) -> np.ndarray:
    mask = np.zeros((grid.width, grid.height), dtype=bool)
    for x, y in grid.obstacles:
        mask[x, y] = True
    return mask


def _on_obstacles(path: Path, grid: GridMap, x: np.ndarray, y: np.ndarray, ids: Sequence[int], who: str) -> None:
    if not grid.obstacles or not x.size:
        return
    inside = (x >= 0) & (x < grid.width) & (y >= 0) & (y < grid.height)
    hit = np.zeros(x.shape, dtype=bool)
    hit[inside] = _obstacle_mask(grid)[x[inside], y[inside]]
    if hit.any():
        t, k = _first(hit)
        raise _fail(path, t, k, ids, f"{who} on the obstacle at ({int(x[t, k])}, {int(y[t, k])})")


@dataclass(frozen=True)
class _Events:
    """Per (step, agent): a successful grab, a delivery, a battery that died."""

    grabbed: np.ndarray
    delivered: np.ndarray
    died: np.ndarray


def _event_masks(shape: tuple[int, int], column: dict[int, int], events: Sequence[tuple[int, Any]]) -> _Events:
    grabbed, delivered, died = (np.zeros(shape, dtype=bool) for _ in range(3))
    for _t, e in events:
        k = column.get(getattr(e, "agent", -1))
        if k is None or not 0 <= e.step < shape[0]:
            continue  # named by the event checks
        if isinstance(e, GrabEvent) and e.success:
            grabbed[e.step, k] = True
        elif isinstance(e, DeliveryEvent):
            delivered[e.step, k] = True
        elif isinstance(e, BatteryDiedEvent):
            died[e.step, k] = True
    return _Events(grabbed, delivered, died)


def _check_start(path: Path, world: RuleWorld, x, y, has_food, battery, ids: Sequence[int]) -> None:
    starts = world.grid.robots
    for k in range(x.shape[1]):
        want = starts[ids[k]] if 0 <= ids[k] < len(starts) else None
        cell = (int(x[0, k]), int(y[0, k]))
        if cell != want:
            raise _fail(path, 0, k, ids, f"starts on {cell}, but the map starts it on {want}")
        if has_food[0, k] or battery[0, k] != world.battery_size - 1:
            raise _fail(
                path,
                0,
                k,
                ids,
                f"starts with has_food {bool(has_food[0, k])} and battery {int(battery[0, k])}, not empty-handed "
                f"with a full battery ({world.battery_size - 1})",
            )


def _expected_cells(world: RuleWorld, x, y, battery, action) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where each move leads, and whether it may move at all (a live agent's move action)."""
    moves = (action >= 1) & (action <= 8) & (battery > 0)
    step = np.where(moves, action, 0)
    tx, ty = x + DX[step], y + DY[step]
    inside = (tx >= 0) & (tx < world.grid.width) & (ty >= 0) & (ty < world.grid.height)
    return np.where(inside, tx, x), np.where(inside, ty, y), moves & inside


def _check_cells(path, world: RuleWorld, now, after, action, frozen, ids) -> None:
    x, y, battery = now
    nx, ny = after
    tx, ty, can_move = _expected_cells(world, x, y, battery, action)
    stayed = (nx == x) & (ny == y)
    arrived = (nx == tx) & (ny == ty)
    exact = world.kind == "foraging-fullmap"  # no obstacles or robots to block a move
    ok = arrived if exact else (stayed | (arrived & can_move))
    ok = np.where(frozen, stayed, ok)
    if not ok.all():
        t, k = _first(~ok)
        raise _fail(
            path,
            t,
            k,
            ids,
            f"action {int(action[t, k])} from ({int(x[t, k])}, {int(y[t, k])}) with battery {int(battery[t, k])} "
            f"cannot end on ({int(nx[t, k])}, {int(ny[t, k])})",
        )


def _check_battery(path, world: RuleWorld, now, after, action, frozen, ids) -> None:
    x, y, battery = now
    nx, ny, nbattery = after
    full = world.battery_size - 1
    moved = (nx != x) | (ny != y)
    move_action = (action >= 1) & (action <= 8)
    if world.kind == "foraging-fullmap":
        refill = (action <= 8) & world.home.contains_all(nx, ny)
        expected = np.where(refill, full, np.where(moved & (action <= 8), battery - 1, battery))
    else:
        home = world.home.contains_all(nx, ny) if world.after_move else world.home.contains_all(x, y)
        expected = np.where(home, full, np.where(move_action, np.maximum(battery - 1, 0), battery))
    expected = np.where(frozen, battery, expected)
    bad = nbattery != expected
    if bad.any():
        t, k = _first(bad)
        raise _fail(
            path,
            t,
            k,
            ids,
            f"battery {int(battery[t, k])} becomes {int(nbattery[t, k])} after action {int(action[t, k])}; the "
            f"world's rules give {int(expected[t, k])}",
        )


def _check_carrying(path, has_food, next_food, battery, next_battery, masks: _Events, frozen, ids) -> None:
    expected = np.where(masks.delivered, False, np.where(masks.grabbed, True, has_food))
    expected = np.where(frozen, has_food, expected)
    bad = next_food != expected
    if bad.any():
        t, k = _first(bad)
        told = (
            "a delivery"
            if masks.delivered[t, k]
            else "a successful grab"
            if masks.grabbed[t, k]
            else "no grab or delivery"
        )
        raise _fail(
            path, t, k, ids, f"has_food {bool(has_food[t, k])} becomes {bool(next_food[t, k])} with {told} in the step"
        )
    dies = (battery > 0) & (next_battery == 0)
    odd = dies != masks.died
    if odd.any():
        t, k = _first(odd)
        said = "a battery_died event" if masks.died[t, k] else "no battery_died event"
        raise _fail(
            path,
            t,
            k,
            ids,
            f"battery {int(battery[t, k])} becomes {int(next_battery[t, k])} with {said}",
            topic="/events",
        )


def _check_food(path: Path, world: RuleWorld, battery: np.ndarray, column, events, ids) -> None:
    """Follow the map's food through the events (see the module)."""
    food = {(x, y): h for x, y, h in world.grid.food}
    carried: dict[int, tuple[int, int, int]] = {}
    for log_time, e in events:
        if isinstance(e, GrabEvent):
            cell, here = (e.x, e.y), food.get((e.x, e.y))
            dead = (k := column.get(e.agent)) is not None and 0 <= e.step < len(battery) and battery[e.step, k] == 0
            if e.food_heading is not None and here != e.food_heading:
                raise EpisodeError(
                    path,
                    f"a grab of food of heading {e.food_heading} on {cell}, where the food is {here}",
                    topic="/events",
                    log_time=log_time,
                )
            if e.food_heading is None and here is not None and not (dead and world.kind == "foraging-swarm"):
                raise EpisodeError(
                    path,
                    f"a grab that found no food on {cell}, where food of heading {here} is",
                    topic="/events",
                    log_time=log_time,
                )
            if e.success:
                del food[cell]
                carried[e.agent] = (e.x, e.y, here) if here is not None else (-1, -1, -1)
        elif isinstance(e, FoodPushedEvent):
            src, dst = (e.from_x, e.from_y), (e.to_x, e.to_y)
            if src not in food or dst in food:
                raise EpisodeError(
                    path,
                    f"food pushed from {src} to {dst}, but the food layer holds {src in food}/{dst in food}",
                    topic="/events",
                    log_time=log_time,
                )
            food[dst] = food.pop(src)
        elif isinstance(e, DeliveryEvent) and e.food_x is not None:
            picked = carried.pop(e.agent, None)
            if picked is None or picked != (e.food_x, e.food_y, e.food_heading):
                raise EpisodeError(
                    path,
                    f"agent {e.agent} delivers food from ({e.food_x}, {e.food_y}) of heading {e.food_heading}, "
                    f"but it picked up {picked}",
                    topic="/events",
                    log_time=log_time,
                )


def check_rules(
    path: Path,
    world: RuleWorld,
    steps: Any,
    final: Sequence[tuple[int, int, bool, int]],
    events: Sequence[tuple[int, Any]],
) -> None:
    """Every rule of the module over a simulated trial's real agents (``steps``: its
    :class:`~record.episode.checks.foraging.StepArrays`; ``final``: each agent's state after the last step).

    Raises:
        EpisodeError: the first step that does not follow from the one before.
    """
    x, y, has_food, battery, action = steps.x, steps.y, steps.has_food, steps.battery, steps.action
    if not x.size:
        return
    ids = steps.ids
    n = x.shape[1]
    fx = np.array([[f[0] for f in final]], dtype=np.int64).reshape(1, n)
    fy = np.array([[f[1] for f in final]], dtype=np.int64).reshape(1, n)
    ffood = np.array([[bool(f[2]) for f in final]], dtype=bool).reshape(1, n)
    fbattery = np.array([[f[3] for f in final]], dtype=np.int64).reshape(1, n)
    nx, ny = np.vstack([x[1:], fx]), np.vstack([y[1:], fy])
    next_food, next_battery = np.vstack([has_food[1:], ffood]), np.vstack([battery[1:], fbattery])
    frozen = steps.frozen if steps.frozen is not None else np.zeros(x.shape, dtype=bool)
    column = {agent: k for k, agent in enumerate(ids)}
    _check_start(path, world, x, y, has_food, battery, ids)
    _on_obstacles(path, world.grid, np.vstack([x, fx]), np.vstack([y, fy]), ids, "stands")
    _check_cells(path, world, (x, y, battery), (nx, ny), action, frozen, ids)
    _check_battery(path, world, (x, y, battery), (nx, ny, next_battery), action, frozen, ids)
    _check_carrying(
        path, has_food, next_food, battery, next_battery, _event_masks(x.shape, column, events), frozen, ids
    )
    if not world.respawn:
        _check_food(path, world, battery, column, events, ids)


def check_virtual(path: Path, grid: GridMap, battery_size: int | None, rows: VirtualRows, replayed: int) -> None:
    """The replayed agents of a Groundhog Day trial: one per replayed episode, every step, on the
    map and off obstacles, batteries in range, recorded as replayed (task REPLAY, action 0, reward 0)."""
    if rows.x.shape[1] != replayed:
        raise EpisodeError(
            path,
            f"{rows.x.shape[1]} replayed agents in /step, but the episode replays {replayed} episode(s)",
            topic="/step",
            log_time=0,
        )
    ids = rows.ids
    for name, values, size in (("x", rows.x, grid.width), ("y", rows.y, grid.height)):
        bad = (values < 0) | (values >= size)
        if bad.any():
            t, k = _first(bad)
            raise _fail(
                path, t, k, ids, f"replayed, {name} {int(values[t, k])} is off the {grid.width}x{grid.height} map"
            )
    _on_obstacles(path, grid, rows.x, rows.y, ids, "replayed, stands")
    if battery_size is not None and ((rows.battery < 0) | (rows.battery >= battery_size)).any():
        t, k = _first((rows.battery < 0) | (rows.battery >= battery_size))
        raise _fail(path, t, k, ids, f"replayed, battery {int(rows.battery[t, k])} is outside 0..{battery_size - 1}")
    recorded = rows.replay & (rows.action == 0) & (rows.reward == 0)
    if not recorded.all():
        t, k = _first(~recorded)
        raise _fail(path, t, k, ids, "replayed, but not recorded as a replay (task REPLAY, action 0, reward 0)")
