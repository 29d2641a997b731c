"""The trial loop of the generic world (any Gymnasium environment, :mod:`record.worlds.gym_env`).

The environment is reset with a seed from the trial's world stream; each step the agent — the
random baseline (the action space's sampler, seeded from the agent's stream) or an external
decision-maker (:mod:`record.run.external`) — answers the observation, the environment steps, and
``/gym/step`` records the observation the step began from, the action, the reward and whether the
episode then ended. A trial ends when the environment terminates or truncates it, or after the
scenario's ``steps`` (then marked truncated).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ...config.arms import Arm
from ...config.scenario import ExternalPolicy, GymnasiumScenario
from ...episode.gym_spaces import encode
from ...episode.schema import GymStep
from ...episode.summary import summary_of_return
from ...episode.writer import EpisodeWriter
from ...errors import RecordError
from ..external import ExternalCode
from ..resources import Resources

__all__ = ["run_gym"]


def run_gym(
    arm: Arm,
    sc: GymnasiumScenario,
    env: Any,
    writer: EpisodeWriter,
    world_rng: np.random.Generator,
    agent_rng: np.random.Generator,
    resources: Resources,
    external: ExternalCode | None,
) -> Any:
    """One trial of a Gymnasium environment; its summary."""
    obs_space, act_space = env.observation_space, env.action_space
    if isinstance(sc.policy, ExternalPolicy):
        assert external is not None
        agent = resources.built(
            (arm.scenario_sha256, "gym-agent", id(external.factory), external.seed),
            lambda: external.factory(obs_space, act_space, external.seed),
        )
        reset = getattr(agent, "reset", None)
        if reset is not None:
            reset(rng=agent_rng)
        act: Callable[[Any], Any] = agent.act
    else:
        act_space.seed(int(agent_rng.integers(2**31)))
        act = lambda _obs: act_space.sample()  # noqa: E731 - the random baseline
    obs, _info = env.reset(seed=int(world_rng.integers(2**31)))
    total, t = 0.0, 0
    while t < sc.steps:
        action = act(obs)
        if not act_space.contains(action):
            raise RecordError(f"the decision-maker of arm {arm.name} answered {action!r}, not an action of {act_space}")
        following, reward, terminated, truncated, _info = env.step(action)
        truncated = bool(truncated) or t + 1 >= sc.steps
        step = GymStep(
            step=t,
            observation=encode(obs_space, obs),
            action=encode(act_space, action),
            reward=float(reward),
            terminated=bool(terminated),
            truncated=truncated,
        )
        writer.write("/gym/step", step, t)
        writer.end_step()
        total += float(reward)
        t += 1
        obs = following
        if terminated or truncated:
            break
    return summary_of_return(t, total)
