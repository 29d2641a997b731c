"""Datasets travel (issue 24): a Minari export of single-robot, traffic and swarm episodes loads with
minari.load_dataset, passes Minari's integrity checks and replays exactly; imports come back."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import pytest

from analyze import open_dataset
from analyze.errors import AnalyzeError
from groundhog.cli import main
from record import load_study
from record.run import RunOptions, record_study
from tests.conftest import STUDIES
from tests.support.studies import small_study

minari = pytest.importorskip("minari")


@pytest.fixture(autouse=True)
def _store(tmp_path, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))


def _metadata(dataset, episode_id: int) -> dict:
    return next(iter(dataset.storage.get_episode_metadata([episode_id])))


def _at(tree, t: int):
    """Step ``t`` of a (nested dict of) stacked observations."""
    return {k: _at(v, t) for k, v in tree.items()} if isinstance(tree, dict) else tree[t]


def _equal(a, b) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    return np.array_equal(a, b)


def _first(tree):
    return _first(next(iter(tree.values()))) if isinstance(tree, dict) else tree


def _check_and_replay(dataset) -> int:
    """Minari's own integrity checks, then every episode replayed from its seed and options."""
    env = dataset.recover_environment()
    steps = 0
    for ep in dataset.iterate_episodes():
        n = len(ep.actions)
        observations = ep.observations
        assert len(_first(observations)) == n + 1 and len(ep.rewards) == n  # N + 1 observations for N actions
        for t in range(n + 1):
            assert dataset.observation_space.contains(_at(observations, t))
        meta = _metadata(dataset, ep.id)
        obs, _info = env.reset(seed=meta["seed"], options=meta["options"])
        for t, action in enumerate(ep.actions):
            assert _equal(obs, _at(observations, t)), (ep.id, t)
            obs, reward, _terminated, _truncated, _info = env.step(action if np.ndim(action) else int(action))
            assert reward == ep.rewards[t], (ep.id, t)
        assert _equal(obs, _at(observations, n))
        steps += n
    assert steps == dataset.total_steps
    return steps


def test_a_single_robot_selection_exports_and_replays_exactly(recorded_fsm_vs_mdp):
    where = "arm IN ('fsm-T1', 'mdp-T2', 'mcts-T0') AND trial < 3"
    made = open_dataset(recorded_fsm_vs_mdp).to_minari("groundhog/fsm-vs-mdp-v0", where, author_email="x@y.z")
    assert made.total_episodes == 9
    dataset = minari.load_dataset("groundhog/fsm-vs-mdp-v0")
    assert _check_and_replay(dataset) == 900
    description = dataset.storage.metadata["description"]
    assert "single-fsm-vs-mdp" in description and "groundhog" in description


@pytest.mark.slow  # solves the small study's POMDPs first
def test_a_traffic_selection_exports_and_replays_exactly(tmp_path):
    path = small_study(tmp_path)
    study = load_study(path)
    record_study(
        study, out=tmp_path / "out", trials=2, arms=["wmv-T1O0", "fsm-T0O1"], run=RunOptions(workers=1, progress=False)
    )
    # the env is made from the study by path: the same file replays it
    open_dataset(tmp_path / "out").to_minari("groundhog/traffic-v0", study=path, author_email="x@y.z")
    dataset = minari.load_dataset("groundhog/traffic-v0")
    assert _check_and_replay(dataset) == 4 * study.arms[0].scenario.steps
    # acceptance 2 for the traffic world: imported back, each episode's steps equal the original's
    from record.episode import check_episode
    from record.importers import MinariImportOptions, import_minari

    report = import_minari("groundhog/traffic-v0", tmp_path / "in", MinariImportOptions(study="back"))
    originals = sorted(open_dataset(tmp_path / "out").episodes(), key=lambda e: (e.info.arm, e.info.trial))
    assert len(report.episodes) == len(originals) == 4
    for path_in, original in zip(report.episodes, originals, strict=True):
        ours, theirs = check_episode(path_in).decode_all("/gym/step"), original.decode_all("/traffic/step")
        assert len(ours) == len(theirs)
        previous = [0, 0]  # the reset observation
        for a, b in zip(ours, theirs, strict=True):
            assert a.observation == previous and a.action == b.action and a.reward == b.reward
            previous = list(b.observation)


def test_what_cannot_be_exported_is_one_clear_error(recorded_fsm_vs_mdp, tmp_path, capsys):
    ds = open_dataset(recorded_fsm_vs_mdp)
    with pytest.raises(AnalyzeError, match="NAMESPACE/NAME-vN"):
        ds.to_minari("../escape", "trial < 1")
    with pytest.raises(AnalyzeError, match="no valid episode"):
        ds.to_minari("groundhog/none-v0", "trial < 0")
    assert main(["datasets", "export-minari", str(recorded_fsm_vs_mdp), "--dataset-id", "gh/cli-v0",
                 "--where", "arm = 'fsm-T0' AND trial < 2", "--author-email", "x@y.z"]) == 0  # fmt: skip
    assert "gh/cli-v0: 2 episodes, 200 steps" in capsys.readouterr().out


