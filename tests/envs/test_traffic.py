"""groundhog/TrafficSignal-v0: Gymnasium's checks, the bundled controllers step by step, the recorder."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs  # noqa: F401 - registers groundhog/*
from envs import BundledAgent, EnvError, RecordEpisodes
from record import load_study
from record.episode import check_episode
from record.run import RunOptions, record_study
from replay.verify import verify_episode
from tests.conftest import STUDIES
from tests.support.studies import small_study

ARMS = [a.name for a in load_study(STUDIES / "traffic-mm-pomdp.toml").arms]


@pytest.mark.parametrize("arm", ARMS)
def test_gymnasium_check_env_passes_under_every_bundled_scenario(arm):
    env = gymnasium.make("groundhog/TrafficSignal-v0", arm=arm)
    check_env(env.unwrapped)
    env.close()


def test_the_observation_is_the_sensor_reading_and_the_queues_are_in_info():
    env = gymnasium.make("groundhog/TrafficSignal-v0", arm="fsm-T0O1")
    obs, info = env.reset(seed=4)
    assert obs.tolist() == [0, 0] and (info["m"], info["n"], info["light"]) == (0, 0, 0)
    assert info["scenario"]["true_observation"] == "O1"
    total = 0.0
    for t in range(env.unwrapped.scenario.steps):
        queues = info["m"] + info["n"]
        obs, reward, terminated, truncated, info = env.step(t % 2)
        assert obs in env.observation_space and reward == -queues and not terminated
        total += reward
    assert truncated and total < 0


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    path = small_study(tmp_path_factory.mktemp("traffic"))
    return path, load_study(path)


@pytest.mark.parametrize("arm", [pytest.param("wmv-T1O0", marks=pytest.mark.slow), "pomdp-T0O1", "fsm-T2O0"])
def test_a_bundled_controller_driven_through_the_env_makes_the_episodes_groundhog_record_writes(tmp_path, small, arm):
    """Acceptance 2 (traffic): the WMV, POMDP and fixed-time controllers, 3 trials each, byte for byte."""
    path, study = small
    record_study(study, out=tmp_path / "ref", trials=3, arms=[arm], run=RunOptions(workers=1, progress=False))
    env = RecordEpisodes(gymnasium.make("groundhog/TrafficSignal-v0", study=path, arm=arm), tmp_path / "env")
    agent = None
    for trial in range(3):
        obs, _info = env.reset(seed=study.seed) if trial == 0 else env.reset()
        agent = agent or BundledAgent(env)
        agent.reset()
        done = False
        while not done:
            obs, _r, terminated, truncated, _info = env.step(agent.act(obs))
            done = terminated or truncated
    env.close()
    assert len(env.recorded) == 3
    for p in env.recorded:
        rel = p.relative_to(tmp_path / "env")
        assert p.read_bytes() == (tmp_path / "ref" / rel).read_bytes(), rel
        check_episode(p)
    assert verify_episode(env.recorded[0]).ok


def test_bad_actions_and_arms_are_refused():
    env = gymnasium.make("groundhog/TrafficSignal-v0")
    env.reset(seed=0)
    with pytest.raises(EnvError, match="not in Discrete"):
        env.unwrapped.step(2)
    with pytest.raises(EnvError, match="no arm of the world"):
        gymnasium.make("groundhog/TrafficSignal-v0", study="single-fsm-vs-mdp")
    with pytest.raises(EnvError, match="no arm 'fsm-T9O0'"):
        env.reset(options={"arm": "fsm-T9O0"})
    assert np.array_equal(env.reset(seed=0, options={"arm": "wmv-T3O1"})[0], [0, 0])


def test_a_scenario_override_sets_the_horizon_and_is_echoed():
    env = gymnasium.make("groundhog/TrafficSignal-v0", scenario={"steps": 5})
    _obs, info = env.reset(seed=0)
    assert info["scenario"]["steps"] == 5
    truncated = [env.step(0)[3] for _ in range(5)]
    assert truncated == [False] * 4 + [True]
