"""A received dataset cannot make Groundhog write outside the folder the user named, nor stall or
exhaust a command with something that is not an episode file (issue 26, holes 1 and 5)."""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

import pytest

from groundhog.cli import main
from record.episode import StudyLayout, verdict
from tests.support.measure import measured

STUDY = "single-fsm-vs-mdp"


def _digest(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` and its sha256 (what must not change)."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and not p.is_symlink()
    }


@pytest.fixture
def dataset(tmp_path, recorded_fsm_vs_mdp) -> tuple[Path, Path]:
    """(OUT holding a copy of the recorded study, a folder outside it with a file in it)."""
    out = tmp_path / "out"
    shutil.copytree(recorded_fsm_vs_mdp / STUDY / "episodes", out / STUDY / "episodes")
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "precious.txt").write_text("must stay exactly as it is\n")
    return out, outside


def _refused(capsys, argv: list[str], phrase: str) -> None:
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err, (code, err)
    assert phrase in err, err


def _record(out: Path) -> list[str]:
    return ["record", STUDY, "--arms", "fsm-T0", "--trials", "41", "--workers", "1", "--no-progress", "--out", str(out)]


def _analyze(out: Path) -> list[str]:
    return ["analyze", STUDY, "--out", str(out), "--no-figures", "--trials", "40"]


@pytest.mark.parametrize(
    ("where", "argv", "phrase"),
    [
        (".lock", _record, "is a symbolic link where Groundhog keeps its lock"),
        (".verified", _record, "is a symbolic link where Groundhog writes"),
        ("tables", _analyze, "is a symbolic link where Groundhog writes"),
        ("reports", _analyze, "is a symbolic link where Groundhog writes"),
    ],
)
def test_a_linked_folder_or_lock_of_a_study_is_refused_and_nothing_outside_changes(
    dataset, capsys, where, argv, phrase
):
    out, outside = dataset
    target = outside / "precious.txt" if where == ".lock" else outside
    (out / STUDY / where).symlink_to(target)
    before = _digest(outside)
    _refused(capsys, argv(out), phrase)
    assert _digest(outside) == before
    assert sorted(p.name for p in outside.iterdir()) == ["precious.txt"]


@pytest.mark.parametrize("inner", ["_manifests", "a report file"])
def test_a_link_inside_a_folder_of_derived_files_is_refused(dataset, capsys, inner):
    out, outside = dataset
    assert main(_analyze(out)) == 0  # tables and reports made by this user
    capsys.readouterr()
    layout = StudyLayout.of(out, STUDY)
    if inner == "_manifests":
        shutil.rmtree(layout.tables / "_manifests")
        (layout.tables / "_manifests").symlink_to(outside)
    else:
        (layout.reports / "percent_change.md").unlink()
        (layout.reports / "percent_change.md").symlink_to(outside / "precious.txt")
    before = _digest(outside)
    _refused(capsys, _analyze(out), "is a symbolic link")
    assert _digest(outside) == before


def test_a_linked_catalog_folder_is_refused(dataset, capsys):
    out, outside = dataset
    (out / ".groundhog").symlink_to(outside)
    before = _digest(outside)
    _refused(capsys, ["datasets", "ls", str(out)], "is a symbolic link where Groundhog writes")
    assert _digest(outside) == before and sorted(p.name for p in outside.iterdir()) == ["precious.txt"]


def test_a_linked_partial_file_is_never_written_through(dataset, capsys):
    out, outside = dataset
    arm = StudyLayout.of(out, STUDY).arm_dir("fsm-T0")
    (arm / "trial-000040.mcap.partial").symlink_to(outside / "precious.txt")
    before = _digest(outside)
    _refused(capsys, _record(out), "is a symbolic link inside a folder of derived files")
    assert _digest(outside) == before


@pytest.mark.slow
def test_a_linked_arm_folder_is_no_part_of_the_dataset_for_analyze_ls_and_validate(dataset, capsys):
    """validate, ls and analyze agree: an arm folder that is a link is not followed by any of them."""
    out, outside = dataset
    layout = StudyLayout.of(out, STUDY)
    shutil.move(layout.arm_dir("mdp-T0"), outside / "mdp-T0")
    layout.arm_dir("mdp-T0").symlink_to(outside / "mdp-T0")
    before = _digest(outside)
    assert main(["datasets", "validate", str(out), "--quiet"]) == 0
    assert "mdp-T0" not in capsys.readouterr().out
    assert main(["datasets", "ls", str(out), "--json", "--where", "arm = 'mdp-T0'"]) == 0
    assert capsys.readouterr().out == ""
    main(_analyze(out))
    err = capsys.readouterr().err
    assert "mdp-T0" in err  # named as missing, never read
    summary = (layout.reports / "summary.json").read_text()
    assert '"mdp-T0": {\n      "episodes": 0' in summary
    assert _digest(outside) == before


@pytest.mark.slow
def test_an_episode_named_link_is_invalid_everywhere(dataset, capsys):
    out, outside = dataset
    arm = StudyLayout.of(out, STUDY).arm_dir("fsm-T0")
    shutil.copy(arm / "trial-000000.mcap", outside / "trial.mcap")
    (arm / "trial-000040.mcap").symlink_to(outside / "trial.mcap")
    v = verdict(arm / "trial-000040.mcap")
    assert v.status == "invalid" and "a symbolic link" in (v.reason or "")
    assert main(["datasets", "ls", str(out), "--json", "--where", "trial = 40 OR status <> 'ok'"]) == 0
    rows = capsys.readouterr().out.splitlines()
    assert len(rows) == 1 and '"status": "invalid"' in rows[0] and "symbolic link" in rows[0]


@pytest.mark.parametrize("kind", ["fifo", "dev-zero", "sparse"])
@pytest.mark.parametrize("verb", ["validate", "ls", pytest.param("analyze", marks=pytest.mark.slow)])
def test_what_is_no_episode_file_is_refused_in_one_line_fast(tmp_path, recorded_fsm_vs_mdp, kind, verb):
    out = tmp_path / "out"
    arm = out / STUDY / "episodes" / "fsm-T0"
    arm.mkdir(parents=True)
    shutil.copy(recorded_fsm_vs_mdp / STUDY / "episodes" / "fsm-T0" / "trial-000000.mcap", arm)
    bad = arm / "trial-000001.mcap"
    if kind == "fifo":
        os.mkfifo(bad)
    elif kind == "dev-zero":
        bad.symlink_to("/dev/zero")
    else:
        with open(bad, "wb") as f:
            f.truncate(30 << 30)  # 30 GB, sparse
    args = {
        "validate": ["datasets", "validate", str(bad if kind == "dev-zero" else out)],
        "ls": ["datasets", "ls", str(out), "--where", "status <> 'ok'"],
        "analyze": ["analyze", STUDY, "--out", str(out), "--no-figures", "--trials", "2"],
    }[verb]
    _code, text, cpu_seconds, peak_mb = measured(args)
    assert "Traceback" not in text and cpu_seconds < 5 and peak_mb < 500, (cpu_seconds, peak_mb, text)
    if verb == "analyze":  # left out, counted, and named by `datasets validate`
        assert "1 invalid episode file(s) left out" in text, text
    elif verb == "ls":
        assert "invalid" in text and "trial-000001.mcap" in text, text
    else:
        assert {"fifo": "is a FIFO", "dev-zero": "a symbolic link", "sparse": "is 30.0 GB"}[kind] in text, text


def test_temporary_files_a_killed_analyze_left_are_cleaned_up(dataset):
    """Issue 26, hole 8: a ``.tmp`` file older than a run can take is removed the next time its
    folder is prepared; a fresh one (a run at work beside this one) is left alone."""
    import time

    from record.episode.confine import STALE_SECONDS

    out, _outside = dataset
    assert main(_analyze(out)) == 0
    tables = out / STUDY / "tables" / "episodes"
    old, fresh = tables / ".part-0.parquet.x1y2.tmp", tables / ".part-0.parquet.z3w4.tmp"
    for path in (old, fresh):
        path.write_bytes(b"half a parquet file")
    then = time.time() - STALE_SECONDS - 60
    os.utime(old, (then, then))
    assert main(_analyze(out)) == 0
    assert not old.exists() and fresh.exists()