def test_an_export_imports_back_step_for_step(recorded_fsm_vs_mdp, tmp_path):
    """Acceptance 2, first half: the imported episodes hold the originals' steps field by field."""
    from record.episode import check_episode, read_episode
    from record.importers import MinariImportOptions, import_minari

    source = open_dataset(recorded_fsm_vs_mdp)
    source.to_minari("groundhog/round-v0", "arm = 'mdp-T1' AND trial < 3", author_email="x@y.z")
    report = import_minari("groundhog/round-v0", tmp_path / "in", MinariImportOptions(study="back"))
    assert len(report.episodes) == 3
    originals = sorted(source.episodes("arm = 'mdp-T1' AND trial < 3"), key=lambda e: e.info.trial)
    for path, original in zip(report.episodes, originals, strict=True):
        imported = check_episode(path)
        assert imported.info.world == "gymnasium" and imported.info.source.startswith("minari:groundhog-round-v0")
        ours = imported.decode_all("/gym/step")
        theirs = original.decode_all("/step")
        assert len(ours) == len(theirs) == 100
        for a, b in zip(ours, theirs, strict=True):
            agent = b.agents[0]
            obs = a.observation
            assert (obs["x"], obs["y"], obs["has_food"], obs["battery"]) == (
                agent.x,
                agent.y,
                agent.has_food,
                agent.battery,
            )
            assert a.action == agent.action and a.reward == agent.reward
        assert imported.summary.U_total == original.summary.U_total
        assert read_episode(path).attachments["gym.json"]


def test_ls_and_info_say_where_an_imported_export_came_from(recorded_fsm_vs_mdp, tmp_path, capsys):
    open_dataset(recorded_fsm_vs_mdp).to_minari("groundhog/whence-v0", "arm = 'fsm-T1' AND trial = 2")
    assert main(["datasets", "import-minari", "groundhog/whence-v0", "--out", str(tmp_path / "in")]) == 0
    capsys.readouterr()
    assert main(["datasets", "ls", str(tmp_path / "in")]) == 0
    table = capsys.readouterr().out.splitlines()
    assert "source" in table[0].split() and "minari:groundhog-whence-v0" in table[1]
    path = next((tmp_path / "in").rglob("*.mcap"))
    assert main(["datasets", "info", str(path)]) == 0
    out = capsys.readouterr().out
    assert (
        "exported from: study single-fsm-vs-mdp, arm fsm-T1, trial 2, episode_id single-fsm-vs-mdp/fsm-T1/000002" in out
    )
    assert main(["datasets", "ls", str(recorded_fsm_vs_mdp), "--limit", "1"]) == 0
    assert "source" not in capsys.readouterr().out.splitlines()[0].split()  # nothing imported: no column


@pytest.mark.slow  # jax's start-up
def test_a_datacollector_dataset_imports_validates_and_analyses(tmp_path):
    """Acceptance 2, second half: Minari's own DataCollector around CartPole-v1."""
    pytest.importorskip("jax", reason="Minari's DataCollector needs jax (minari[create], in the test extra)")
    import gymnasium

    from record.episode import check_episode
    from record.importers import import_minari

    env = minari.DataCollector(gymnasium.make("CartPole-v1"), data_format="arrow")
    for seed in range(4):
        env.reset(seed=seed)
        done = False
        while not done:
            *_rest, terminated, truncated, _info = env.step(env.action_space.sample())
            done = terminated or truncated
    env.create_dataset("test/cartpole-v0", algorithm_name="random", author_email="x@y.z")
    report = import_minari("test/cartpole-v0", tmp_path / "in")
    assert len(report.episodes) == 4
    for path in report.episodes:
        check_episode(path)
    summaries = open_dataset(tmp_path / "in").summaries().collect()
    assert summaries.height == 4 and (summaries["U"] > 0).all()


def test_a_hostile_minari_dataset_is_refused_in_one_line_and_nothing_leaves_out(recorded_fsm_vs_mdp, tmp_path):
    """Acceptance 3: names with ../, huge declared sizes, arrays that do not match their space."""
    import json
    import os
    import shutil
    from pathlib import Path

    from record.errors import ImportSourceError
    from record.importers import import_minari

    open_dataset(recorded_fsm_vs_mdp).to_minari(
        "groundhog/base-v0", "arm = 'fsm-T0' AND trial < 2", author_email="x@y.z"
    )
    store = tmp_path / "minari" / "groundhog"
    outside = tmp_path / "outside"
    outside.mkdir()

    def variant(name: str, change) -> Path:
        folder = tmp_path / "hostile" / name
        shutil.copytree(store / "base-v0", folder)
        meta = folder / "data" / "metadata.json"
        data = json.loads(meta.read_text())
        change(data, folder / "data")
        meta.write_text(json.dumps(data))
        return folder

    def rename(data, _folder):
        data["dataset_id"] = "../../outside/evil-v0"

    def huge(data, _folder):
        data["total_steps"] = 10**12

    def widen(data, folder):  # the declared space is narrower than the stored observations
        data["observation_space"] = data["observation_space"].replace('"n": 5', '"n": 1')

    def fifo(_data, folder):  # a reader that opened it would wait for a writer forever
        episode = next(p for p in sorted(folder.iterdir()) if p.is_dir())
        target = next(episode.iterdir())
        target.unlink()
        os.mkfifo(target)

    for name, change in (("named", rename), ("huge", huge), ("space", widen), ("fifo", fifo)):
        with pytest.raises(ImportSourceError) as caught:
            import_minari(variant(name, change), tmp_path / f"out-{name}")
        assert "\n" not in str(caught.value)
    with pytest.raises(ImportSourceError, match="neither a folder nor a Minari dataset id"):
        import_minari("../../etc/passwd-v0/..", tmp_path / "out")
    assert list(outside.iterdir()) == []


