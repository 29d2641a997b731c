"""The swarm foraging worlds as a PettingZoo ``ParallelEnv`` — with Groundhog Day's virtual agents.

The world is :mod:`record.worlds.swarm` (through :class:`record.worlds.swarm_world.SwarmWorld`: the
same compiled rules the trial loop runs; transition model B, pushing, heading changes, respawn,
the terminal quirk) of a swarm, diverse-swarm or Groundhog Day study arm; the agents ``robot_0`` …
are the arm's robots, in id order.

* **Observation** (per agent) — what the robot perceives, as fixed-size arrays: its cell ``x``,
  ``y``, ``has_food``, ``battery``, and over the ``(2r + 1)²`` submap around it (``r`` the
  perception range; index ``[dx + r, dy + r]``) ``food`` (the heading 1–8 of a food there, 0 none),
  ``home``, ``obstacle`` (static obstacles, cells outside the map, and the cells of other real
  robots, as the world's perception lists them) and ``robots`` (how many robots, real or virtual,
  are seen there). The hidden headings are not in it; each robot's is in ``info``.
* **Action** — ``Discrete(11)`` per agent (as Forage-v0). **Reward** — the world's reward table.
* **Steps** — the world's rule is sequential: robots act one after another in id order, each seeing
  the moves of those before it. A parallel step applies the actions in id order the same way;
  every observation it returns is taken after all robots acted (and food respawned), so a robot
  sees the others' moves of the previous step, not of its own. The turn-based
  :class:`envs.swarm.turns.SwarmAECEnv` (``envs.swarm.env()``, PettingZoo's AEC API) keeps the
  world's own order — each robot observes at its turn — and is the one in which the arm's AT&E
  robots (:class:`envs.BundledSwarm`) make exactly the trials of ``groundhog record``.
* **Virtual agents** (Groundhog Day) — ``replay=`` names prior episodes of the same map; each is
  replayed as a virtual agent (ids after the real robots) that the robots perceive, never bump
  into, and that moves as it moved then. A learning agent can so act among its own recorded past.
* **End** — every agent is ``truncated`` after the scenario's ``steps``; nothing is terminal (a
  dead robot stays, its actions doing nothing).
* **Seeding** — as Forage-v0: the runner's streams for (seed, arm, trial); ``reset()`` without a
  seed is the next trial; each robot's own stream is :attr:`agent_rngs`.
* **Annotations** — ``annotate(agent, task=, memory=, notes=)`` before a step says what an agent's
  decision-maker wants recorded with it, and the memory it shares from then on (an agent that
  shares none keeps the empty memory).
"""

from __future__ import annotations

from typing import Any

import msgspec
from pettingzoo import ParallelEnv  # type: ignore[import-untyped]

from record.episode.schema import Event

from ..errors import EnvError
from .trial import SwarmArmEnv

__all__ = ["SwarmParallelEnv"]


class SwarmParallelEnv(SwarmArmEnv, ParallelEnv):
    """The robots of a swarm study arm as PettingZoo parallel agents (see the module).

    Args:
        study: a bundled study's name, a study file, or a loaded :class:`~record.config.Study`.
        arm: the arm (default: the study's first swarm arm).
        replay: prior episodes (``.mcap``) of the same map to replay as virtual agents.
        scenario: scenario keys to replace in the arm's scenario (as in a study file, e.g.
            ``{"true_model": "T2"}``): another condition under the same arm and streams.
        render_mode: ``"ansi"`` or None.
    """

    metadata: dict[str, Any] = {"name": "groundhog_swarm_v0", "render_modes": ["ansi"], "is_parallelizable": True}  # noqa: RUF012

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        trial = self._start(seed, options)
        return {a: trial.observe(i) for i, a in enumerate(self.agents)}, self._reset_infos(trial)

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        trial = self._started()
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise EnvError(f"no action for {missing[0]}: a parallel step takes one action per live agent")
        rewards: dict[str, float] = {}
        events: dict[str, list[Event]] = {a: [] for a in self.agents}
        for i, agent in enumerate(self.possible_agents):
            action = actions[agent]
            trial.begin(i, events[agent])
            rewards[agent] = float(self._act(trial, i, action, events[agent]))
        trial.end_step()
        over = trial.over
        observations = {a: trial.observe(i) for i, a in enumerate(self.possible_agents)}
        infos = {
            a: trial.info(i) | {"events": [msgspec.to_builtins(e) for e in events[a]]}
            for i, a in enumerate(self.possible_agents)
        }
        terminations = dict.fromkeys(self.possible_agents, False)
        truncations = dict.fromkeys(self.possible_agents, over)
        if over:
            self.agents = []
        return observations, rewards, terminations, truncations, infos
