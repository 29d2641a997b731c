"""``groundhog/Swarm-v0``: a swarm study arm as one Gymnasium agent acting for every robot at once.

The parallel swarm environment (:mod:`envs.swarm.parallel`) in Gymnasium's single-agent API, for the tools
that speak only it (Minari, single-agent wrappers and learners): the observation is a ``Dict`` of
every robot's observation (``robot_0`` …, each as in :mod:`envs.swarm.parallel`), the action a
``MultiDiscrete`` of one action per robot (applied in id order, as a parallel step does), the
reward the team's (the robots' rewards summed; each robot's in ``info["rewards"]``). A trial is
``truncated`` after its scenario's ``steps``; nothing is terminal. ``reset(seed=, options=)`` is
the parallel environment's (``options``: ``arm``, ``trial``), and so is ``scenario=``.

Stepping a recorded swarm episode's actions through it from the episode's seed and options makes
the world of that episode again, step by step — what a Minari export of swarm episodes stores and
``recover_environment()`` replays (:mod:`analyze.datasets.minari_export`).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from record.config import Study

from ..errors import EnvError
from .parallel import SwarmParallelEnv

__all__ = ["SwarmJointEnv"]


class SwarmJointEnv(gymnasium.Env[dict[str, Any], np.ndarray]):
    """Every robot of a swarm study arm as one agent (see the module).

    Args:
        study: a bundled study's name, a study file, or a loaded :class:`~record.config.Study`.
        arm: the arm (default: the study's first swarm arm).
        scenario: scenario keys to replace in the arm's scenario (as in a study file).
        render_mode: ``"ansi"`` or None.
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 4}  # noqa: RUF012 - Gymnasium's declaration

    def __init__(
        self,
        study: str | Path | Study = "swarm-both-ambiguities",
        arm: str | None = None,
        *,
        scenario: Mapping[str, Any] | None = None,
        render_mode: str | None = None,
    ) -> None:
        self.swarm = SwarmParallelEnv(study, arm, scenario=scenario, render_mode=render_mode)
        self.render_mode = render_mode
        agents = self.swarm.possible_agents
        self.agents = list(agents)
        self.observation_space = spaces.Dict({a: self.swarm.observation_space(a) for a in agents})
        self.action_space = spaces.MultiDiscrete(np.full(len(agents), 11, dtype=np.int64))

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict[str, Any], dict]:
        super().reset(seed=seed)
        observations, infos = self.swarm.reset(seed=seed, options=options)
        first = infos[self.agents[0]]
        info = {k: first[k] for k in ("study", "arm", "trial", "seed", "step", "scenario")}
        return observations, info | {"agents": infos}

    def step(self, action: Any) -> tuple[dict[str, Any], float, bool, bool, dict]:
        if not self.swarm.agents:
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        chosen = np.asarray(action)
        if chosen.shape != (len(self.agents),) or not self.action_space.contains(chosen.astype(np.int64)):
            raise EnvError(f"action {action!r} is not one action 0-10 per robot ({len(self.agents)} robots)")
        observations, rewards, _terminations, truncations, infos = self.swarm.step(
            {a: int(chosen[k]) for k, a in enumerate(self.agents)}
        )
        per_robot = [rewards[a] for a in self.agents]
        info = {"rewards": per_robot, "step": self.swarm.t, "agents": infos}
        return observations, float(sum(per_robot)), False, any(truncations.values()), info

    def render(self) -> str | None:
        return self.swarm.render()

    def close(self) -> None:
        self.swarm.close()
