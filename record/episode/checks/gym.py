"""The generic world's rules (any Gymnasium environment, :mod:`record.worlds.gym_env`).

An episode holds one ``/gym/step`` per step, 0 … n − 1 with n at most the scenario's ``steps``;
each observation and action is a value of the spaces in ``gym.json`` (checked exactly:
:mod:`record.episode.gym_spaces`); every reward is a finite number; only the last step may end the
episode, and the last step does (``terminated`` or ``truncated``); the summary's U is the sum of
the rewards in order, and it holds no foraging counts.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ...errors import EpisodeError
from ..gym_spaces import SpaceError, check_value, gym_note_of
from ..schema import NS_PER_STEP, EpisodeInfo, EpisodeSummary
from .attachments import scenario_table
from .traffic import check_no_foraging

__all__ = ["check_gym"]


def check_gym(
    path: Path, info: EpisodeInfo, summary: EpisodeSummary, steps: Sequence[Any], attachments: dict[str, bytes]
) -> None:
    """A Gymnasium episode's steps are values of its spaces and its summary adds up its rewards."""
    if info.agents != 1:
        raise EpisodeError(path, f"metadata 'episode' field agents: {info.agents}, but a Gymnasium episode has one")
    note = gym_note_of(path, attachments)
    scenario = scenario_table(path, attachments)
    for key in ("env_id", "kwargs", "sticky_action"):
        if note[key] != scenario.get(key, {"kwargs": {}, "sticky_action": 0.0}.get(key)):
            raise EpisodeError(
                path, f"attachment 'gym.json' field {key}: {note[key]!r}, but its scenario says {scenario.get(key)!r}"
            )
    obs_space, act_space = note["observation_space"], note["action_space"]
    total = 0.0
    last = len(steps) - 1
    for k, s in enumerate(steps):
        where = {"topic": "/gym/step", "log_time": s.step * NS_PER_STEP}
        try:
            check_value(obs_space, s.observation, "field observation")
            check_value(act_space, s.action, "field action")
        except SpaceError as exc:
            raise EpisodeError(path, str(exc), **where) from None
        if not math.isfinite(s.reward):
            raise EpisodeError(path, f"field reward: {s.reward!r} is not a finite number", **where)
        ended = s.terminated or s.truncated
        if ended and k != last:
            raise EpisodeError(
                path, "fields terminated/truncated: the episode ended here, yet more steps follow", **where
            )
        if k == last and not ended:
            raise EpisodeError(path, "fields terminated/truncated: the last step does not end the episode", **where)
        total += s.reward
    if summary.steps_run != len(steps):
        raise EpisodeError(
            path, f"metadata 'summary' field steps_run: records {summary.steps_run}, /gym/step holds {len(steps)}"
        )
    check_no_foraging(path, summary, "Gymnasium")
    agents = summary.agents
    if summary.U_total != total or len(agents) != 1 or total != agents[0].U:
        have = agents[0].U if len(agents) == 1 else [a.U for a in agents]
        raise EpisodeError(
            path,
            f"metadata 'summary' field U_total / agents[0].U: records {summary.U_total!r} / {have!r}, the "
            f"rewards add up to {total!r}",
        )
