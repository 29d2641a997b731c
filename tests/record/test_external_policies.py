"""External decision-makers in studies (issue 23, points 4-5): recorded beside the bundled robots,
validated, verified with the same factory, analysed; reproducible across workers; and code is
imported only when the user names it."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium
import pytest

from record import load_study
from record.episode import check_episode, read_episode
from record.errors import ConfigError, RecordError
from record.run import RunOptions, record_study
from replay.verify import verify_episode, verify_episodes
from tests.conftest import REPO
from tests.support.forgery import forge
from tests.support.studies import small_study

Q = "tests.support.qlearner:factory"

STUDY = """
reproduces = "Table 4.5.2"
title = "Q-learner vs FSM and MDP"
seed = 7
trials = 6

[defaults]
world = "foraging-fullmap"
steps = 100
battery_size = 10
heading = 1

[columns.T0]
label = "T0^t"
map = "5x5-t0"
true_model = "T0^t"

[columns.T2]
label = "T2^t"
map = "5x5-t2"
true_model = "T2^t"

[groups.fsm]
label = "FSM (baseline)"
policy = { kind = "fsm", selection = "weighted" }

[groups.mdp]
label = "MDP"
policy = { kind = "mdp", model = "T0" }

[groups.q]
label = "Q-learning"
policy = { kind = "external", name = "NAME" }

