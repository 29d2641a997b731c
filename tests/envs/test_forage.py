"""groundhog/Forage-v0: Gymnasium's checks, the study's trials through any agent loop, the recorder."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs
from envs import BundledAgent, EnvError, ForageEnv, RecordEpisodes
from record import load_study
from record.episode import check_episode, read_episode
from record.errors import ConfigError
from record.run import RunOptions, record_study
from replay.verify import verify_episode
from tests.conftest import STUDIES

FULLMAP_STUDIES = ("single-fsm-vs-mdp", "single-mmmdp-voting")


def _arms():
    for name in FULLMAP_STUDIES:
        for arm in load_study(STUDIES / f"{name}.toml").arms:
            yield pytest.param(name, arm.name, id=f"{name}:{arm.name}")


@pytest.mark.parametrize(("study", "arm"), list(_arms()))
def test_gymnasium_check_env_passes_under_every_bundled_scenario(study, arm):
    env = gymnasium.make("groundhog/Forage-v0", study=study, arm=arm)
    check_env(env.unwrapped)
    assert env.unwrapped.observation_space is env.unwrapped.observation_space  # one space object
    env.close()


def test_the_spec_is_json_and_names_a_string_entry_point():
    spec = json.loads(gymnasium.spec("groundhog/Forage-v0").to_json())
    assert spec["entry_point"] == envs.ENV_IDS["groundhog/Forage-v0"] == "envs.forage:ForageEnv"
    env = gymnasium.make("envs:groundhog/Forage-v0", arm="mdp-T1")
    assert env.unwrapped.arm.name == "mdp-T1"


def _drive(env: gymnasium.Env, trials: int, seed: int) -> list[float]:
    """Run ``trials`` trials of the arm's own decision-maker through ``env``; each trial's return."""
    returns, agent = [], None
    for trial in range(trials):
        obs, info = env.reset(seed=seed) if trial == 0 else env.reset()
        assert info["trial"] == trial and info["seed"] == seed
        agent = agent or BundledAgent(env)
        agent.reset()
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _info = env.step(agent.act(obs))
            total += reward
            done = terminated or truncated
        returns.append(total)
    return returns


@pytest.mark.parametrize(
    ("study", "arm"),
    [("single-fsm-vs-mdp", "fsm-T1"), ("single-fsm-vs-mdp", "mdp-T2"), ("single-mmmdp-voting", "wmv-T1")],
)
def test_a_bundled_robot_driven_through_the_env_makes_the_episodes_groundhog_record_writes(tmp_path, study, arm):
    """Acceptance 2 (full-map world): FSM, MDP and WMV robots, 3 trials each, byte for byte."""
    loaded = load_study(STUDIES / f"{study}.toml")
    record_study(loaded, out=tmp_path / "ref", trials=3, arms=[arm], run=RunOptions(workers=1, progress=False))
    env = RecordEpisodes(gymnasium.make("groundhog/Forage-v0", study=study, arm=arm), tmp_path / "env")
    returns = _drive(env, 3, loaded.seed)
    env.close()
    assert len(env.recorded) == 3
    for trial, path in enumerate(env.recorded):
        rel = path.relative_to(tmp_path / "env")
        assert path.read_bytes() == (tmp_path / "ref" / rel).read_bytes(), rel
        ep = check_episode(path)
        assert ep.summary is not None and ep.summary.U_total == returns[trial]
    if arm.startswith("wmv"):
        assert any(topic == "/arbitration" for topic in read_episode(env.recorded[0]).topics)
    assert verify_episode(env.recorded[0]).ok


def test_reset_without_a_seed_starts_the_next_trial_and_a_seed_repeats_one(tmp_path):
    env = gymnasium.make("groundhog/Forage-v0", arm="fsm-T1")
    _obs, info = env.reset()
    assert (info["seed"], info["trial"]) == (load_study(STUDIES / "single-fsm-vs-mdp.toml").seed, 0)
    assert env.reset()[1]["trial"] == 1
    assert env.reset(seed=5, options={"trial": 7})[1]["trial"] == 7
    first = [env.step(9)[1] for _ in range(3)]  # GRAB draws from the world's stream
    env.reset(seed=5, options={"trial": 7})
    assert [env.step(9)[1] for _ in range(3)] == first
    env.reset(seed=5, options={"arm": "mdp-T2"})
    assert env.unwrapped.arm.name == "mdp-T2"


def test_the_heading_is_never_in_the_observation_and_the_conditions_are_echoed():
    env = gymnasium.make("groundhog/Forage-v0", arm="fsm-T2")
    obs, info = env.reset(seed=1)
    assert set(obs) == {"x", "y", "has_food", "battery", "food"}
    assert info["scenario"]["map"] == env.unwrapped.scenario.map and info["heading"] == env.unwrapped.scenario.heading


def test_the_study_horizon_truncates_and_until_terminal_ends_at_a_dead_battery():
    env = gymnasium.make("groundhog/Forage-v0", arm="fsm-T0")
    env.reset(seed=0)
    steps = env.unwrapped.scenario.steps
    ends = [env.step(1)[2:4] for _ in range(steps)]  # east into the wall, then stuck: never terminal
    assert ends[-1] == (False, True) and not any(t or u for t, u in ends[:-1])
    with pytest.raises(gymnasium.error.ResetNeeded):
        env.step(0)
    env = gymnasium.make("groundhog/Forage-v0", arm="fsm-T0", until="terminal")
    env.reset(seed=0)
    for t in range(steps):
        obs, reward, terminated, truncated, _info = env.step(3 if t < 2 or t % 2 else 7)  # to and fro, off home
        if terminated:
            break
    assert terminated and not truncated and obs["battery"] == 0 and reward == -1000.0


def test_bad_arguments_are_one_clear_error():
    with pytest.raises(EnvError, match=r"no arm 'nope'.*fsm-T0"):
        gymnasium.make("groundhog/Forage-v0", arm="nope")
    with pytest.raises(EnvError, match="no arm of the world"):
        ForageEnv(study=STUDIES / "swarm-map-d.toml")
    env = gymnasium.make("groundhog/Forage-v0")
    with pytest.raises(gymnasium.error.ResetNeeded):
        env.unwrapped.step(0)
    env.reset(seed=0)
    with pytest.raises(EnvError, match="not in Discrete"):
        env.unwrapped.step(11)
    with pytest.raises(EnvError, match="unknown reset option 'heading'"):
        env.reset(options={"heading": 3})
    with pytest.raises(EnvError, match="trial must be a non-negative integer"):
        env.reset(options={"trial": -1})
    with pytest.raises(EnvError, match="until must be one of"):
        ForageEnv(until="forever")


def test_the_recorder_commits_only_whole_trials_and_never_replaces_one(tmp_path):
    env = RecordEpisodes(gymnasium.make("groundhog/Forage-v0", arm="fsm-T0"), tmp_path)
    env.reset(seed=0)
    for _ in range(10):
        env.step(0)
    env.reset(seed=0, options={"trial": 1})  # trial 0 abandoned: not a trial of the study
    arm_dir = tmp_path / "single-fsm-vs-mdp" / "episodes" / "fsm-T0"
    assert not arm_dir.exists()  # nothing of a trial is on disk before it is whole
    rng = np.random.default_rng(0)
    done = False
    while not done:
        *_rest, terminated, truncated, _info = env.step(int(rng.integers(11)))
        done = terminated or truncated
    assert env.flush() == [arm_dir / "trial-000001.mcap"]
    assert [p.name for p in arm_dir.iterdir()] == ["trial-000001.mcap"]
    check_episode(arm_dir / "trial-000001.mcap")  # a random policy's trial is a valid episode of the world,
    assert not verify_episode(arm_dir / "trial-000001.mcap").ok  # but not of the arm's FSM: verify says so
    with pytest.raises(EnvError, match="already recorded"):
        env.reset(seed=0, options={"trial": 1})
    env.close()
    assert [p.name for p in arm_dir.iterdir()] == ["trial-000001.mcap"]


def test_an_episode_another_process_commits_meanwhile_is_not_replaced(tmp_path):
    """The recorder lists an arm's folder once; a file that appears there afterwards under a trial's
    name is caught when that trial is committed (the error surfaces at flush)."""
    env = RecordEpisodes(gymnasium.make("groundhog/Forage-v0", arm="fsm-T0"), tmp_path)
    env.reset(seed=0, options={"trial": 2})
    arm_dir = tmp_path / "single-fsm-vs-mdp" / "episodes" / "fsm-T0"
    arm_dir.mkdir(parents=True)
    (arm_dir / "trial-000002.mcap").write_bytes(b"theirs")
    done = False
    while not done:
        *_rest, terminated, truncated, _info = env.step(0)
        done = terminated or truncated
    with pytest.raises(EnvError, match="recorded by someone else meanwhile: not replaced"):
        env.flush()
    assert (arm_dir / "trial-000002.mcap").read_bytes() == b"theirs"
    env.close()


def test_the_recorder_refuses_a_foreign_environment(tmp_path: Path):
    with pytest.raises(EnvError, match="not a Groundhog environment"):
        RecordEpisodes(gymnasium.make("CartPole-v1"), tmp_path)


def test_a_dead_robots_grab_and_drop_do_nothing_and_its_episode_validates(tmp_path):
    """The full-map world's rule (a dead robot's GRAB and DROP have no effect and no event) is the
    validator's rule too."""
    env = RecordEpisodes(gymnasium.make("groundhog/Forage-v0", arm="fsm-T0"), tmp_path)
    obs, _info = env.reset(seed=0)
    t = 0
    while obs["battery"] > 0:
        obs, *_rest = env.step(3 if t < 2 or t % 2 else 7)
        t += 1
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(9 if t % 2 else 10)
        assert reward == 0.0 and info["events"] == []
        done, t = terminated or truncated, t + 1
    (path,) = env.flush()
    assert check_episode(path).summary is not None


