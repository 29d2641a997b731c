"""The recorder around any Gymnasium environment (issue 23, point 3): episodes of the generic world
for every space kind, from a plain loop or a vector env; they validate and convert, and say where
they came from."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium import spaces

from analyze import open_dataset
from envs import EnvError, RecordEpisodes
from record.episode import check_episode, read_episode
from replay.verify import verify_episodes


class EveryKind(gymnasium.Env):
    """An environment whose spaces use every kind the format describes."""

    metadata: dict = {"render_modes": []}  # noqa: RUF012

    def __init__(self) -> None:
        self.observation_space = spaces.Dict(
            {
                "position": spaces.Box(-1.0, 1.0, (2,), dtype=np.float32),
                "cells": spaces.MultiDiscrete([3, 4]),
                "flags": spaces.MultiBinary(3),
                "pair": spaces.Tuple((spaces.Discrete(5), spaces.Box(0, 9, (2, 2), dtype=np.int64))),
            }
        )
        self.action_space = spaces.Tuple((spaces.Discrete(2), spaces.MultiBinary(2)))
        self.t = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self.observation_space.sample(), {}

    def step(self, action):
        self.t += 1
        return self.observation_space.sample(), float(self.np_random.random()), self.t >= 7, False, {}


def _run(env, episodes: int, seed: int = 0) -> list[float]:
    returns = []
    for k in range(episodes):
        env.reset(seed=seed + k)
        env.action_space.seed(seed + k)
        total, done = 0.0, False
        while not done:
            _obs, reward, terminated, truncated, _info = env.step(env.action_space.sample())
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    env.close()
    return returns


@pytest.mark.parametrize(
    "make", [lambda: gymnasium.make("CartPole-v1"), lambda: gymnasium.make("FrozenLake-v1"), EveryKind]
)
def test_a_foreign_env_is_recorded_as_episodes_that_validate(tmp_path, make):
    env = RecordEpisodes(make(), tmp_path, study="loop", arm="random")
    returns = _run(env, 3)
    assert len(env.recorded) == 3
    for path, total in zip(env.recorded, returns, strict=True):
        ep = check_episode(path)
        assert ep.info.world == "gymnasium" and ep.info.source.startswith("gym-loop:")
        assert ep.summary.U_total == total
    (result,) = verify_episodes(env.recorded[:1])
    assert not result.ok and "cannot be re-simulated" in (result.error or "")
    summaries = open_dataset(tmp_path).summaries().collect()
    assert sorted(summaries["U"].to_list()) == sorted(returns)


def test_a_forged_step_of_a_foreign_episode_fails_validation(tmp_path):
    import json

    from record.errors import EpisodeError
    from tests.support.forgery import forge

    env = RecordEpisodes(EveryKind(), tmp_path / "a", study="loop", arm="random")
    _run(env, 1)
    src = env.recorded[0]

    def flag_two(topic: str, log_time: int, data: bytes) -> bytes:
        step = json.loads(data)
        if topic == "/gym/step" and step["step"] == 2:
            step["observation"]["flags"][0] = 2  # a MultiBinary holds 0 or 1
        return json.dumps(step, separators=(",", ":")).encode()

    dst = forge(src, tmp_path / "b" / "loop" / "episodes" / "random" / src.name, payload=flag_two)
    with pytest.raises(EpisodeError, match=r"observation\.flags: holds a value that is not 0 or 1"):
        check_episode(dst)
    assert read_episode(src).info.steps >= 7


def test_a_vector_env_of_foreign_envs_records_whole_episodes(tmp_path):
    trials = iter(range(5))
    vec = gymnasium.make_vec(
        "CartPole-v1",
        num_envs=2,
        vectorization_mode="sync",
        wrappers=[lambda e: RecordEpisodes(e, tmp_path, study="vec", arm="random", trials=trials)],
    )
    vec.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(400):
        vec.step(rng.integers(2, size=2))
    vec.close()
    files = sorted((tmp_path / "vec" / "episodes" / "random").glob("*.mcap"))
    assert [p.name for p in files] == [f"trial-{k:06d}.mcap" for k in range(5)]
    for p in files:
        check_episode(p)


def test_what_cannot_be_recorded_is_one_clear_error(tmp_path):
    with pytest.raises(EnvError, match="name the study and arm"):
        RecordEpisodes(gymnasium.make("CartPole-v1"), tmp_path)
    with pytest.raises(EnvError, match="study must be"):
        RecordEpisodes(gymnasium.make("CartPole-v1"), tmp_path, study="../x", arm="a")

    class Texts(EveryKind):
        def __init__(self) -> None:
            super().__init__()
            self.observation_space = spaces.Text(5)

    with pytest.raises(EnvError, match="a Text space cannot be recorded"):
        RecordEpisodes(Texts(), tmp_path, study="s", arm="a")
    with pytest.raises(EnvError, match="leave study= and arm= out"):
        import envs  # noqa: F401

        RecordEpisodes(gymnasium.make("groundhog/Forage-v0"), tmp_path, study="s", arm="a")
