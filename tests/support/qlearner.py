"""A seeded tabular Q-learner for ``groundhog/Forage-v0`` — an external decision-maker as a user
would write one (no Groundhog import but the environment it trains in).

``factory(observation_space, action_space, seed)`` trains it in the factory (T0 map, a few hundred
episodes, ε-greedy) and returns the greedy agent; ``reset(rng=)`` gives each trial its own stream
for breaking ties, so a trial depends only on its seed.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np

import envs  # noqa: F401 - registers groundhog/Forage-v0

EPISODES = 150


def _state(obs: dict[str, Any]) -> tuple[int, ...]:
    return (int(obs["x"]), int(obs["y"]), int(obs["has_food"]), int(obs["battery"]), *map(int, obs["food"]))


class QAgent:
    def __init__(self, q: dict[tuple[int, ...], np.ndarray], n_actions: int) -> None:
        self.q, self.n = q, n_actions
        self.rng = np.random.default_rng(0)

    def reset(self, *, rng: np.random.Generator) -> None:
        self.rng = rng

    def act(self, obs: dict[str, Any]) -> int:
        values = self.q.get(_state(obs))
        if values is None:
            return int(self.rng.integers(self.n))
        best = np.flatnonzero(values == values.max())
        return int(best[self.rng.integers(len(best))])


def train(seed: int, episodes: int = EPISODES) -> dict[tuple[int, ...], np.ndarray]:
    env = gymnasium.make("groundhog/Forage-v0", study="single-fsm-vs-mdp", arm="fsm-T0", until="terminal")
    rng = np.random.default_rng(seed)
    q: dict[tuple[int, ...], np.ndarray] = {}
    alpha, gamma, epsilon = 0.5, 0.95, 0.2
    for k in range(episodes):
        obs, _info = env.reset(seed=seed, options={"trial": k})
        done = False
        while not done:
            s = _state(obs)
            values = q.setdefault(s, np.zeros(11))
            a = int(rng.integers(11)) if rng.random() < epsilon else int(values.argmax())
            obs, reward, terminated, truncated, _info = env.step(a)
            nxt = q.setdefault(_state(obs), np.zeros(11))
            target = reward + (0.0 if terminated else gamma * nxt.max())
            values[a] += alpha * (target - values[a])
            done = terminated or truncated
    env.close()
    return q


def factory(observation_space: gymnasium.spaces.Dict, action_space: gymnasium.spaces.Discrete, seed: int) -> QAgent:
    assert set(observation_space.spaces) == {"x", "y", "has_food", "battery", "food"}
    return QAgent(train(seed), int(action_space.n))


def random_factory(observation_space: Any, action_space: Any, seed: int) -> Any:
    """An agent that ignores its stream: draws from a generator of its own (for the traffic world too)."""

    class Random:
        def __init__(self) -> None:
            self.rng = np.random.default_rng(seed)

        def reset(self, *, rng: np.random.Generator) -> None:
            self.rng = rng

        def act(self, obs: Any) -> int:
            return int(self.rng.integers(action_space.n))

    return Random()
