"""The legacy ``.npz`` importer: results and Groundhog Day recordings, read without pickle."""

from __future__ import annotations

import numpy as np
import pytest

from analyze.stats import trial_values
from record.episode import check_episode
from record.errors import ImportSourceError
from record.importers import RECORDING_KEYS, LegacyImportOptions, import_npz
from record.run import load_virtual_swarm
from replay.errors import ReplayError
from replay.verify import verify_episode
from tests.support.legacy import npz_recording, npz_results


def test_results_become_summary_only_episodes(tmp_path):
    arrays = npz_results(tmp_path / "foraging24.npz")
    report = import_npz(tmp_path / "foraging24.npz", tmp_path / "out", LegacyImportOptions(steps=300))
    assert len(report.episodes) == 5 and report.episodes[0].parent.name == "foraging24"
    for k, path in enumerate(report.episodes):
        ep = check_episode(path)
        assert ep.info.content == "summary-only" and ep.steps() == []
        assert ep.info.source.startswith("legacy-npz:foraging24.npz sha256:")
        for r, a in enumerate(ep.summary.agents):
            assert pytest.approx(arrays["total_reward"][k, r]) == a.U
            assert a.food_delivered == arrays["num_food_retrieved"][k, r]
            assert a.distance == arrays["total_distance_traversed"][k, r]
            assert a.battery_died == arrays["battery_died"][k, r]
            assert a.failed_grabs is None and a.final_x is None


def test_recordings_become_replayable_states_only_episodes(tmp_path):
    arrays, grid = npz_recording(tmp_path / "gd_indiv.npz")
    report = import_npz(tmp_path / "gd_indiv.npz", tmp_path / "out", LegacyImportOptions(map="25x25-a"))
    assert len(report.episodes) == 2
    assert report.counts["trials never written (skipped)"] == 1
    for k, path in enumerate(report.episodes):
        ep = check_episode(path)
        assert ep.info.content == "states-only"
        steps = ep.steps()
        assert [s.agents[0].x for s in steps] == arrays["x"][k, 0].tolist()
        assert [s.agents[0].memory.last_approach_dir for s in steps] == arrays["last_approach_dir"][k, 0].tolist()
        assert all(s.agents[0].action == -1 for s in steps)
        assert ep.summary.agents[0].U is None and ep.summary.U_total is None
    with pytest.raises(ReplayError, match=r"an imported episode .* cannot be re-simulated"):
        verify_episode(report.episodes[0])
    swarm = load_virtual_swarm(report.episodes, first_id=1, steps=30, map_text=grid.to_text())
    served = swarm.frame(7)[1]
    assert [(a.x, a.y, a.battery) for a in served] == [
        (int(arrays["x"][k, 0, 7]), int(arrays["y"][k, 0, 7]), int(arrays["battery"][k, 0, 7])) for k in range(2)
    ]


def test_unrecorded_rewards_stay_out_of_the_statistics():
    import polars as pl

    df = pl.DataFrame({"arm": ["a", "a", "b"], "trial": [0, 1, 0], "U": [1.0, None, 3.0], "n_agents": [1, 1, 1]})
    assert trial_values(df)["U"].to_list() == [1.0, 3.0]


def test_pickled_objects_are_refused(tmp_path):
    np.savez(tmp_path / "evil.npz", x=np.array([{"a": 1}], dtype=object))
    with pytest.raises(ImportSourceError, match="read without pickle"):
        import_npz(tmp_path / "evil.npz", tmp_path / "out")


def test_bad_files_name_the_array(tmp_path):
    np.savez(tmp_path / "other.npz", foo=np.zeros(3))
    with pytest.raises(ImportSourceError, match="holds arrays \\['foo'\\]; a results file holds"):
        import_npz(tmp_path / "other.npz", tmp_path / "out")
    arrays = npz_results(tmp_path / "r.npz")
    arrays["total_reward"] = arrays["total_reward"][:, :1]
    np.savez(tmp_path / "r.npz", **arrays)
    with pytest.raises(ImportSourceError, match="num_food_retrieved: has shape \\(5, 2\\), expected \\(5, 1\\)"):
        import_npz(tmp_path / "r.npz", tmp_path / "out")
    npz_recording(tmp_path / "g.npz")
    with pytest.raises(ImportSourceError, match="needs the map it was recorded on"):
        import_npz(tmp_path / "g.npz", tmp_path / "out")
    with pytest.raises(ImportSourceError, match=r"x: trial 0 robot 0 step .* is off the 5x5 map"):
        import_npz(tmp_path / "g.npz", tmp_path / "out", LegacyImportOptions(map="5x5-t0"))
    (tmp_path / "junk.npz").write_bytes(b"junk")
    with pytest.raises(ImportSourceError, match=r"not a readable \.npz"):
        import_npz(tmp_path / "junk.npz", tmp_path / "out")
    assert set(RECORDING_KEYS) >= {"x", "last_trial_written"}


def test_existing_episodes_are_never_overwritten(tmp_path):
    npz_results(tmp_path / "r.npz")
    import_npz(tmp_path / "r.npz", tmp_path / "out")
    with pytest.raises(ImportSourceError, match="exists"):
        import_npz(tmp_path / "r.npz", tmp_path / "out")
    again = import_npz(tmp_path / "r.npz", tmp_path / "out", LegacyImportOptions(first_trial=5))
    assert again.episodes[0].name == "trial-000005.mcap"
