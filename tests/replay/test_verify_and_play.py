"""``replay verify`` reproduces episodes from their stored scenario and seed; ``replay play`` streams them."""

from __future__ import annotations

import json

import msgspec
import pytest

from groundhog.cli import main
from record.config import load_study
from record.episode import EpisodeWriter, read_episode
from record.errors import PolicyCacheWarning
from record.run import RunOptions, record_study
from replay.errors import ReplayError
from replay.playback import play
from replay.verify import verify_episode
from tests.conftest import STUDIES


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("verify")
    for name, arms in (
        ("single-mmmdp-voting", ["wmv-T2", "fsm"]),
        ("swarm-time-varying", ["ate-d"]),
        ("gd-recursive-k", ["recursive-k4"]),
    ):
        study = load_study(STUDIES / f"{name}.toml")
        record_study(
            study, out=out, trials=1, arms=[a for a in arms if a != "fsm"], run=RunOptions(workers=1, progress=False)
        )
    study = load_study(STUDIES / "single-fsm-vs-mdp.toml")
    record_study(study, out=out, trials=1, arms=["fsm"], run=RunOptions(workers=1, progress=False))
    return out


def test_every_recorded_episode_reproduces(recorded):
    files = sorted(recorded.rglob("*.mcap"))
    assert len(files) >= 10  # includes Groundhog Day training episodes and a replaying trial
    for f in files:
        result = verify_episode(f)
        assert result.ok, (f, result.difference)
        assert result.steps == read_episode(f).info.steps


