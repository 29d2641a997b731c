"""The recorder for the PettingZoo swarm environments: every whole trial becomes a Groundhog episode.

The PettingZoo counterparts of :class:`envs.RecordEpisodes`: wrap the turn-based
(:class:`RecordAECEpisodes`) or the parallel (:class:`RecordParallelEpisodes`) swarm environment
and drive it with any loop; each trial that ``reset`` begins and that runs its study's horizon is
written as ``OUT/<study>/episodes/<arm>/trial-NNNNNN.mcap`` — the world step by step (each robot's
state, action and reward, the events, the AT&E notes an agent's decision-maker annotated, the
replayed agents), the study's metadata and attachments, the summary — and committed atomically by
the process's episode writer (:mod:`record.writer_process`), while the loop steps on. A trial left
by a new ``reset`` or by ``close`` leaves nothing.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pettingzoo.utils.wrappers import BaseParallelWrapper, BaseWrapper  # type: ignore[import-untyped]

from ..errors import EnvError
from ..recorder import Recorder, Recording
from .trial import SwarmArmEnv

__all__ = ["RecordAECEpisodes", "RecordParallelEpisodes"]


def _swarm(env: Any) -> SwarmArmEnv:
    base = env.unwrapped
    if not isinstance(base, SwarmArmEnv):
        raise EnvError(f"{type(base).__name__} is not a Groundhog swarm environment (envs.swarm.env / parallel_env)")
    return base


class RecordAECEpisodes(Recorder, BaseWrapper):
    """Record every whole trial of the turn-based swarm environment under ``out``.

    Args:
        env: :class:`envs.swarm.turns.SwarmAECEnv` (``envs.swarm.env(...)``), possibly wrapped.
        out: the dataset folder (the study's folder is made inside it).
        overwrite: replace an episode that is already there (default: refuse).

    Attributes:
        recorded: the episode files committed so far (:meth:`flush` waits for the last ones).
    """

    def __init__(self, env: Any, out: str | Path, *, overwrite: bool = False) -> None:
        super().__init__(env)
        self._base = _swarm(env)
        self._recording = Recording(out, overwrite)
        self.recorded = self._recording.recorded

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> None:
        self._recording.discard()
        self.env.reset(seed=seed, options=options)
        self._recording.begin(self._base)

    def step(self, action: Any) -> None:
        self.env.step(action)
        self._recording.stepped(self._base, ended=not self.env.agents)


class RecordParallelEpisodes(Recorder, BaseParallelWrapper):
    """Record every whole trial of the parallel swarm environment under ``out`` (arguments as
    :class:`RecordAECEpisodes`; ``env``: :class:`envs.SwarmParallelEnv`)."""

    def __init__(self, env: Any, out: str | Path, *, overwrite: bool = False) -> None:
        super().__init__(env)
        self._base = _swarm(env)
        self._recording = Recording(out, overwrite)
        self.recorded = self._recording.recorded

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict, dict]:
        self._recording.discard()
        result = self.env.reset(seed=seed, options=options)
        self._recording.begin(self._base)
        return result

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        result = self.env.step(actions)
        self._recording.stepped(self._base, ended=not self.env.agents)
        return result