def test_a_sync_vector_env_records_whole_trials_without_phantom_steps(tmp_path):
    """gymnasium.make_vec(..., "sync") with next-step autoreset: two sub-envs share the trials to
    record; every episode is one whole trial of the study's seed."""
    trials = iter(range(6))
    vec = gymnasium.make_vec(
        "groundhog/Forage-v0",
        num_envs=2,
        vectorization_mode="sync",
        wrappers=[lambda e: RecordEpisodes(e, tmp_path, trials=trials)],
        arm="fsm-T1",
    )
    vec.reset(seed=123)  # the sub-envs' seeds (123, 124) are not the study's: the recorder uses its own
    rng = np.random.default_rng(0)
    for _ in range(5 * 100):
        vec.step(rng.integers(11, size=2))
    vec.close()
    arm_dir = tmp_path / "single-fsm-vs-mdp" / "episodes" / "fsm-T1"
    files = sorted(p.name for p in arm_dir.iterdir())
    assert files == [f"trial-{k:06d}.mcap" for k in range(6)]
    study_seed = load_study(STUDIES / "single-fsm-vs-mdp.toml").seed
    for name in files:
        ep = check_episode(arm_dir / name)  # exactly `steps` steps: no phantom step at the autoreset
        assert ep.info.seed_entropy == study_seed


