"""Datasets travel (issue 24, first part): a Minari export of single-robot and traffic episodes
loads with minari.load_dataset, passes Minari's integrity checks and replays exactly."""

from __future__ import annotations

import numpy as np
import pytest

from analyze import open_dataset
from analyze.errors import AnalyzeError
from groundhog.cli import main
from record import load_study
from record.run import RunOptions, record_study
from tests.support.studies import small_study

minari = pytest.importorskip("minari")


@pytest.fixture(autouse=True)
def _store(tmp_path, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))


def _metadata(dataset, episode_id: int) -> dict:
    return next(iter(dataset.storage.get_episode_metadata([episode_id])))


def _check_and_replay(dataset) -> int:
    """Minari's own integrity checks, then every episode replayed from its seed and options."""
    env = dataset.recover_environment()
    steps = 0
    for ep in dataset.iterate_episodes():
        n = len(ep.actions)
        observations = ep.observations
        first = observations if not isinstance(observations, dict) else next(iter(observations.values()))
        assert len(first) == n + 1 and len(ep.rewards) == n  # N + 1 observations for N actions
        for t in range(n + 1):
            obs = {k: v[t] for k, v in observations.items()} if isinstance(observations, dict) else observations[t]
            assert dataset.observation_space.contains(obs)
        meta = _metadata(dataset, ep.id)
        obs, _info = env.reset(seed=meta["seed"], options=meta["options"])
        for t, action in enumerate(ep.actions):
            expected = {k: v[t] for k, v in observations.items()} if isinstance(observations, dict) else observations[t]
            if isinstance(obs, dict):
                assert all(np.array_equal(obs[k], expected[k]) for k in obs), (ep.id, t)
            else:
                assert np.array_equal(obs, expected), (ep.id, t)
            obs, reward, _terminated, _truncated, _info = env.step(int(action))
            assert reward == ep.rewards[t], (ep.id, t)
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


def test_what_cannot_be_exported_is_one_clear_error(recorded_fsm_vs_mdp, tmp_path, capsys):
    ds = open_dataset(recorded_fsm_vs_mdp)
    with pytest.raises(AnalyzeError, match="NAMESPACE/NAME-vN"):
        ds.to_minari("../escape", "trial < 1")
    with pytest.raises(AnalyzeError, match="no valid episode"):
        ds.to_minari("groundhog/none-v0", "trial < 0")
    assert main(["datasets", "export-minari", str(recorded_fsm_vs_mdp), "--dataset-id", "gh/cli-v0",
                 "--where", "arm = 'fsm-T0' AND trial < 2", "--author-email", "x@y.z"]) == 0  # fmt: skip
    assert "gh/cli-v0: 2 episodes, 200 steps" in capsys.readouterr().out
