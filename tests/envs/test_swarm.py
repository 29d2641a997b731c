"""The swarm worlds as PettingZoo environments (parallel and turn-based): PettingZoo's own API and
seed tests for the swarm, the diverse swarm and Groundhog Day with virtual agents; the arm's AT&E
robots driven turn by turn and recorded make the episodes `groundhog record` writes, byte for byte."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test, seed_test

from envs import BundledSwarm, EnvError, RecordAECEpisodes, RecordParallelEpisodes, SwarmAECEnv, SwarmParallelEnv
from envs.swarm import env as swarm_env
from envs.swarm import parallel_env
from record import load_study, read_episode
from record.episode.validation import check_episode
from record.run import RunOptions, record_study
from replay import verify_episode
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


@pytest.mark.slow  # PettingZoo's API test, 1000 cycles
def test_the_turn_based_env_passes_pettingzoos_api_and_seed_tests(training):
    api_test(swarm_env(study="swarm-both-ambiguities", arm="ate-b"), num_cycles=1000)
    seed_test(lambda: swarm_env(study="diverse-swarm"))
    study, paths = training
    api_test(SwarmAECEnv(study, "individual-a", replay=paths[:3]), num_cycles=200)


def _drive_turns(env, agent, trials: int, seed: int) -> None:
    for trial in range(trials):
        env.reset(seed=seed, options={"trial": trial})
        agent.reset()
        for name in env.agent_iter():
            _obs, _reward, terminated, truncated, _info = env.last()
            env.step(None if terminated or truncated else agent.act(name))
    env.close()


def _same_files(recorded, out, ref) -> None:
    for path in recorded:
        rel = path.relative_to(out)
        assert path.read_bytes() == (ref / rel).read_bytes(), rel


@pytest.mark.parametrize(
    ("study", "arm"),
    [("swarm-both-ambiguities", "ate-b"), pytest.param("diverse-swarm", "ate-c", marks=pytest.mark.slow)],
)
def test_the_arms_ate_robots_turn_by_turn_make_the_episodes_groundhog_record_writes(tmp_path, study, arm):
    """Acceptance 2 (swarm world): the AT&E swarm, 3 trials, byte for byte — notes, events, steps."""
    loaded = load_study(STUDIES / f"{study}.toml")
    record_study(loaded, out=tmp_path / "ref", trials=3, arms=[arm], run=RunOptions(workers=1, progress=False))
    env = RecordAECEpisodes(swarm_env(study=study, arm=arm), tmp_path / "env")
    _drive_turns(env, BundledSwarm(env), 3, loaded.seed)
    assert len(env.recorded) == 3
    _same_files(env.recorded, tmp_path / "env", tmp_path / "ref")
    assert {"/ate", "/interactions", "/events"} <= set(read_episode(env.recorded[0]).topics)
    assert verify_episode(env.recorded[0]).ok


def test_groundhog_day_turn_by_turn_among_the_virtual_agents_is_what_groundhog_record_writes(tmp_path):
    study = load_study(STUDIES / "gd-individual.toml")
    record_study(study, out=tmp_path, trials=2, arms=["individual-a"], run=RunOptions(workers=1, progress=False))
    paths = sorted((tmp_path / study.name / "training").rglob("*.mcap"))
    env = RecordAECEpisodes(SwarmAECEnv(study, "individual-a", replay=paths), tmp_path / "env")
    _drive_turns(env, BundledSwarm(env), 2, study.seed)
    assert len(env.recorded) == 2
    _same_files(env.recorded, tmp_path / "env", tmp_path)
    assert read_episode(env.recorded[0]).info.replayed


def test_any_agents_recorded_in_parallel_make_episodes_that_validate(tmp_path):
    env = RecordParallelEpisodes(parallel_env(study="swarm-both-ambiguities", arm="ate-b"), tmp_path)
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    while env.agents:
        env.step({a: int(rng.integers(11)) for a in env.agents})
    env.reset(seed=1, options={"trial": 1})  # abandoned: not a trial of the study
    env.step({a: 0 for a in env.agents})
    env.close()
    assert [p.name for p in env.recorded] == ["trial-000000.mcap"]
    assert not list(tmp_path.rglob("*.partial"))
    ep = check_episode(env.recorded[0])
    assert ep.summary is not None and ep.info.arm == "ate-b"
    assert all(a.task is None for s in read_episode(env.recorded[0]).steps() for a in s.agents)
    with pytest.raises(EnvError, match="already recorded"):
        again = RecordParallelEpisodes(parallel_env(study="swarm-both-ambiguities", arm="ate-b"), tmp_path)
        again.reset(seed=1)


def test_the_bundled_swarm_needs_the_turn_based_env_and_the_agent_whose_turn_it_is():
    with pytest.raises(TypeError, match="turn-based"):
        BundledSwarm(parallel_env(study="swarm-both-ambiguities", arm="ate-b"))
    env = swarm_env(study="swarm-both-ambiguities", arm="ate-b")
    env.reset(seed=0)
    agent = BundledSwarm(env)
    agent.reset()
    with pytest.raises(EnvError, match="robot_0's turn"):
        agent.act("robot_1")
    with pytest.raises(EnvError, match="not a Groundhog swarm environment"):
        RecordAECEpisodes(_NotOurs(), "out")


class _NotOurs:
    unwrapped = None


def test_a_scenario_override_changes_the_perception_and_so_the_spaces():
    env = swarm_env(study="swarm-both-ambiguities", arm="ate-b", scenario={"perception_range": 2})
    assert env.observation_space("robot_0")["food"].shape == (5, 5)
    env.reset(seed=0)
    assert env.infos["robot_0"]["scenario"]["perception_range"] == 2


@pytest.mark.parametrize(("study", "arm"), [("swarm-both-ambiguities", "ate-b"), ("diverse-swarm", None)])
def test_the_joint_swarm_env_passes_gymnasiums_checker_and_sums_the_team_reward(study, arm):
    import gymnasium
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make("groundhog/Swarm-v0", study=study, arm=arm)
    check_env(env.unwrapped)
    obs, info = env.reset(seed=2)
    assert list(obs) == env.unwrapped.agents and info["arm"] == env.unwrapped.swarm.arm.name
    _obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert reward == sum(info["rewards"]) and not terminated and not truncated
    with pytest.raises(EnvError, match="one action 0-10 per robot"):
        env.step(np.zeros(3, dtype=np.int64))
