"""The swarm worlds as a PettingZoo ParallelEnv: PettingZoo's own API and seed tests, for the
swarm, the diverse swarm and Groundhog Day with virtual agents."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

from envs import EnvError, SwarmParallelEnv
from envs.swarm import parallel_env
from record import load_study
from record.run import RunOptions, record_study
from tests.conftest import STUDIES

pytestmark = pytest.mark.filterwarnings("ignore:reset option 'options' ignored")


@pytest.fixture(scope="module")
def training(tmp_path_factory):
    """The training episodes of a Groundhog Day arm (recorded as `groundhog record` does)."""
    study = load_study(STUDIES / "gd-individual.toml")
    out = tmp_path_factory.mktemp("gd")
    record_study(study, out=out, trials=1, arms=["individual-a"], run=RunOptions(workers=1, progress=False))
    paths = sorted((out / study.name / "training").rglob("*.mcap"))
    assert paths
    return study, paths


@pytest.mark.parametrize(("study", "arm"), [("swarm-both-ambiguities", "ate-b"), ("diverse-swarm", None)])
def test_pettingzoo_api_and_seed_tests_pass(study, arm):
    parallel_api_test(parallel_env(study=study, arm=arm), num_cycles=1000)
    parallel_seed_test(lambda: parallel_env(study=study, arm=arm))


def test_groundhog_day_as_an_environment_the_virtual_agents_are_seen(training):
    study, paths = training
    make = lambda: SwarmParallelEnv(study, "individual-a", replay=paths[:5])  # noqa: E731
    parallel_api_test(make(), num_cycles=1000)
    parallel_seed_test(make)
    env = make()
    obs, _infos = env.reset(seed=0)
    seen = 0
    while env.agents:
        obs, _r, _term, _trunc, _info = env.step({a: 0 for a in env.agents})  # the robot stays; they move
        seen += sum(int(o["robots"].sum()) for o in obs.values())
    assert seen > 0
    alone = SwarmParallelEnv(study, "individual-a")
    alone.reset(seed=0)
    assert all(int(o["robots"].sum()) == 0 for o in alone.step({"robot_0": 0})[0].values())


def test_the_hidden_headings_are_in_info_only_and_rewards_follow_the_world():
    env = SwarmParallelEnv("swarm-both-ambiguities", "ate-b")
    obs, infos = env.reset(seed=3)
    assert "heading" not in obs["robot_0"] and 1 <= infos["robot_0"]["heading"] <= 8
    assert infos["robot_0"]["scenario"]["world"] == "foraging-swarm"
    _obs, rewards, _term, trunc, _infos = env.step({a: 0 for a in env.agents})
    assert set(rewards.values()) <= {0.0} and not any(trunc.values())
    _obs, rewards, *_rest = env.step({a: 1 for a in env.agents})  # moves cost 1, or nothing if blocked
    assert set(rewards.values()) <= {-1.0, 0.0, -1000.0}


def test_bad_steps_are_refused():
    env = SwarmParallelEnv("swarm-both-ambiguities", "ate-b")
    with pytest.raises(EnvError, match="no agent 'robot_99'"):
        env.observation_space("robot_99")
    env.reset(seed=0)
    with pytest.raises(EnvError, match="no action for robot_1"):
        env.step({"robot_0": 0})
    with pytest.raises(EnvError, match="not in Discrete"):
        env.step(dict.fromkeys(env.agents, np.int64(11)))
    with pytest.raises(EnvError, match="no arm 'nope'"):
        SwarmParallelEnv("swarm-both-ambiguities", "nope")
