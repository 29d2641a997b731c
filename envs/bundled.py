"""The decision-maker a study arm declares, acting through an environment like any other agent.

``BundledAgent(env)`` builds the arm's own decision-maker (FSM, MDP, multi-model MDP, MCTS) from the
arm's scenario and the policy cache, as ``groundhog record`` does; ``reset()`` after each
``env.reset()`` hands it the robot's random stream, ``act(obs)`` answers an observation with an
action and tells the environment its task label and vote, which the recorder writes with the step.
Driven this way, a bundled robot makes the same trial as ``groundhog record`` — the baseline an
external policy is compared with, in the same loop.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium

from policies import ForagingPolicy, FullMapObservation
from record.run.decision_makers import build_policy
from record.run.policy_cache import PolicyCache

from .forage import ForageEnv, Observation, observation_of

__all__ = ["BundledAgent"]


class BundledAgent:
    """The arm's own decision-maker for a ``groundhog/Forage-v0`` environment.

    Args:
        env: the environment (possibly wrapped, e.g. in :class:`~envs.RecordEpisodes`); reset it first.
        cache_dir: the solved-policy cache (default: ``$GROUNDHOG_CACHE`` or ``~/.cache/groundhog``).
    """

    def __init__(self, env: gymnasium.Env, *, cache_dir: str | Path | None = None) -> None:
        base = env.unwrapped
        if not isinstance(base, ForageEnv):
            raise TypeError(f"BundledAgent drives groundhog/Forage-v0, not {type(base).__name__}")
        self.env = base
        sc = base.scenario
        cache = PolicyCache(Path(cache_dir) if cache_dir is not None else None)
        self.policy: ForagingPolicy[FullMapObservation] = build_policy(
            sc.policy, base.knowledge(), cache, reward_fallthrough=sc.reward_fallthrough
        )

    def reset(self) -> None:
        """Start the trial the environment's last ``reset`` began (the robot's own random stream)."""
        rng = self.env.agent_rng
        if rng is None:
            raise gymnasium.error.ResetNeeded("reset the environment before the agent")
        self.policy.reset(rng=rng)

    def act(self, obs: Observation) -> int:
        """The action for ``obs``; its task label and vote go to the environment's next step."""
        decision = self.policy.act(observation_of(obs))
        self.env.annotate(task=decision.task, arbitration=decision.arbitration)
        return int(decision.action)

    def __call__(self, obs: Observation) -> Any:
        return self.act(obs)
