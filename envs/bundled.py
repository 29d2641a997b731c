"""The decision-maker a study arm declares, acting through an environment like any other agent.

``BundledAgent(env)`` builds the arm's own decision-maker from the arm's scenario and the policy
cache, as ``groundhog record`` does — a full-map robot (FSM, MDP, multi-model MDP, MCTS) for
``groundhog/Forage-v0``, a signal controller (fixed-time, POMDP, multi-model POMDP) for
``groundhog/TrafficSignal-v0``. ``reset()`` after each ``env.reset()`` starts its trial (a robot
gets its own random stream); ``act(obs)`` answers an observation with an action and tells the
environment what the recorder writes with the step (the FSM task, a multi-model vote). Driven this
way, a bundled decision-maker makes the same trial as ``groundhog record`` — the baseline an
external policy is compared with, in the same loop.

``BundledSwarm(env)`` is the same for the turn-based swarm environment (``envs.swarm.env()``): the
arm's AT&E (or baseline) robots, one per agent, each deciding at its turn from its perception —
the memories of the robots around it included — and sharing its memory through ``annotate``.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium
import numpy as np

from policies import ForagingPolicy, FullMapObservation, TrafficController
from policies.swarm import SwarmObservation
from policies.traffic import MultiModelPOMDP
from record.config import ExternalPolicy
from record.run.decision_makers import build_policy, swarm_policies, traffic_controller
from record.run.policy_cache import PolicyCache

from .errors import EnvError
from .forage import ForageEnv, Observation, observation_of
from .swarm.turns import SwarmAECEnv
from .traffic import TrafficSignalEnv

__all__ = ["BundledAgent", "BundledSwarm"]


class BundledAgent:
    """The arm's own decision-maker for a Groundhog environment.

    Args:
        env: ``groundhog/Forage-v0`` or ``groundhog/TrafficSignal-v0`` (possibly wrapped, e.g. in
            :class:`~envs.RecordEpisodes`); a Forage-v0 env must have been reset.
        cache_dir: the solved-policy cache (default: ``$GROUNDHOG_CACHE`` or ``~/.cache/groundhog``).
    """

    def __init__(self, env: gymnasium.Env, *, cache_dir: str | Path | None = None) -> None:
        base = env.unwrapped
        cache = PolicyCache(Path(cache_dir) if cache_dir is not None else None)
        self._robot: ForagingPolicy[FullMapObservation] | None = None
        self._controller: TrafficController | None = None
        self._last_action: int | None = None
        if isinstance(getattr(getattr(base, "scenario", None), "policy", None), ExternalPolicy):
            raise TypeError(f"arm {base.arm.name} declares an external decision-maker: act with your own agent")  # type: ignore[attr-defined]
        if isinstance(base, ForageEnv):
            sc = base.scenario
            self._robot = build_policy(sc.policy, base.knowledge(), cache, reward_fallthrough=sc.reward_fallthrough)
        elif isinstance(base, TrafficSignalEnv):
            self._controller = traffic_controller(base.scenario, cache)
        else:
            raise TypeError(f"BundledAgent drives the Groundhog environments, not {type(base).__name__}")
        self.env: ForageEnv | TrafficSignalEnv = base

    def reset(self) -> None:
        """Start the trial the environment's last ``reset`` began."""
        self._last_action = None
        if self._controller is not None:
            self._controller.reset()
            return
        assert self._robot is not None and isinstance(self.env, ForageEnv)
        rng = self.env.agent_rng
        if rng is None:
            raise gymnasium.error.ResetNeeded("reset the environment before the agent")
        self._robot.reset(rng=rng)

    def act(self, obs: Observation | np.ndarray) -> int:
        """The action for ``obs``; what the recorder needs of the decision goes to the environment."""
        env = self.env
        if isinstance(env, ForageEnv):
            assert self._robot is not None and isinstance(obs, dict)
            decision = self._robot.act(observation_of(obs))
            env.annotate(task=decision.task, arbitration=decision.arbitration)
            return int(decision.action)
        controller = self._controller
        assert controller is not None and isinstance(env, TrafficSignalEnv)
        if self._last_action is not None:  # told the light it set and the reading that followed
            reading = np.asarray(obs)
            controller.observe(self._last_action, 3 * int(reading[0]) + int(reading[1]))
        multi = controller if isinstance(controller, MultiModelPOMDP) else None
        beliefs = np.round(multi.queue_means(env.scenario.c_max), 4).tolist() if multi is not None else None
        action = int(controller.act())
        if multi is not None:
            env.annotate(arbitration=multi.last, beliefs=beliefs)
        self._last_action = action
        return action

    def __call__(self, obs: Observation | np.ndarray) -> int:
        return self.act(obs)


class BundledSwarm:
    """The arm's own robots for the turn-based swarm environment, one per agent.

    Args:
        env: :class:`envs.swarm.turns.SwarmAECEnv` (possibly wrapped, e.g. in
            :class:`envs.RecordAECEpisodes`).

    ``reset()`` after each ``env.reset()``; then ``act(agent)`` for the agent whose turn it is.
    """

    def __init__(self, env: object) -> None:
        base = getattr(env, "unwrapped", env)
        if not isinstance(base, SwarmAECEnv):
            raise TypeError(
                f"BundledSwarm drives the turn-based swarm environment (envs.swarm.env()), not {type(base).__name__}: "
                "in a parallel step a robot cannot perceive the moves of the robots before it"
            )
        self.env = base
        sc, grid = base.scenario, base.arm.grid
        assert grid is not None
        self._robots: list[ForagingPolicy[SwarmObservation]] = swarm_policies(sc, grid)

    def reset(self) -> None:
        """Start the trial the environment's last ``reset`` began (each robot on its own stream)."""
        for robot, rng in zip(self._robots, self.env.agent_rngs, strict=True):
            robot.reset(rng=rng)

    def act(self, agent: str) -> int:
        """The action of ``agent`` at its turn (a robot that no longer acts does not decide: STAY)."""
        env = self.env
        if agent != env.agent_selection:
            raise EnvError(f"it is {env.agent_selection}'s turn, not {agent}'s")
        if not env.acts(agent):
            return 0
        decision = self._robots[env.possible_agents.index(agent)].act(env.perception(agent))
        env.annotate(agent, task=decision.task, memory=decision.memory, notes=decision.notes)
        return int(decision.action)

    def __call__(self, agent: str) -> int:
        return self.act(agent)
