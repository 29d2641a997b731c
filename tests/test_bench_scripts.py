"""The benchmarks' measuring scripts run on today's code and on the reference code they compare with.

The figures themselves are measured, not asserted (BENCHMARKS.md); what is tested is that the
scripts still run on both trees, which the public API's changes can break unnoticed.
"""

from __future__ import annotations

import shutil

import pytest

from groundhog.bench import compiled_swarm


@pytest.mark.slow
def test_the_swarm_measurement_runs_on_this_code_and_on_the_reference_commit():
    mine = compiled_swarm._measure("swarm-both-ambiguities", "ate-b", 1, 1)
    assert len(mine["runs"]) == 1 and mine["runs"][0] > 0 and mine["rss"] > 0
    tree = compiled_swarm.reference_tree(None)
    if tree is None:
        pytest.skip(f"no git history with the reference commit {compiled_swarm.REFERENCE_COMMIT} in this checkout")
    try:
        theirs = compiled_swarm._measure("swarm-both-ambiguities", "ate-b", 1, 1, source=tree)
    finally:
        shutil.rmtree(tree, ignore_errors=True)
    assert len(theirs["runs"]) == 1 and theirs["runs"][0] > 0


@pytest.mark.slow
def test_the_traffic_equivalence_records_both_codes_and_verifies_the_old_episodes(capsys):
    from groundhog.bench.traffic_equivalence import REFERENCE_COMMIT, bench_traffic_equivalence

    tree = compiled_swarm.reference_tree(None, REFERENCE_COMMIT)
    if tree is None:
        pytest.skip(f"no git history with the reference commit {REFERENCE_COMMIT} in this checkout")
    try:
        bench_traffic_equivalence(2, 2, tree)
    finally:
        shutil.rmtree(tree, ignore_errors=True)
    out = capsys.readouterr().out
    assert "40 of 40 reproduced" in out and "40 arms: 0 with a corrected p < 0.05" in out


@pytest.mark.slow
def test_the_conversion_measurement_runs_on_this_code_and_on_the_reference_commit():
    from groundhog.bench import conversion

    layout = conversion._record("swarm-both-ambiguities", "ate-b", 2)
    tree = compiled_swarm.reference_tree(None, conversion.REFERENCE_COMMIT)
    try:
        mine = conversion._measure(layout.root, "ate-b", 1, "trusted", None)
        assert mine["mode"] == "trusted" and mine["rows"] == 2 * 300 * 8 and mine["times"][0] > 0
        if tree is None:
            pytest.skip(f"no git history with the reference commit {conversion.REFERENCE_COMMIT} in this checkout")
        theirs = conversion._measure(layout.root, "ate-b", 1, "trusted", tree)
        assert theirs["mode"] == "checked" and theirs["rows"] == mine["rows"]  # it reads today's episodes
    finally:
        shutil.rmtree(layout.root.parent, ignore_errors=True)
        if tree is not None:
            shutil.rmtree(tree, ignore_errors=True)


def test_the_pomdp_file_bench_sets_perseus_beside_sarsops_quoted_figures(tmp_path, capsys):
    from groundhog.bench.pomdp_files import SARSOP, bench_pomdp_files
    from record.importers import write_pomdp
    from tests.support.models import tiger

    write_pomdp(tiger(), tmp_path / "Tiger.pomdp")
    (row,) = bench_pomdp_files(tmp_path, runs=50, exact_limit=20)
    out = capsys.readouterr().out
    assert row["sarsop_seconds"] == SARSOP["tiger"].seconds and row["sarsop_lower"] is None
    ratio = float(row["seconds"]) / SARSOP["tiger"].seconds
    assert f"SARSOP (quoted, issue 27): 0.01 s; Perseus took ×{ratio:.1f} its time" in out
    assert ("within 10×: yes" in out) == (ratio <= 10)


def test_the_pomdp_file_bench_grows_the_belief_set_and_says_when_it_came_within_1_percent(
    tmp_path, capsys, monkeypatch
):
    import groundhog.bench.pomdp_files as bench
    from record.importers import write_pomdp
    from tests.support.models import tiger

    write_pomdp(tiger(), tmp_path / "Tiger.pomdp")
    # a quoted lower bound below Tiger's optimum 19.37: met within 1 % (≥ 18.81) before "SARSOP's" 30 s
    monkeypatch.setitem(bench.SARSOP, "tiger", bench.Sarsop(30.0, 19.0))
    (row,) = bench.bench_pomdp_files(tmp_path, beliefs=20, runs=50, exact_limit=20, grow=True)
    out = capsys.readouterr().out
    assert "a growing set (doubled whenever one converges) from the blind policies" in out
    assert float(row["value"]) <= 19.3713684 + 1e-6 and float(row["seconds"]) <= 30.0 + 5
    when = row["within_1pc_seconds"]
    assert when is not None and 0 < float(when) <= float(row["seconds"])
    assert f"V(b0) within 1 % of SARSOP's 19 (≥ 18.8100): after {float(when):.1f} s — no later than" in out
    monkeypatch.setitem(bench.SARSOP, "tiger", bench.Sarsop(30.0, 25.0))  # above the optimum: never reached
    (row,) = bench.bench_pomdp_files(tmp_path, beliefs=20, runs=50, exact_limit=20, grow=True)
    assert row["within_1pc_seconds"] is None and "NOT reached in" in capsys.readouterr().out


def test_the_environment_bench_records_where_it_is_told_and_names_that_file_system(tmp_path, capsys):
    from pathlib import Path

    from groundhog.bench.envs import bench_envs, file_system
    from groundhog.cli import main

    bench_envs(300, 1, tmp_path)
    out = capsys.readouterr().out
    assert f"recorded episodes in {tmp_path} ({file_system(tmp_path)})" in out
    assert "groundhog/Forage-v0, recorded" in out and "recording costs" in out
    assert list(tmp_path.iterdir()) == []  # its own folder removed afterwards
    assert file_system(tmp_path) != "unknown" and file_system(Path("/proc/self")) == "proc"
    assert main(["bench", "envs", "--episodes-dir", str(tmp_path / "missing")]) == 2
    assert "--episodes-dir" in capsys.readouterr().err