def test_an_altered_episode_names_the_first_differing_step_and_field(recorded, tmp_path):
    source = recorded / "swarm-time-varying" / "episodes" / "ate-d" / "trial-000000.mcap"
    ep = read_episode(source)
    altered = tmp_path / "swarm-time-varying" / "episodes" / "ate-d" / "trial-000000.mcap"
    attachments = {
        "scenario.toml": ("application/toml", ep.attachments["scenario.toml"]),
        "map.txt": ("text/plain", ep.attachments["map.txt"]),
    }
    with EpisodeWriter(altered, ep.info, attachments=attachments) as w:
        for topic, t, msg in ep.messages():
            if topic == "/step" and msg.step == 57:
                agents = list(msg.agents)
                agents[3] = msgspec.structs.replace(agents[3], battery=agents[3].battery + 1)
                msg = msgspec.structs.replace(msg, agents=agents)
            w.write(topic, msg, t // 1_000_000_000)
        w.finish(ep.summary)
    result = verify_episode(altered)
    assert not result.ok
    assert result.difference.startswith("step 57, topic /step, agent 3, field battery: recorded")


def test_verify_command_reports_and_exits(recorded, capsys):
    target = recorded / "single-fsm-vs-mdp" / "episodes" / "fsm-T1"
    assert main(["replay", "verify", str(target)]) == 0
    assert "1 reproduced, 0 differ" in capsys.readouterr().out


def test_play_streams_in_time_order_with_filters(recorded, capsys):
    path = recorded / "single-mmmdp-voting" / "episodes" / "wmv-T2" / "trial-000000.mcap"
    played = list(play(path, start=10, end=12, topics=["/step", "/arbitration"]))
    assert [t for _, t, _ in played] == sorted(t for _, t, _ in played)
    assert {topic for topic, _, _ in played} == {"/step", "/arbitration"}
    assert min(t for _, t, _ in played) == 10 * 10**9 and max(t for _, t, _ in played) == 12 * 10**9
    waits: list[float] = []
    list(play(path, rate=10.0, end=5, topics=["/step"], sleep=waits.append))
    # the fake sleep does not advance the clock, so each wait runs to the message's due time
    assert waits == pytest.approx([0.1, 0.2, 0.3, 0.4, 0.5], abs=0.02)
    assert main(["replay", "play", str(path), "--to", "1", "--topics", "/step"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    first = json.loads(lines[0])
    assert len(lines) == 2 and first["topic"] == "/step" and first["message"]["step"] == 0
    with pytest.raises(ReplayError, match="no topic /nope"):
        list(play(path, topics=["/nope"]))


def test_an_episode_written_before_a_scenario_field_existed_still_verifies(recorded, tmp_path):
    """Its scenario.toml lacks a field added since (which takes its default); the stored text is what is hashed."""
    from record.config import scenario_sha256

    source = recorded / "swarm-time-varying" / "episodes" / "ate-d" / "trial-000000.mcap"
    ep = read_episode(source)
    old_text = ep.attachments["scenario.toml"].decode()
    lines = [line for line in old_text.splitlines(keepends=True) if not line.startswith("replay_allow_short")]
    assert len(lines) < len(old_text.splitlines())  # a field with a default, as if the file predated it
    old_text = "".join(lines)
    info = msgspec.structs.replace(ep.info, scenario_sha256=scenario_sha256(old_text))
    older = tmp_path / "swarm-time-varying" / "episodes" / "ate-d" / "trial-000000.mcap"
    attachments = {
        "scenario.toml": ("application/toml", old_text.encode()),
        "map.txt": ("text/plain", ep.attachments["map.txt"]),
    }
    with EpisodeWriter(older, info, attachments=attachments) as w:
        for topic, t, msg in ep.messages():
            w.write(topic, msg, t // 1_000_000_000)
        w.finish(ep.summary)
    assert verify_episode(older).ok


def test_verify_with_fresh_policies_does_not_rest_on_the_policy_cache(tmp_path, monkeypatch):
    """A cache file forged with care (actions swapped, sha256 resealed, values within the model's
    bounds) is not sealed with the user's key, so it is solved again and verify is not misled; one
    sealed with that key (the key leaked with a copied cache folder) passes every check and misleads
    a default verify — ``fresh_policies`` solves again and is not misled even then."""
    import replay.verify as verify_module
    from record.run import record_study as record
    from tests.support.forgery import rewrite_cache_file as _rewrite
    from tests.support.studies import small_study

    monkeypatch.setenv("GROUNDHOG_CACHE", str(tmp_path / "cache"))
    study = load_study(small_study(tmp_path))
    record(study, out=tmp_path / "out", trials=1, arms=["pomdp-T0O0"], run=RunOptions(workers=1, progress=False))
    (episode,) = sorted((tmp_path / "out").rglob("*.mcap"))
    assert verify_episode(episode).ok
    policies = sorted((tmp_path / "cache" / "policies").glob("traffic-*.npz"))
    for path in policies:
        _rewrite(path, lambda a: a.__setitem__("actions", 1 - a["actions"]), reseal=True)
    monkeypatch.setattr(verify_module, "_RESOURCES", {})
    with pytest.warns(PolicyCacheWarning, match="not sealed"):
        (unsealed,) = verify_module.verify_episodes([episode])
    assert unsealed.ok, unsealed.difference
    for path in policies:  # solved again and replaced above: forge it once more, with the key
        _rewrite(path, lambda a: a.__setitem__("actions", 1 - a["actions"]), reseal=True, seal=True)
    monkeypatch.setattr(verify_module, "_RESOURCES", {})
    (trusting,) = verify_module.verify_episodes([episode])
    assert not trusting.ok and "action" in trusting.difference
    (fresh,) = verify_module.verify_episodes([episode], fresh_policies=True)
    assert fresh.ok, fresh.difference


def test_a_groundhog_day_episode_finds_its_replayed_episodes_only_in_its_dataset(tmp_path, capsys):
    """Issue 26, hole 8: an episode copied out of its dataset (shallow or deep) says where to point
    verify in one line; ``--root`` names the dataset, and nothing outside it is looked at."""
    import shutil

    study = load_study(STUDIES / "gd-individual.toml")
    arm = next(a for a in study.arms if a.scenario.replay_mode != "none")
    out = tmp_path / "out"
    record_study(study, out=out, trials=1, arms=[arm.name], run=RunOptions(workers=1, progress=False))
    episode = next((out / study.name / "episodes" / arm.name).glob("*.mcap"))
    assert read_episode(episode).info.replayed
    shallow = tmp_path / "x.mcap"
    deep = tmp_path / "a" / "b" / "c" / "d" / "e" / "x.mcap"
    deep.parent.mkdir(parents=True)
    for copy in (shallow, deep):
        shutil.copy(episode, copy)
        with pytest.raises(ReplayError, match=r"not inside a dataset .* \(--root\)"):
            verify_episode(copy)
        assert main(["replay", "verify", str(copy)]) == 1
        err_out = capsys.readouterr()
        assert "not inside a dataset" in err_out.out and "Traceback" not in err_out.err + err_out.out
        assert verify_episode(copy, root=out).ok
    assert main(["replay", "verify", str(shallow), "--root", str(out), "--quiet"]) == 0
    with pytest.raises(ReplayError, match="which is not a file at"):
        verify_episode(shallow, root=tmp_path / "a")  # a root without them: looked up there only