@pytest.fixture(scope="module")
def recorded_swarm(tmp_path_factory):
    out = tmp_path_factory.mktemp("swarm")
    study = load_study(STUDIES / "swarm-both-ambiguities.toml")
    record_study(study, out=out, trials=2, arms=["ate-b", "baseline-b"], run=RunOptions(workers=1, progress=False))
    return out


@pytest.mark.slow  # replays 600 joint steps through Minari
def test_a_swarm_selection_exports_joint_and_replays_exactly(recorded_swarm):
    made = open_dataset(recorded_swarm).to_minari("groundhog/swarm-v0", "arm = 'ate-b'", author_email="x@y.z")
    assert made.total_episodes == 2
    dataset = minari.load_dataset("groundhog/swarm-v0")
    assert dataset.spec.env_spec.id == "groundhog/Swarm-v0"
    assert list(dataset.observation_space.spaces) == [f"robot_{k}" for k in range(8)]
    assert _check_and_replay(dataset) == 2 * 300


def test_a_swarm_selection_exports_one_dataset_per_robot(recorded_swarm, capsys):
    code = main(
        ["datasets", "export-minari", str(recorded_swarm), "--where", "arm = 'baseline-b' AND trial = 0",
         "--dataset-id", "groundhog/swarm-v1", "--swarm", "per-robot", "--author-email", "x@y.z"]
    )  # fmt: skip
    assert code == 0
    out = capsys.readouterr().out
    assert "groundhog/swarm-robot0-v1: 1 episodes, 300 steps" in out and "groundhog/swarm-robot7-v1" in out
    joint = open_dataset(recorded_swarm).to_minari("groundhog/swarm-v2", "arm = 'baseline-b' AND trial = 0")
    whole = next(joint.iterate_episodes())
    for k in (0, 7):
        robot = minari.load_dataset(f"groundhog/swarm-robot{k}-v1")
        ep = next(robot.iterate_episodes())
        assert robot.observation_space.contains(_at(ep.observations, 0))
        assert _equal(ep.observations, whole.observations[f"robot_{k}"])
        assert np.array_equal(ep.actions, whole.actions[:, k])
    rewards = [next(minari.load_dataset(f"groundhog/swarm-robot{k}-v1").iterate_episodes()).rewards for k in range(8)]
    assert np.allclose(np.sum(rewards, axis=0), whole.rewards)  # the joint reward is the team's


def test_a_swarm_episode_that_does_not_replay_is_not_exported(recorded_swarm, tmp_path):
    from analyze.datasets.minari_export import to_minari
    from record.episode import read_episode
    from tests.support.forgery import at_step, forge

    def other_action(step: dict) -> dict:
        robot = step["agents"][0]
        robot["action"] = 0 if robot["action"] != 0 else 3
        return step

    src = recorded_swarm / "swarm-both-ambiguities" / "episodes" / "ate-b" / "trial-000000.mcap"
    forged = forge(src, tmp_path / "forged.mcap", payload=at_step("/step", 5, other_action), resummarize=True)
    with pytest.raises(AnalyzeError, match=r"forged\.mcap: (step \d+|the rewards) do(es)? not replay"):
        to_minari([read_episode(forged)], "groundhog/forged-v0")
    assert not (tmp_path / "minari" / "groundhog").exists()


def test_a_forged_export_note_is_kept_as_short_text_only():
    from record.importers.minari_dataset import _exported_from

    class Storage:
        metadata: ClassVar[dict] = {
            "groundhog_export": {"by": "x\n" * 500, "study": "../../etc", "episode_ids": [{"a": 1}], "robot": 7}
        }

        def get_episode_metadata(self, ids):
            return [{"seed": -1, "options": {"arm": "a\rb", "trial": True}}]

    class Dataset:
        storage = Storage()

    found = _exported_from(Dataset(), 0, 0)
    assert found == {"by": found["by"], "study": "../../etc", "arm": found["arm"]}
    assert "\n" not in found["by"] and len(found["by"]) <= 120 and "\r" not in found["arm"]
    Storage.metadata = {"groundhog_export": "not a table"}
    assert _exported_from(Dataset(), 0, 0) == {}
