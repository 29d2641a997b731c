"""The rules of the traffic-signal world (Appendix A), and its summary: the rewards added up."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ...errors import EpisodeError
from ..schema import NS_PER_STEP, EpisodeInfo, EpisodeSummary
from .attachments import scenario_table

__all__ = ["check_traffic"]


def check_traffic(
    path: Path, info: EpisodeInfo, summary: EpisodeSummary, steps: Sequence[Any], attachments: dict[str, bytes]
) -> None:
    """A traffic episode follows Appendix A's rules and its summary adds up its rewards.

    ``steps`` are the decoded ``/traffic/step`` messages."""
    if info.agents != 1:
        raise EpisodeError(
            path, f"metadata 'episode' field agents: {info.agents}, but a traffic episode has one controller"
        )
    c_max = scenario_table(path, attachments).get("c_max")
    light = 0
    previous: Any = None
    total = 0
    for s in steps:
        where = {"topic": "/traffic/step", "log_time": s.step * NS_PER_STEP}
        if s.light != light:
            raise EpisodeError(
                path, f"field light: {s.light}, but the light set in the step before is {light}", **where
            )
        for name in ("m", "n"):
            value = getattr(s, name)
            if isinstance(c_max, int) and value > c_max:
                raise EpisodeError(path, f"field {name}: {value} cars, more than the scenario's c_max {c_max}", **where)
            if previous is not None and abs(value - getattr(previous, name)) > 1:
                raise EpisodeError(
                    path,
                    f"field {name}: {value} cars after {getattr(previous, name)}: a queue moves "
                    "by one car per step at most",
                    **where,
                )
        if s.reward != -(s.m + s.n):
            raise EpisodeError(path, f"field reward: {s.reward}, but −(m + n) = {-(s.m + s.n)}", **where)
        light, previous = s.action, s
        total += s.reward
    agents = summary.agents
    if summary.steps_run != len(steps):
        raise EpisodeError(
            path, f"metadata 'summary' field steps_run: records {summary.steps_run}, /traffic/step holds {len(steps)}"
        )
    check_no_foraging(path, summary)
    want = float(total)
    first = agents[0].U if agents else None
    if summary.U_total != want or len(agents) != 1 or first != want:
        have = agents[0].U if len(agents) == 1 else [a.U for a in agents]
        raise EpisodeError(
            path,
            f"metadata 'summary' field U_total / agents[0].U: records {summary.U_total!r} / "
            f"{have!r}, the rewards add up to {float(total)!r}",
        )


#: What a traffic summary holds of the foraging metrics: nothing (they belong to another world).
_NOT_FORAGING = {
    "food_delivered": 0,
    "failed_grabs": None,
    "battery_died": False,
    "home_visits": 0,
    "distance": 0,
    "final_x": None,
    "final_y": None,
    "final_has_food": None,
    "final_battery": None,
}


def check_no_foraging(path: Path, summary: EpisodeSummary, world: str = "traffic") -> None:
    """A summary of a world without foraging holds none of its counts (and one agent, id 0)."""
    if summary.food_delivered_total != 0:
        raise EpisodeError(
            path, f"metadata 'summary' field food_delivered_total: {summary.food_delivered_total} in a {world} episode"
        )
    for k, agent in enumerate(summary.agents):
        if agent.id != 0:
            raise EpisodeError(path, f"metadata 'summary' field agents[{k}].id: {agent.id}, the one agent is 0")
        for name, value in _NOT_FORAGING.items():
            if getattr(agent, name) != value:
                raise EpisodeError(
                    path,
                    f"metadata 'summary' field agents[{k}].{name}: {getattr(agent, name)!r} in a {world} episode "
                    f"(a foraging metric; the {world} world records {value!r})",
                )
