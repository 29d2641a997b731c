"""The rules every foraging trial obeys, and its summary recomputed from its steps and events."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from policies import HomeArea

from ...errors import EpisodeError, MapError
from ..schema import NS_PER_STEP, BatteryDiedEvent, DeliveryEvent, EpisodeInfo, EpisodeSummary, GrabEvent
from ..summary import summarize_arrays
from .attachments import map_of, scenario_table

__all__ = ["StepArrays", "check_foraging"]

_GRAB, _DROP = 9, 10
#: Worlds whose every step Groundhog simulates (a robot moves one cell per step at most).
_SIMULATED = ("foraging-fullmap", "foraging-swarm")


@dataclass(frozen=True)
class StepArrays:
    """The real agents' per-step state, ``(steps, agents)`` arrays, in id order ``ids``."""

    ids: list[int]
    x: np.ndarray
    y: np.ndarray
    has_food: np.ndarray
    battery: np.ndarray
    action: np.ndarray
    reward: np.ndarray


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
    x, y = steps.x, steps.y
    n_steps, n = x.shape
    map_text = attachments.get("map.txt")
    if map_text is not None and n_steps:
        try:
            grid, home = map_of(map_text)
        except (UnicodeDecodeError, MapError) as exc:
            raise EpisodeError(path, f"attachment 'map.txt' is not a valid map: {exc}") from None
        for name, values, size in (("x", x, grid.width), ("y", y, grid.height)):
            bad = (values < 0) | (values >= size)
            if bad.any():
                t, k = _first(bad)
                raise EpisodeError(
                    path,
                    f"field agents[{k}].{name}: {int(values[t, k])} is off the {grid.width}x{grid.height} map",
                    topic="/step",
                    log_time=t * NS_PER_STEP,
                )
    else:
        home = HomeArea([(0, 0)])
    battery_size = scenario_table(path, attachments).get("battery_size")
    if isinstance(battery_size, int) and n_steps:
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
    simulated = not info.source and info.world in _SIMULATED
    if simulated and n_steps > 1:  # real robots are tracked, not stepped: their cells may jump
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
    column = {agent: k for k, agent in enumerate(steps.ids)}
    has_actions = info.content == "full"
    seen: dict[tuple[str, int, int], int] = {}
    # as nested lists: one event reads a few cells, and a list item costs a tenth of an array item
    xl, yl, actions, food = x.tolist(), y.tolist(), steps.action.tolist(), steps.has_food.tolist()
    for log_time, e in events:
        grab = isinstance(e, GrabEvent)
        if not grab and not isinstance(e, DeliveryEvent):
            if isinstance(e, BatteryDiedEvent) and e.agent not in column:
                raise EpisodeError(
                    path,
                    f"field agent: {e.agent} is not one of the episode's real agents {steps.ids}",
                    topic="/events",
                    log_time=log_time,
                )
            continue
        if e.agent not in column:
            raise EpisodeError(
                path,
                f"field agent: {e.agent} is not one of the episode's real agents {steps.ids}",
                topic="/events",
                log_time=log_time,
            )
        t, k = e.step, column[e.agent]
        key = ("GrabEvent" if grab else "DeliveryEvent", t, k)
        seen[key] = seen.get(key, 0) + 1
        if log_time != t * NS_PER_STEP or not 0 <= t < n_steps:
            raise EpisodeError(
                path, f"field step: {t} is not the step of its log time", topic="/events", log_time=log_time
            )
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
    if simulated and has_actions and n_steps:
        # In a simulated world every GRAB by an agent not carrying food, and every DROP at home by an
        # agent carrying food, is exactly one event of that step (and no event comes without one).
        for kind, action, mask in (
            ("GrabEvent", _GRAB, ~steps.has_food),
            ("DeliveryEvent", _DROP, steps.has_food & home.contains_all(x, y)),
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
                    f"is {int(steps.action[t, k])} with has_food "
                    f"{bool(steps.has_food[t, k])}",
                    topic="/events",
                    log_time=t * NS_PER_STEP,
                )
    if len(summary.agents) != n or [a.id for a in summary.agents] != steps.ids:
        raise EpisodeError(
            path,
            f"metadata 'summary' field agents: ids {[a.id for a in summary.agents]}, the "
            f"steps' real agents are {steps.ids}",
        )
    if info.source:
        return  # an imported episode's summary is its source's own count (it may have kept no events)
    final: list[tuple[int, int, bool, int]] = []
    for a in summary.agents:
        if a.final_x is None or a.final_y is None or a.final_has_food is None or a.final_battery is None:
            raise EpisodeError(path, "metadata 'summary' field agents[].final_*: null in an episode Groundhog wrote")
        final.append((a.final_x, a.final_y, a.final_has_food, a.final_battery))
    computed = summarize_arrays(
        steps.ids,
        x,
        y,
        steps.reward,
        [e for _t, e in events],
        final,
        home,
        salvaged=summary.salvaged,
    )
    _compare_summary(path, summary, computed)