def test_make_with_scenario_overrides_runs_another_condition_and_checks_its_keys(tmp_path):
    base = gymnasium.make("groundhog/Forage-v0", arm="mdp-T2")
    other = gymnasium.make("groundhog/Forage-v0", arm="mdp-T2", scenario={"true_model": "T0", "steps": 7})
    _obs, info = other.reset(seed=0)
    assert info["scenario"]["true_model"] == "T0" and info["arm"] == "mdp-T2"
    assert base.reset(seed=0)[1]["scenario"]["true_model"] != "T0"
    assert other.unwrapped.arm.scenario_sha256 != base.unwrapped.arm.scenario_sha256
    steps = 0
    while True:
        *_rest, terminated, truncated, _info = other.step(0)
        steps += 1
        if terminated or truncated:
            break
    assert steps == 7  # the override's horizon
    recorder = RecordEpisodes(other, tmp_path)
    recorder.reset(seed=0)
    for _ in range(7):
        recorder.step(0)
    recorder.close()
    episode = check_episode(recorder.recorded[0])
    assert episode.info.scenario_sha256 == other.unwrapped.arm.scenario_sha256  # its own condition, attached
    with pytest.raises(ConfigError, match=r"scenario= of arm mdp-T2 .*Expected `int`, got `str` - at `\$\.steps`"):
        gymnasium.make("groundhog/Forage-v0", arm="mdp-T2", scenario={"steps": "many"})
    with pytest.raises(ConfigError, match="unknown field `colour`"):
        gymnasium.make("groundhog/Forage-v0", arm="mdp-T2", scenario={"colour": "red"})
