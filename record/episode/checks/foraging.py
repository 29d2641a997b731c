"""The rules every foraging trial obeys, and its summary recomputed from its steps and events."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from policies import HomeArea

from ...config.maps import GridMap
from ...errors import EpisodeError, MapError
from ..schema import NS_PER_STEP, DeliveryEvent, EpisodeInfo, EpisodeSummary, GrabEvent
from ..summary import summarize_arrays, summarize_states
from .attachments import map_of, scenario_of, scenario_table
from .rules import RuleWorld, VirtualRows, check_rules, check_virtual

__all__ = ["TABLE_FIELDS", "TASK_CODES", "StepArrays", "check_foraging", "step_arrays"]

_GRAB, _DROP = 9, 10
#: Worlds whose every step Groundhog simulates (a robot moves one cell per step at most).
_SIMULATED = ("foraging-fullmap", "foraging-swarm")


@dataclass(frozen=True)
class StepArrays:
    """The real agents' per-step state, ``(steps, agents)`` arrays, in id order ``ids``; ``frozen``
    marks the rows of a robot that stopped acting (task ``FROZEN``), ``virtual`` the replayed agents."""

    ids: list[int]
    x: np.ndarray
    y: np.ndarray
    has_food: np.ndarray
    battery: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    frozen: np.ndarray | None = None
    virtual: VirtualRows | None = None


#: Task codes of the table :func:`step_arrays` reads (any other task: 0).
TASK_CODES = {"FROZEN": 1, "REPLAY": 2}
#: The columns of that table.
TABLE_FIELDS = ("id", "virtual", "x", "y", "has_food", "battery", "action", "reward", "task")


def step_arrays(table: dict[str, np.ndarray], agents: int) -> StepArrays:
    """The arrays of ``table`` (:data:`TABLE_FIELDS` × ``(steps, agents + replayed)``): the first
    ``agents`` columns are the real agents, the rest the replayed ones."""
    n = min(agents, table["id"].shape[1])
    col = {name: np.ascontiguousarray(table[name][:, :n]) for name in TABLE_FIELDS}
    ids = [int(i) for i in col["id"][0]] if len(col["id"]) else []
    virtual = None
    if table["id"].shape[1] > n:
        rest = {name: np.ascontiguousarray(table[name][:, n:]) for name in TABLE_FIELDS}
        vids = [int(i) for i in rest["id"][0]] if len(rest["id"]) else []
        virtual = VirtualRows(
            vids, rest["x"], rest["y"], rest["battery"], rest["action"], rest["reward"], rest["task"] == 2
        )
    return StepArrays(
        ids,
        col["x"],
        col["y"],
        col["has_food"].astype(bool),
        col["battery"],
        col["action"],
        col["reward"],
        col["task"] == TASK_CODES["FROZEN"],
        virtual,
    )


def _first(mask: np.ndarray) -> tuple[int, int]:
    t, k = np.argwhere(mask)[0]
    return int(t), int(k)


def _compare_summary(path: Path, stored: EpisodeSummary, computed: EpisodeSummary) -> None:
    for name in ("steps_run", "U_total", "food_delivered_total"):
        have, want = getattr(stored, name), getattr(computed, name)
        if have != want:
            raise EpisodeError(
                path, f"metadata 'summary' field {name}: records {have!r}, the steps and events give {want!r}"
            )
    for k, (have_agent, want_agent) in enumerate(zip(stored.agents, computed.agents, strict=True)):
        for name in have_agent.__struct_fields__:
            have, want = getattr(have_agent, name), getattr(want_agent, name)
            if have != want:
                raise EpisodeError(
                    path,
                    f"metadata 'summary' field agents[{k}].{name}: records {have!r}, the "
                    f"steps and events give {want!r}",
                )


def _grid(path: Path, steps: StepArrays, attachments: dict[str, bytes]) -> tuple[GridMap | None, HomeArea]:
    """The map (None without one or without steps) and its home; every real agent on it."""
    map_text = attachments.get("map.txt")
    if map_text is None or not steps.x.shape[0]:
        return None, HomeArea([(0, 0)])
    try:
        grid, home = map_of(map_text)
    except (UnicodeDecodeError, MapError) as exc:
        raise EpisodeError(path, f"attachment 'map.txt' is not a valid map: {exc}") from None
    for name, values, size in (("x", steps.x, grid.width), ("y", steps.y, grid.height)):
        bad = (values < 0) | (values >= size)
        if bad.any():
            t, k = _first(bad)
            raise EpisodeError(
                path,
                f"field agents[{k}].{name}: {int(values[t, k])} is off the {grid.width}x{grid.height} map",
                topic="/step",
                log_time=t * NS_PER_STEP,
            )
    return grid, home


def _check_batteries(path: Path, steps: StepArrays, battery_size: object) -> None:
    if isinstance(battery_size, int) and steps.x.shape[0]:
        bad = steps.battery >= battery_size
        if bad.any():
            t, k = _first(bad)
            raise EpisodeError(
                path,
                f"field agents[{k}].battery: {int(steps.battery[t, k])} is not below the "
                f"scenario's battery_size {battery_size}",
                topic="/step",
                log_time=t * NS_PER_STEP,
            )


def _check_jumps(path: Path, steps: StepArrays) -> None:
    """A simulated robot moves one cell per step at most (a tracked real robot may jump)."""
    x, y = steps.x, steps.y
    if x.shape[0] < 2:
        return
    jump = np.maximum(np.abs(np.diff(x, axis=0)), np.abs(np.diff(y, axis=0))) > 1
    if jump.any():
        t, k = _first(jump)
        raise EpisodeError(
            path,
            f"field agents[{k}].x/y: moved from ({int(x[t, k])}, {int(y[t, k])}) to "
            f"({int(x[t + 1, k])}, {int(y[t + 1, k])}) in one step",
            topic="/step",
            log_time=(t + 1) * NS_PER_STEP,
        )


def _check_event_rows(
    path: Path, steps: StepArrays, events: Sequence[tuple[int, Any]], has_actions: bool
) -> dict[tuple[str, int, int], int]:
    """Every event in the step of its log time, of a real agent; every grab and delivery where its
    agent is, backed by its action, a delivery by an agent carrying food. Returns how many grab and
    delivery events each (kind, step, agent) has."""
    n_steps = steps.x.shape[0]
    column = {agent: k for k, agent in enumerate(steps.ids)}
    seen: dict[tuple[str, int, int], int] = {}
    # as nested lists: one event reads a few cells, and a list item costs a tenth of an array item
    xl, yl, actions, food = steps.x.tolist(), steps.y.tolist(), steps.action.tolist(), steps.has_food.tolist()
    for log_time, e in events:
        if log_time != e.step * NS_PER_STEP or not 0 <= e.step < n_steps:
            raise EpisodeError(
                path, f"field step: {e.step} is not the step of its log time", topic="/events", log_time=log_time
            )
        if e.agent not in column:
            raise EpisodeError(
                path,
                f"field agent: {e.agent} is not one of the episode's real agents {steps.ids}",
                topic="/events",
                log_time=log_time,
            )
        grab = isinstance(e, GrabEvent)
        if not grab and not isinstance(e, DeliveryEvent):
            continue
        t, k = e.step, column[e.agent]
        key = ("GrabEvent" if grab else "DeliveryEvent", t, k)
        seen[key] = seen.get(key, 0) + 1
        if xl[t][k] != e.x or yl[t][k] != e.y:
            raise EpisodeError(
                path,
                f"field x/y: ({e.x}, {e.y}), but agent {e.agent} is at ({xl[t][k]}, {yl[t][k]}) in that step",
                topic="/events",
                log_time=log_time,
            )
        wanted = _GRAB if grab else _DROP
        if has_actions and actions[t][k] != wanted:
            raise EpisodeError(
                path,
                f"field kind: a {'grab' if wanted == _GRAB else 'delivery'} event, but agent "
                f"{e.agent}'s action in that step is {actions[t][k]}",
                topic="/events",
                log_time=log_time,
            )
        if wanted == _DROP and not food[t][k]:
            raise EpisodeError(
                path,
                f"field kind: a delivery by agent {e.agent}, who carries no food in that step",
                topic="/events",
                log_time=log_time,
            )
    return seen


def _check_event_counts(
    path: Path, steps: StepArrays, home: HomeArea, seen: dict[tuple[str, int, int], int], *, alive_only: bool
) -> None:
    """In a simulated world every GRAB by an agent not carrying food, and every DROP at home by an
    agent carrying food, is exactly one event of that step (and no event comes without one) — in
    the full-map world (``alive_only``) only while its battery is not dead: a dead robot's GRAB and
    DROP do nothing there, while the swarm world logs them."""
    alive = steps.battery > 0 if alive_only else np.ones_like(steps.has_food)
    for kind, action, mask in (
        ("GrabEvent", _GRAB, ~steps.has_food & alive),
        ("DeliveryEvent", _DROP, steps.has_food & home.contains_all(steps.x, steps.y) & alive),
    ):
        expected = {(kind, t, k) for t, k in np.argwhere((steps.action == action) & mask).tolist()}
        have = {key for key in seen if key[0] == kind}
        odd = sorted((expected ^ have) | {key for key in have if seen[key] > 1})
        if odd:
            _kind, t, k = odd[0]
            name = "grab" if kind == "GrabEvent" else "delivery"
            told = "none" if (kind, t, k) not in have else f"{seen[(kind, t, k)]}"
            raise EpisodeError(
                path,
                f"{name} events of agent {steps.ids[k]}: {told} in this step, but its action "
                f"is {int(steps.action[t, k])} with has_food {bool(steps.has_food[t, k])}",
                topic="/events",
                log_time=t * NS_PER_STEP,
            )


def _final_states(path: Path, summary: EpisodeSummary) -> list[tuple[int, int, bool, int]]:
    final: list[tuple[int, int, bool, int]] = []
    for a in summary.agents:
        if a.final_x is None or a.final_y is None or a.final_has_food is None or a.final_battery is None:
            raise EpisodeError(path, "metadata 'summary' field agents[].final_*: null in an episode with steps")
        final.append((a.final_x, a.final_y, a.final_has_food, a.final_battery))
    return final


def check_foraging(
    path: Path,
    info: EpisodeInfo,
    summary: EpisodeSummary,
    steps: StepArrays,
    events: Sequence[tuple[int, Any]],
    attachments: dict[str, bytes],
) -> None:
    """A foraging episode's steps obey the world's rules and its summary is what they add up to.

    ``events`` are ``(log time, event)`` pairs of ``/events``.
    """
    grid, home = _grid(path, steps, attachments)
    battery_size = scenario_table(path, attachments).get("battery_size")
    _check_batteries(path, steps, battery_size)
    simulated = not info.source and info.world in _SIMULATED
    if simulated:
        _check_jumps(path, steps)
    has_actions = info.content == "full"
    seen = _check_event_rows(path, steps, events, has_actions)
    if simulated and has_actions and steps.x.shape[0]:
        _check_event_counts(path, steps, home, seen, alive_only=info.world == "foraging-fullmap")
    if len(summary.agents) != steps.x.shape[1] or [a.id for a in summary.agents] != steps.ids:
        raise EpisodeError(
            path,
            f"metadata 'summary' field agents: ids {[a.id for a in summary.agents]}, the "
            f"steps' real agents are {steps.ids}",
        )
    final = _final_states(path, summary)
    if info.content == "states-only":  # the original's recordings: what the states determine, no U
        computed = summarize_states(steps.ids, steps.x, steps.y, steps.has_food, steps.battery, home)
    else:
        computed = summarize_arrays(
            steps.ids, steps.x, steps.y, steps.reward, [e for _t, e in events], final, home, salvaged=summary.salvaged
        )
    _compare_summary(path, summary, computed)
    if simulated and has_actions and grid is not None:
        scenario = scenario_of(path, attachments)
        world = RuleWorld(
            info.world,
            grid,
            home,
            int(getattr(scenario, "battery_size", 0)),
            after_move=getattr(scenario, "battery_rule", "before-move") == "after-move",
            respawn=bool(getattr(scenario, "food_respawn", False)),
        )
        check_rules(path, world, steps, final, events)
    if steps.virtual is not None and grid is not None:
        size = battery_size if isinstance(battery_size, int) else None
        check_virtual(path, grid, size, steps.virtual, len(info.replayed))
