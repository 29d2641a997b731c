"""Borrowed random streams and further Groundhog Day training sets (record/config/streams.py)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import polars as pl
import pytest

from analyze import analyze_study
from record import load_study, resolve_study
from record.episode import read_episode
from record.errors import ConfigError, RecordError
from record.run import RunOptions, record_study
from replay import verify_episode

GOLDEN = json.loads((Path(__file__).resolve().parents[1] / "golden" / "hashes.json").read_text(encoding="utf-8"))


def _golden(study: str, seed: int) -> dict[str, str]:
    return next(e["files"] for e in GOLDEN if e["study"] == study and e["seed"] == seed and not e["foxglove"])


def _files(root: Path, arm: str) -> list[Path]:
    return sorted((root / "episodes" / arm).glob("*.mcap"))


def _steps(path: Path) -> list[bytes]:
    """What a trial did, whatever study and arm recorded it: its /step payloads."""
    return [m.data for m in read_episode(path).raw if m.topic == "/step"]


def test_the_k_columns_share_one_baseline_and_repeat_the_main_studys_k8_column(tmp_path: Path) -> None:
    k = load_study(resolve_study("gd-individual-k"))
    main = load_study(resolve_study("gd-individual"))
    record_study(
        k, out=tmp_path, trials=2, arms=["baseline-k4", "baseline-k12", "individual-k8"], run=RunOptions(progress=False)
    )
    record_study(main, out=tmp_path, trials=2, arms=["baseline-b", "individual-b"], run=RunOptions(progress=False))
    kk, mm = tmp_path / k.name, tmp_path / main.name
    for trial in range(2):
        base = _steps(_files(mm, "baseline-b")[trial])
        assert _steps(_files(kk, "baseline-k4")[trial]) == base == _steps(_files(kk, "baseline-k12")[trial])
        assert _steps(_files(kk, "individual-k8")[trial]) == _steps(_files(mm, "individual-b")[trial])
    # the very training set: the same simulations, trial for trial
    mine = sorted((kk / "training" / "individual-k8.training").glob("*.mcap"))
    theirs = sorted((mm / "training" / "individual-b.training").glob("*.mcap"))
    assert len(mine) == len(theirs) == 8 and [_steps(p) for p in mine] == [_steps(p) for p in theirs]
    # the column of its own is not borrowed: another draw
    record_study(k, out=tmp_path, trials=1, arms=["individual-k4"], run=RunOptions(progress=False))
    assert _steps(_files(kk, "individual-k4")[0]) != _steps(_files(kk, "individual-k8")[0])
    assert verify_episode(_files(kk, "individual-k8")[0]).ok


def test_a_study_without_its_streams_table_records_every_column_on_its_own(tmp_path: Path) -> None:
    text = resolve_study("gd-recursive-k").read_text(encoding="utf-8")
    own = tmp_path / "gd-recursive-k.toml"
    own.write_text(text[: text.index("\n[streams]\n")], encoding="utf-8")
    study = load_study(own)
    assert all(not a.borrows and a.stream_index == a.index for a in study.arms)
    bundled = load_study(resolve_study("gd-recursive-k"))
    out = tmp_path / "out"
    record_study(bundled, out=out, trials=1, arms=["baseline-k4"], run=RunOptions(progress=False))
    with pytest.raises(RecordError, match="another seed or scenario"):  # its spawn keys differ
        record_study(study, out=out, trials=1, arms=["baseline-k4"], run=RunOptions(progress=False))


def test_one_training_set_is_todays_study_and_more_sets_add_arms_that_differ_only_in_what_they_replay(
    tmp_path: Path,
) -> None:
    study = load_study(resolve_study("gd-recursive"), training_sets=3)
    assert [a.name for a in study.arms if a.base == "recursive-a"] == [
        "recursive-a",
        "recursive-a.set1",
        "recursive-a.set2",
    ]
    assert load_study(resolve_study("gd-recursive")).arms == study.arms[:6]  # set 0: the arms as they were
    record_study(study, out=tmp_path, trials=1, arms=["recursive-a"], run=RunOptions(progress=False))
    root = tmp_path / study.name
    golden = _golden("gd-recursive", study.seed)
    own = {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in root.rglob("*.mcap")
        if ".set" not in str(p)
    }
    assert own and all(golden[k] == h for k, h in own.items())  # set 0 byte for byte as before
    infos = {r: read_episode(_files(root, "recursive-a" + ("" if r == 0 else f".set{r}"))[0]).info for r in range(3)}
    assert len({tuple(i.spawn_key) for i in infos.values()}) == 1  # the same evaluation streams
    assert len({tuple(i.replayed) for i in infos.values()}) == 3  # against three training sets
    keys = set()
    for r in range(3):
        folder = root / "training" / ("recursive-a" + ("" if r == 0 else f".set{r}") + ".training")
        first = read_episode(sorted(folder.glob("*.mcap"))[0]).info
        keys.add(first.spawn_key[0])
        assert first.arm.endswith(".training")
    assert keys == {10_003, 20_003, 30_003}
    assert verify_episode(_files(root, "recursive-a.set2")[0]).ok


def test_the_analysis_reports_each_training_set_and_the_spread_over_them(tmp_path: Path) -> None:
    study = load_study(resolve_study("gd-individual"), training_sets=3)
    record_study(study, out=tmp_path, trials=4, arms=["baseline-a", "individual-a"], run=RunOptions(progress=False))
    result = analyze_study(study, out=tmp_path, trials=4, figures=False, report=True)
    reports = result.reports
    per_set = pl.read_csv(reports / "training_sets.csv").filter(
        (pl.col("column") == "a") & (pl.col("statistic") == "median")
    )
    stats = pl.read_csv(reports / "statistics.csv")
    base = stats.filter(pl.col("arm") == "baseline-a")["median"][0]
    sets = [
        stats.filter(pl.col("arm") == a)["median"][0]
        for a in ("individual-a", "individual-a.set1", "individual-a.set2")
    ]
    expected = [(m - base) / abs(base) * 100 for m in sets]
    assert per_set["training_set"].to_list() == [0, 1, 2]
    assert np.allclose(per_set["percent_change"].to_numpy(), expected)
    summary = pl.read_csv(reports / "training_sets_summary.csv").filter(
        (pl.col("column") == "a") & (pl.col("statistic") == "median")
    )
    assert summary["training_sets"][0] == 3
    assert np.isclose(summary["median"][0], np.median(expected))
    assert np.isclose(summary["p05"][0], np.quantile(expected, 0.05))
    assert np.isclose(summary["p95"][0], np.quantile(expected, 0.95))
    # set 0 is the cell of the percent-change table
    table = pl.read_csv(reports / "percent_change.csv").filter(
        (pl.col("column") == "a") & (pl.col("statistic") == "median")
    )
    assert np.isclose(table["percent_change"][0], expected[0])
    assert "## Spread over training sets" in (reports / "percent_change.md").read_text(encoding="utf-8")
    assert "Spread over training sets" in (reports / "report.html").read_text(encoding="utf-8")


@pytest.mark.parametrize(
    ("tail", "message"),
    [
        (
            '[streams]\nnobody-b = "gd-individual/baseline-b"\n',
            r"no arm 'nobody-b' in this study .* `\$.streams.nobody-b`",
        ),
        ('[streams]\nbaseline-b = "gd-individual/nobody"\n', r"'gd-individual/nobody' is not an arm"),
        ('[streams]\nbaseline-b = "gd-map-d/baseline-d"\n', r"their scenarios differ \(map = '25x25-b' here"),
        ('[streams]\nbaseline-b = "no-such-study/baseline-b"\n', r"study 'no-such-study': .*no bundled study"),
        ("training_sets = 0\n", r"`training_sets` must be between 1 and 100, got 0 - at `\$.training_sets`"),
    ],
)
def test_bad_streams_and_training_sets_are_refused_with_the_key(tmp_path: Path, tail: str, message: str) -> None:
    text = resolve_study("gd-individual").read_text(encoding="utf-8")
    if tail.startswith("training_sets"):
        text = text.replace("trials = 1000\n", "trials = 1000\n" + tail, 1)
    else:
        text += "\n" + tail
    path = tmp_path / "mine.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError, match=message):
        load_study(path)


def test_studies_that_borrow_from_each_other_in_a_circle_are_refused(tmp_path: Path) -> None:
    text = resolve_study("gd-individual").read_text(encoding="utf-8")
    (tmp_path / "one.toml").write_text(text + '\n[streams]\nbaseline-b = "two/baseline-b"\n', encoding="utf-8")
    (tmp_path / "two.toml").write_text(text + '\n[streams]\nbaseline-b = "one/baseline-b"\n', encoding="utf-8")
    with pytest.raises(ConfigError, match="in a circle"):
        load_study(tmp_path / "one.toml")
