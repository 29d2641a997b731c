"""The swarm foraging worlds turn by turn: a PettingZoo ``AECEnv`` in the world's own order.

The swarm world's rule is sequential (dissertation §4.8; docs/models.md, "Swarm foraging world"):
in each step robots act one after another in id order, each perceiving the world as the robots
before it left it. This environment is that rule in PettingZoo's agent-environment-cycle API: the
agent whose turn it is (``agent_selection``, ``robot_0`` … in order) observes at its turn — after the
heading change that may start it — and ``step(action)`` applies its action; after the last robot,
food respawns and the next step begins. The world, observations, actions, rewards, virtual agents
(``replay=``), seeding, ``annotate`` and the end of a trial are those of the parallel
:mod:`envs.swarm.parallel` (see there). A robot past the first that no longer acts (everything delivered:
the original's terminal quirk) still gets its turns; its actions do nothing and earn 0.

Driven by the arm's own AT&E robots (:class:`envs.BundledSwarm`) and recorded
(:class:`envs.RecordSwarmEpisodes`), the trial is the one ``groundhog record`` writes, byte for byte.
"""

from __future__ import annotations

from typing import Any

import msgspec
from pettingzoo import AECEnv  # type: ignore[import-untyped]

from record.episode.schema import Event

from .trial import SwarmArmEnv

__all__ = ["SwarmAECEnv"]


class SwarmAECEnv(SwarmArmEnv, AECEnv):
    """The robots of a swarm study arm taking their turns as PettingZoo AEC agents (see the module).

    Args:
        study: a bundled study's name, a study file, or a loaded :class:`~record.config.Study`.
        arm: the arm (default: the study's first swarm arm).
        replay: prior episodes (``.mcap``) of the same map to replay as virtual agents.
        scenario: scenario keys to replace in the arm's scenario (as in a study file, e.g.
            ``{"true_model": "T2"}``): another condition under the same arm and streams.
        render_mode: ``"ansi"`` or None.
    """

    metadata: dict[str, Any] = {"name": "groundhog_swarm_aec_v0", "render_modes": ["ansi"], "is_parallelizable": False}  # noqa: RUF012

    def reset(self, seed: int | None = None, options: dict | None = None) -> None:
        trial = self._start(seed, options)
        agents = self.agents
        self.rewards = dict.fromkeys(agents, 0.0)
        self._cumulative_rewards = dict.fromkeys(agents, 0.0)
        self.terminations = dict.fromkeys(agents, False)
        self.truncations = dict.fromkeys(agents, False)
        self.infos = self._reset_infos(trial)
        self.agent_selection = agents[0]
        self._begin(0)

    def observe(self, agent: str) -> dict[str, Any]:
        return self._started().observe(self._index(agent))

    def step(self, action: Any) -> None:
        agent = self.agent_selection
        if self.terminations.get(agent) or self.truncations.get(agent):
            self._was_dead_step(action)
            return
        trial = self._started()
        i = self._index(agent)
        events = self._turn_events
        reward = self._act(trial, i, action, events)
        self._cumulative_rewards[agent] = 0.0
        self._clear_rewards()
        self.rewards[agent] = float(reward)
        self.infos[agent] = trial.info(i) | {"events": [msgspec.to_builtins(e) for e in events]}
        n = len(self.possible_agents)
        if i == n - 1:
            trial.end_step()
            if trial.over:
                self.truncations = dict.fromkeys(self.agents, True)
        self.agent_selection = self.possible_agents[(i + 1) % n]
        if not trial.over:
            self._begin((i + 1) % n)
        self._accumulate_rewards()

    _turn_events: list[Event]  # the current turn's events (set as each turn begins)

    def _begin(self, i: int) -> None:
        """Begin robot ``i``'s turn (its heading may change; a robot that no longer acts is marked)."""
        assert self._trial is not None
        self._turn_events = []
        self._trial.begin(i, self._turn_events)
