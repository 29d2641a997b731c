"""Analysing a recorded study: tables, CSV, figures, cache rebuilds — from episode files only."""

from __future__ import annotations

import csv
import math
import shutil

import numpy as np
import polars as pl
import pytest

from analyze.errors import NoEpisodesError
from analyze.percent_change import CSV_COLUMNS, percent_change
from analyze.study import analyze_study
from record.episode import read_episode


@pytest.fixture(scope="module")
def analysed(recorded_fsm_vs_mdp, fsm_vs_mdp, tmp_path_factory):
    out = tmp_path_factory.mktemp("analysis")
    shutil.copytree(recorded_fsm_vs_mdp / "single-fsm-vs-mdp", out / "single-fsm-vs-mdp")
    return out, analyze_study(fsm_vs_mdp, out=out, trials=40)


def test_writes_tables_csv_and_figures(analysed):
    out, result = analysed
    reports = out / "single-fsm-vs-mdp" / "reports"
    md = (reports / "percent_change.md").read_text()
    assert "| Statistic | T0^t | T1^t | T2^t |" in md
    assert "Table 4.5.2" in md
    for stem in ("ecdf_fsm", "box_fsm", "ecdf_mdp", "box_mdp", "ecdf_column-T2", "box_column-T0"):
        for ext in ("png", "svg"):
            path = reports / "figures" / f"{stem}.{ext}"
            assert path.exists() and path.stat().st_size > 1000, path
    assert result.missing == {a: 0 for a in result.missing}


def test_csv_is_long_format_and_matches_the_episodes(analysed):
    out, _result = analysed
    with open(out / "single-fsm-vs-mdp" / "reports" / "percent_change.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0].keys()) == CSV_COLUMNS
    assert len(rows) == 2 * 3 * 7  # comparisons (MDP, the extra MCTS arm) × columns × statistics
    assert {r["comparison"] for r in rows} == {"mdp vs fsm", "mcts vs fsm"}
    rows = [r for r in rows if r["comparison"] == "mdp vs fsm"]
    median_t2 = next(r for r in rows if r["column"] == "T2" and r["statistic"] == "median")
    assert median_t2["comparison"] == "mdp vs fsm"
    assert float(median_t2["method"]) == -1943.0
    # recompute the baseline median from the episode files themselves
    files = sorted((out / "single-fsm-vs-mdp/episodes/fsm-T2").glob("*.mcap"))
    base = float(np.median([read_episode(f).summary.agents[0].U for f in files]))
    assert float(median_t2["baseline"]) == base
    assert float(median_t2["percent_change"]) == pytest.approx(percent_change(-1943.0, base))
    std_t2 = next(r for r in rows if r["column"] == "T2" and r["statistic"] == "std")
    assert float(std_t2["percent_change"]) == -100.0 or math.isnan(float(std_t2["percent_change"]))


def test_parquet_tables_are_hive_partitioned_and_complete(analysed):
    out, _ = analysed
    tables = out / "single-fsm-vs-mdp" / "tables"
    episodes = pl.read_parquet(tables / "episodes" / "**" / "*.parquet", hive_partitioning=True)
    assert episodes.height == 9 * 40  # 3 groups (FSM, MDP, the extra MCTS) × 3 columns
    assert set(episodes["arm"].unique()) == {f"{g}-{c}" for g in ("fsm", "mdp", "mcts") for c in ("T0", "T1", "T2")}
    steps = pl.read_parquet(tables / "steps" / "arm=mdp-T2" / "*.parquet")
    assert steps.height == 40 * 100
    per_episode = steps.group_by("episode_id").agg(pl.col("reward").sum())
    assert (per_episode["reward"] == -1943).all()


def test_tables_rebuild_when_an_episode_changes(analysed, fsm_vs_mdp):
    out, _ = analysed
    arm_dir = out / "single-fsm-vs-mdp" / "episodes" / "fsm-T0"
    again = analyze_study(fsm_vs_mdp, out=out, trials=40, figures=False)
    assert not any(e.rebuilt for e in again.arms.values())  # up to date: nothing rebuilt
    victim = sorted(arm_dir.glob("*.mcap"))[0]
    saved = victim.read_bytes()
    victim.unlink()
    (arm_dir / "trial-000039.mcap.partial").write_bytes(b"half")
    changed = analyze_study(fsm_vs_mdp, out=out, trials=40, figures=False)
    assert changed.arms["fsm-T0"].rebuilt and changed.arms["fsm-T0"].episodes == 39
    assert changed.missing["fsm-T0"] == 1
    assert len(changed.arms["fsm-T0"].incomplete) == 1
    assert "missing" in (out / "single-fsm-vs-mdp/reports/percent_change.md").read_text()
    victim.write_bytes(saved)
    (arm_dir / "trial-000039.mcap.partial").unlink()
    restored = analyze_study(fsm_vs_mdp, out=out, trials=40, figures=False)
    assert restored.arms["fsm-T0"].episodes == 40


def test_invalid_episode_is_listed_not_counted(analysed, fsm_vs_mdp):
    out, _ = analysed
    victim = out / "single-fsm-vs-mdp" / "episodes" / "mdp-T1" / "trial-000005.mcap"
    saved = victim.read_bytes()
    victim.write_bytes(saved[:-30])
    try:
        result = analyze_study(fsm_vs_mdp, out=out, trials=40, figures=False)
        assert result.arms["mdp-T1"].episodes == 39
        assert [p.name for p, _ in result.arms["mdp-T1"].invalid] == ["trial-000005.mcap"]
    finally:
        victim.write_bytes(saved)


def test_missing_arm_is_an_error(tmp_path, fsm_vs_mdp):
    with pytest.raises(NoEpisodesError, match=f"no episodes under .*: record the study into {tmp_path} first"):
        analyze_study(fsm_vs_mdp, out=tmp_path)
    assert not list(tmp_path.iterdir()), "nothing is written for a study without episodes"


def test_duckdb_statistics_match_numpy_on_the_same_trials(analysed):
    """The SQL statistics over Parquet equal the in-memory definition (linear quantiles, population std)."""
    from analyze.stats import describe

    out, result = analysed
    for arm, stats in result.statistics.items():
        files = sorted((out / "single-fsm-vs-mdp" / "episodes" / arm).glob("*.mcap"))
        expected = describe(np.array([read_episode(f).summary.agents[0].U for f in files]))
        assert stats.n == len(files)
        for key, value in expected.items():
            assert stats.values[key] == pytest.approx(value, rel=1e-12, abs=1e-9), (arm, key)