[[comparisons]]
name = "Q-learning and MDP vs FSM"
baseline = "fsm"
methods = ["mdp", "q"]
"""


def _study(tmp: Path, name: str = "q-learner") -> Path:
    path = tmp / "qstudy.toml"
    path.write_text(STUDY.replace("NAME", name))
    return path


def _same_outcome(agent, home: frozenset, width: int = 5, height: int = 5) -> int | None:
    """Another action with this step's outcome (None if the step has none): STAY away from home
    and DROP away from home change nothing and cost nothing; two moves into the map's edge neither
    move nor cost differently."""
    from policies import DELTAS

    def off(a: int) -> bool:
        dx, dy = DELTAS[a]
        return not (0 <= agent.x + dx < width and 0 <= agent.y + dy < height)

    if agent.battery == 0:
        return None
    if agent.action == 0 and (agent.x, agent.y) not in home:
        return 10
    if not 1 <= agent.action <= 8 or not off(agent.action):
        return None
    return next((a for a in range(1, 9) if a != agent.action and off(a)), None)


def _hashes(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(root.rglob("*.mcap"))}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("external")
    study = load_study(_study(tmp))
    record_study(study, out=tmp / "one", policies={"q": Q}, run=RunOptions(workers=1, progress=False))
    return tmp, study


@pytest.mark.slow  # records the study twice
def test_an_external_arm_is_recorded_and_two_workers_give_the_bytes_of_one(recorded):
    tmp, study = recorded
    record_study(study, out=tmp / "two", policies={"q": Q}, run=RunOptions(workers=2, progress=False))
    one, two = _hashes(tmp / "one"), _hashes(tmp / "two")
    assert len(one) == 36 and one == two
    for path in (tmp / "one").rglob("*.mcap"):
        check_episode(path)
    ep = read_episode(next((tmp / "one" / study.name / "episodes" / "q-T0").glob("*.mcap")))
    assert ep.info.policy == "external/q-learner"


def test_verify_re_simulates_with_the_factory_and_catches_an_altered_step(recorded, tmp_path):
    tmp, study = recorded
    episodes = sorted((tmp / "one" / study.name / "episodes").glob("q-*/*.mcap"))
    assert all(v.ok for v in verify_episodes(episodes, policies={"q": Q}))
    results = list(verify_episodes(episodes[:1]))
    assert not results[0].ok and "name its code" in (results[0].error or "")
    # An action changed for one with the same outcome (STAY away from home for DROP there, a move
    # into the map's edge for another): every rule still holds, so validate cannot tell; verify can.
    home = frozenset(study.arm("q-T0").grid.home)
    found = None
    for src in episodes:
        ep = read_episode(src)
        for m in ep.raw:
            if m.topic == "/step" and (other := _same_outcome(ep.decode(m).agents[0], home)) is not None:
                found = src, m.log_time // 1_000_000_000, other
                break
        if found:
            break
    assert found is not None, "no step to alter without breaking a rule"
    src, where, replacement = found

    def altered(topic: str, log_time: int, data: bytes) -> bytes | None:
        if topic != "/step" or log_time // 1_000_000_000 != where:
            return data
        step = json.loads(data)
        step["agents"][0]["action"] = replacement
        return json.dumps(step, separators=(",", ":")).encode()

    dst = forge(src, tmp_path / src.relative_to(tmp / "one"), payload=altered)
    check_episode(dst)  # well-formed, every rule holds
    v = verify_episode(dst, policies={"q": Q})
    assert not v.ok and f"step {where}" in (v.difference or ""), v


@pytest.mark.slow  # analyse with the report
def test_analyze_reports_the_external_arm_beside_the_baselines(recorded):
    from analyze import analyze_study

    tmp, study = recorded
    result = analyze_study(study, out=tmp / "one", report=True)
    table = (result.reports / "percent_change.csv").read_text()
    assert "q vs fsm" in table and "mdp vs fsm" in table
    assert (result.reports / "report.html").exists()


def test_the_env_and_record_give_an_external_agent_the_same_trials(recorded, tmp_path):
    """The observations an external arm's agent gets in `groundhog record` are Forage-v0's."""
    import envs  # noqa: F401
    from envs import RecordEpisodes
    from tests.support.qlearner import factory

    tmp, study = recorded
    env = RecordEpisodes(gymnasium.make("groundhog/Forage-v0", study=study, arm="q-T2"), tmp_path)
    agent = factory(env.observation_space, env.action_space, study.seed)
    for trial in range(2):
        obs, _info = env.reset(seed=study.seed) if trial == 0 else env.reset()
        agent.reset(rng=env.unwrapped.agent_rng)
        done = False
        while not done:
            obs, _r, terminated, truncated, _info = env.step(agent.act(obs))
            done = terminated or truncated
    env.close()
    for path in env.recorded:
        rel = path.relative_to(tmp_path)
        assert path.read_bytes() == (tmp / "one" / rel).read_bytes(), rel


def test_an_external_traffic_controller(tmp_path):
    path = small_study(tmp_path)
    text = path.read_text() + '\n[groups.mine]\nlabel = "mine"\npolicy = { kind = "external", name = "random" }\n'
    path.write_text(text)
    study = load_study(path)
    arms = ["mine-T0O0", "fsm-T0O0"]
    code = {"mine": "tests.support.qlearner:random_factory"}
    record_study(
        study, out=tmp_path / "out", trials=2, arms=arms, policies=code, run=RunOptions(workers=1, progress=False)
    )
    mine = sorted((tmp_path / "out" / study.name / "episodes" / "mine-T0O0").glob("*.mcap"))
    assert len(mine) == 2
    for p in mine:
        check_episode(p)
    assert all(v.ok for v in verify_episodes(mine, policies={"random": "tests.support.qlearner:random_factory"}))


def test_missing_or_wrong_code_is_one_clear_error(tmp_path):
    study = load_study(_study(tmp_path))
    run = RunOptions(workers=1, progress=False)
    with pytest.raises(RecordError, match=r"arm q-T0 declares the external decision-maker 'q-learner'.*policies"):
        record_study(study, out=tmp_path, trials=1, run=run)
    with pytest.raises(RecordError, match="'nope' names no arm"):
        record_study(study, out=tmp_path, trials=1, policies={"q": Q, "nope": Q}, run=run)
    with pytest.raises(RecordError, match=r"cannot import 'no\.such\.module'"):
        record_study(study, out=tmp_path, trials=1, arms=["q"], policies={"q": "no.such.module:f"}, run=run)
    with pytest.raises(RecordError, match="named module:factory"):
        record_study(study, out=tmp_path, trials=1, arms=["q"], policies={"q": "os.system"}, run=run)
    with pytest.raises(ConfigError, match="external decision-maker's name"):
        load_study(_study(tmp_path, "os:system"))


@pytest.mark.slow  # five commands in child processes
def test_a_study_or_dataset_that_names_a_module_never_imports_it(tmp_path, recorded):
    """Acceptance 5: the declared name is a label only — record, analyze, validate, ls and verify
    of a study and dataset naming a module never import it."""
    tmp, study = recorded
    tripwire = tmp_path / "tripwire"
    env = {**os.environ, "GROUNDHOG_TRIPWIRE": str(tripwire)}
    evil = _study(tmp_path, "tests.support.tripwire")
    data = tmp_path / "data"
    # the same episodes, their scenario naming the tripwire module as the decision-maker's name
    for src in sorted((tmp / "one" / study.name / "episodes" / "q-T0").glob("*.mcap"))[:2]:
        forge(
            src,
            data / "qstudy" / "episodes" / "q-T0" / src.name,
            attachments=lambda name, body: (
                body.replace(b'name = "q-learner"', b'name = "tests.support.tripwire"')
                if name == "scenario.toml"
                else body
            ),
            info=lambda i: i,
        )
    commands = [
        ["record", str(evil), "--out", str(tmp_path / "o"), "--trials", "1", "--arms", "q"],
        ["analyze", str(evil), "--out", str(tmp_path / "o")],
        ["datasets", "validate", str(data)],
        ["datasets", "ls", str(data)],
        ["replay", "verify", str(data)],
    ]
    for argv in commands:
        done = subprocess.run(
            [sys.executable, "-m", "groundhog", *argv], cwd=REPO, env=env, capture_output=True, text=True, timeout=300
        )
        assert "Traceback" not in done.stderr, (argv, done.stderr)
        assert not tripwire.exists(), f"groundhog {' '.join(argv)} imported the module a study named"
