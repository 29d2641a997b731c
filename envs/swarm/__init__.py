"""The swarm foraging worlds as PettingZoo environments, Groundhog Day's virtual agents included.

* :mod:`.parallel` — :class:`SwarmParallelEnv`, PettingZoo's parallel API (``parallel_env()``):
  the observations, actions, rewards and seeding of every swarm environment are described there;
* :mod:`.turns` — :class:`SwarmAECEnv`, the agent-environment cycle (``env()``): robots take
  their turns in the world's own order, as in ``groundhog record``'s trials;
* :mod:`.joint` — :class:`SwarmJointEnv`, ``groundhog/Swarm-v0``: the whole swarm as one
  Gymnasium agent (for Minari and single-agent tools);
* :mod:`.trial` — the trial they all step (turns, annotations, what an episode records);
* :mod:`.recorder` — :class:`RecordAECEpisodes`, :class:`RecordParallelEpisodes`.
"""

from __future__ import annotations

from typing import Any

from .joint import SwarmJointEnv
from .parallel import SwarmParallelEnv
from .recorder import RecordAECEpisodes, RecordParallelEpisodes
from .trial import SwarmArmEnv, SwarmTrial
from .turns import SwarmAECEnv

__all__ = [
    "RecordAECEpisodes",
    "RecordParallelEpisodes",
    "SwarmAECEnv",
    "SwarmArmEnv",
    "SwarmJointEnv",
    "SwarmParallelEnv",
    "SwarmTrial",
    "env",
    "parallel_env",
]


def parallel_env(**kwargs: Any) -> SwarmParallelEnv:
    """PettingZoo's constructor convention: ``envs.swarm.parallel_env(study=..., arm=..., replay=...)``."""
    return SwarmParallelEnv(**kwargs)


def env(**kwargs: Any) -> SwarmAECEnv:
    """The turn-based (AEC) swarm environment: ``envs.swarm.env(study=..., arm=..., replay=...)``."""
    return SwarmAECEnv(**kwargs)
