"""The generic world: any registered Gymnasium environment, under the conditions a study gives it.

A ``gymnasium`` scenario names a registered environment id and its constructor arguments, and may
perturb it (``sticky_action``: Gymnasium's ``StickyAction`` wrapper). The environment is made with
``gymnasium.make`` — an id that names a module (``module:Env-v0``) is refused by the scenario, so
a study can reach only environments already registered (Gymnasium's own, or those a package the
user imports registers). Its episodes record each step's observation, action, reward and
``terminated``/``truncated`` (:class:`record.episode.schema.GymStep`) and, in ``gym.json``, the
spaces (:mod:`record.episode.gym_spaces`), the id, arguments and package versions.

Random draws: the environment is reset with a seed drawn from the trial's world stream; the agent
(the random baseline or an external decision-maker) draws from its own stream.
"""

from __future__ import annotations

from importlib.metadata import version
from typing import Any

import msgspec

from ..config.scenario import GymnasiumScenario
from ..episode.gym_spaces import GYM_NOTE, SpaceError, describe
from ..errors import RecordError

__all__ = ["gym_note", "gym_note_for", "make_env"]


def make_env(sc: GymnasiumScenario) -> Any:
    """The environment of a scenario, perturbed as it says.

    Raises:
        RecordError: an id no package registered, arguments the environment refuses, a space that
            cannot be recorded.
    """
    import gymnasium

    if sc.env_id not in gymnasium.registry:
        raise RecordError(
            f"no Gymnasium environment {sc.env_id!r} is registered (Gymnasium's own ids, or those a package "
            "imported by your decision-maker's module registers)"
        )
    try:
        kwargs: dict[str, Any] = dict(sc.kwargs)
        env = gymnasium.make(sc.env_id, **kwargs)
    except (TypeError, ValueError, gymnasium.error.Error) as exc:
        raise RecordError(f"gymnasium.make({sc.env_id!r}, ...) refused the scenario's kwargs: {exc}") from None
    if sc.sticky_action > 0:
        env = gymnasium.wrappers.StickyAction(env, repeat_action_probability=sc.sticky_action)
    try:
        describe(env.observation_space), describe(env.action_space)
    except SpaceError as exc:
        raise RecordError(f"{sc.env_id}: {exc}") from None
    return env


def gym_note(sc: GymnasiumScenario, env: Any) -> bytes:
    """The ``gym.json`` attachment of an environment's episodes."""
    limit = env.spec.max_episode_steps if env.spec is not None else None
    return gym_note_for(sc, env.observation_space, env.action_space, limit)


def gym_note_for(
    sc: GymnasiumScenario, observation_space: Any, action_space: Any, max_episode_steps: int | None
) -> bytes:
    """The ``gym.json`` attachment: the spaces, what made the environment, the package versions."""
    note = {
        "format": GYM_NOTE,
        "env_id": sc.env_id,
        "kwargs": dict(sorted(sc.kwargs.items())),
        "sticky_action": sc.sticky_action,
        "observation_space": describe(observation_space),
        "action_space": describe(action_space),
        "max_episode_steps": max_episode_steps,
        "versions": {name: version(name) for name in ("gymnasium", "numpy")},
    }
    return msgspec.json.encode(note)
