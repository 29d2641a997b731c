"""Seeded splits and safe merges of dataset roots."""

from __future__ import annotations

import shutil

import pytest

from analyze.datasets.catalog import ls
from analyze.datasets.curation import merge, split
from analyze.errors import AnalyzeError
from groundhog.cli import main
from record.run import RunOptions, record_study


@pytest.fixture
def root(tmp_path, fsm_vs_mdp):
    record_study(
        fsm_vs_mdp, out=tmp_path / "a", trials=10, arms=["fsm-T0", "mdp-T0"], run=RunOptions(workers=1, progress=False)
    )
    return tmp_path / "a"


def test_split_by_trial_is_seeded_paired_and_recorded(root, tmp_path):
    counts = split(root, ratios=[0.8, 0.2], seed=3)
    assert counts == {"train": 16, "test": 4}
    columns, rows = ls(root, split="split")
    part = {(r[columns.index("arm")], r[columns.index("trial")]): r[-1] for r in rows}
    assert all(part[("fsm-T0", t)] == part[("mdp-T0", t)] for t in range(10))  # the same trial, the same part
    with pytest.raises(AnalyzeError, match="split 'split' exists"):
        split(root, ratios=[0.8, 0.2], seed=3)
    again = split(root, ratios=[0.8, 0.2], seed=3, force=True, out=tmp_path / "parts")
    assert again == counts
    _c, rows2 = ls(root, split="split")
    assert [r[-1] for r in rows2] == [r[-1] for r in rows]  # same seed, same assignment
    linked = sorted(p.relative_to(tmp_path / "parts") for p in (tmp_path / "parts").rglob("*.mcap"))
    assert len(linked) == 20 and str(linked[0]).split("/")[0] in ("train", "test")
    assert len(list(root.rglob("*.mcap"))) == 20  # nothing moved
    with pytest.raises(AnalyzeError, match="sum to 1"):
        split(root, ratios=[0.5, 0.2], seed=1, name="x")


def test_merge_keeps_identical_duplicates_once_and_refuses_conflicts(root, tmp_path, fsm_vs_mdp):
    b = tmp_path / "b"
    record_study(
        fsm_vs_mdp, out=b, trials=12, arms=["fsm-T0"], run=RunOptions(workers=1, progress=False)
    )  # trials 0..9 identical
    r = merge(root, b, out=tmp_path / "c")
    assert (r.linked, r.duplicates) == (22, 10)
    _cols, rows = ls(tmp_path / "c")
    assert len(rows) == 22
    with pytest.raises(AnalyzeError, match="exists and is not empty"):
        merge(root, b, out=tmp_path / "c")
    other = tmp_path / "d"
    shutil.copytree(b, other)
    victim = sorted((other / "single-fsm-vs-mdp" / "episodes" / "fsm-T0").glob("*.mcap"))[0]
    record_study(
        fsm_vs_mdp, out=tmp_path / "e", trials=1, arms=["fsm-T0"], seed=99, run=RunOptions(workers=1, progress=False)
    )
    shutil.copy(next((tmp_path / "e").rglob("trial-000000.mcap")), victim)  # same id, other content
    with pytest.raises(AnalyzeError, match="is in both roots with different content"):
        merge(root, other, out=tmp_path / "f")
    assert not (tmp_path / "f").exists()


def test_cli_split_and_merge(root, tmp_path, capsys):
    assert main(["datasets", "split", str(root), "--seed", "5", "--ratios", "0.5,0.5", "--names", "x,y"]) == 0
    assert "x: 10 episodes, y: 10 episodes" in capsys.readouterr().out
    assert main(["datasets", "ls", str(root), "--split", "split", "--where", "arm = 'mdp-T0'"]) == 0
    assert "10 episode(s)" in capsys.readouterr().out
    assert main(["datasets", "merge", str(root), str(root), "--out", str(tmp_path / "m")]) == 0
    assert "20 episodes linked, 20 identical duplicates" in capsys.readouterr().out
