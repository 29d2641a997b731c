"""The generic world (issue 23, point 3 and acceptance 4): Gymnasium's own CartPole-v1 and
FrozenLake-v1 recorded under two conditions each, validated, verified and analysed; forged steps
refused."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from analyze import analyze_study
from record import load_study
from record.episode import check_episode, read_episode
from record.errors import ConfigError, EpisodeError, RecordError
from record.run import RunOptions, record_study
from replay.verify import verify_episodes
from tests.support.forgery import forge

CODE = {"mine": "tests.support.qlearner:random_factory"}

STUDY = """
reproduces = "Table 4.5.2"
title = "TITLE"
seed = 11
trials = 4

[defaults]
world = "gymnasium"
env_id = "ENV"
steps = 300

[columns.plain]
label = "as made"
PLAIN

[columns.perturbed]
label = "perturbed"
PERTURBED

[groups.random]
label = "random"
policy = { kind = "random" }

[groups.mine]
label = "mine"
policy = { kind = "external", name = "mine" }

[[comparisons]]
name = "mine vs random"
baseline = "random"
methods = ["mine"]
"""

CASES = {
    "cartpole": ("CartPole-v1", "", "sticky_action = 0.25"),
    "frozenlake": ("FrozenLake-v1", "kwargs = { is_slippery = false }", "kwargs = { is_slippery = true }"),
}


def _write(tmp: Path, name: str) -> Path:
    env, plain, perturbed = CASES[name]
    text = STUDY.replace("TITLE", f"{env} under two conditions").replace("ENV", env)
    path = tmp / f"{name}.toml"
    path.write_text(text.replace("PLAIN", plain).replace("PERTURBED", perturbed))
    return path


@pytest.fixture(scope="module", params=sorted(CASES))
def recorded(request, tmp_path_factory):
    tmp = tmp_path_factory.mktemp(request.param)
    study = load_study(_write(tmp, request.param))
    record_study(study, out=tmp / "out", policies=CODE, run=RunOptions(workers=1, progress=False))
    return tmp, study


def test_the_episodes_validate_verify_and_analyse(recorded):
    tmp, study = recorded
    files = sorted((tmp / "out" / study.name / "episodes").rglob("*.mcap"))
    assert len(files) == 16
    for f in files:
        ep = check_episode(f)
        assert ep.info.world == "gymnasium" and ep.summary.steps_run <= 300
        assert json.loads(ep.attachments["gym.json"])["env_id"] == study.arms[0].scenario.env_id
    assert all(v.ok for v in verify_episodes(files, policies=CODE))
    result = analyze_study(study, out=tmp / "out")
    table = (result.reports / "percent_change.csv").read_text()
    assert "mine vs random" in table and "perturbed" in table


@pytest.mark.slow  # records each study again
def test_two_workers_give_the_bytes_of_one(recorded):
    tmp, study = recorded
    record_study(study, out=tmp / "two", policies=CODE, run=RunOptions(workers=2, progress=False))

    def hashes(root: Path) -> dict[str, str]:
        return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest() for p in root.rglob("*.mcap")}

    assert hashes(tmp / "out") == hashes(tmp / "two")


def _steps(step_topic: str, change):
    def payload(topic: str, log_time: int, data: bytes) -> bytes | None:
        if topic != step_topic:
            return data
        step = json.loads(data)
        return json.dumps(change(step) or step, separators=(",", ":")).encode()

    return payload


def _at(k: int, change):
    return lambda s: change(s) if s["step"] == k else None


def test_a_forged_step_fails_validation(recorded, tmp_path):
    tmp, study = recorded
    src = sorted((tmp / "out" / study.name / "episodes" / "random-plain").glob("*.mcap"))[0]
    cartpole = "CartPole" in study.arms[0].scenario.env_id

    def out_of_space(s):
        if cartpole:
            s["observation"][0] = 9.6  # beyond the cart's bound of 4.8
        else:
            s["observation"] = 16  # FrozenLake has 16 cells, 0-15
        return s

    forgeries = {
        "observation": {"payload": _steps("/gym/step", _at(0, out_of_space))},
        "action": {"payload": _steps("/gym/step", _at(0, lambda s: {**s, "action": 7}))},
        "reward": {"payload": _steps("/gym/step", _at(0, lambda s: {**s, "reward": s["reward"] + 1}))},
        "ended-early": {"payload": _steps("/gym/step", _at(0, lambda s: {**s, "terminated": True}))},
        "extra-field": {"payload": _steps("/gym/step", _at(0, lambda s: {**s, "value": 1}))},
        "loose-schema": {
            "schemas": lambda name, data: data.replace(b'"additionalProperties":false', b'"additionalProperties":true')
        },
        "other-env": {"attachments": lambda n, d: d.replace(b'"env_id":"', b'"env_id":"x') if n == "gym.json" else d},
        "no-note": {"attachments": lambda n, d: b"{}" if n == "gym.json" else d},
    }
    for name, forgery in forgeries.items():
        dst = forge(src, tmp_path / name / "gymstudy" / "episodes" / "random-plain" / src.name, **forgery)
        with pytest.raises(EpisodeError) as caught:
            check_episode(dst)
        assert "\n" not in str(caught.value), name
    honest = forge(src, tmp_path / "honest" / src.name)
    check_episode(honest)
    assert read_episode(honest).summary == read_episode(src).summary


def test_a_study_cannot_make_groundhog_import_an_environment_module(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(STUDY.replace("ENV", "tests.support.tripwire:Env-v0").replace("PLAIN", "").replace("PERTURBED", ""))
    with pytest.raises(ConfigError, match="env_id must be a registered Gymnasium id"):
        load_study(path)
    path.write_text(STUDY.replace("ENV", "NoSuchEnv-v9").replace("PLAIN", "").replace("PERTURBED", ""))
    study = load_study(path)
    with pytest.raises(RecordError, match="no Gymnasium environment 'NoSuchEnv-v9' is registered"):
        record_study(study, out=tmp_path, trials=1, arms=["random"], run=RunOptions(workers=1, progress=False))
