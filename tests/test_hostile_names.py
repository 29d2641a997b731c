"""No name a dataset, a study file or a command line can carry makes a command write outside ``--out``.

Every command that builds a path from a name (study files, ``--study``, ``--arm``, split and part
names, the stems of imported files) runs with every name of a hostile corpus, from a working
directory deep inside the test's folder so that ``..`` lands somewhere watched. Each run ends with
exit 0 or a one-line error (exit 2), and afterwards no file exists outside ``--out`` that was not
there before.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from groundhog.cli import main
from tests.conftest import STUDIES

HOSTILE = [
    "../x",
    "../../x",
    "../../../x",
    "..",
    ".",
    "...",
    "a/b",
    "a/../../x",
    "a\\..\\x",
    "",
    " ",
    "x\ny",
    "~",
    "~/x",
    "-x",
    "--out=x",
    ".hidden",
    "a..b",
    "x" * 300,
    "nul\x00x",
    "é",
    "a b",
    "$(touch pwned)",
    "*",
    "CON",
    "x:y",
    "%2e%2e%2fx",
    "\u202ex",
    "ABSOLUTE",
]


def _files(root: Path, *allowed: Path) -> set[Path]:
    return {p for p in root.rglob("*") if not any(a in p.parents or p == a for a in allowed)}


@pytest.fixture
def place(tmp_path, monkeypatch):
    """A working directory three levels deep; ``--out`` is ``out`` inside it."""
    cwd = tmp_path / "a" / "b" / "c"
    cwd.mkdir(parents=True)
    monkeypatch.chdir(cwd)
    return tmp_path, cwd, cwd / "out"


def _name(value: str, tmp_path: Path) -> str:
    return str(tmp_path / "absolute-target") if value == "ABSOLUTE" else value


def _run(argv: list[str], tmp_path: Path, out: Path, capsys, *also: Path) -> None:
    """Run ``argv``: exit 0 or a one-line error, and nothing new outside ``out`` (and ``also``)."""
    before = _files(tmp_path, out, *also)
    code = main(argv)
    err = capsys.readouterr().err
    assert code in (0, 2), (argv, code, err)
    if code == 2:
        assert err.count("\n") == 1 and "Traceback" not in err, err
    after = _files(tmp_path, out, *also)
    assert after == before, (argv, sorted(map(str, after - before)))


def _results_npz(path: Path) -> Path:
    ints = np.ones((2, 1), int)
    np.savez(
        path,
        num_food_retrieved=ints,
        num_times_home_visited=ints,
        total_distance_traversed=ints,
        total_reward=np.ones((2, 1)),
        battery_died=np.zeros((2, 1), bool),
    )
    return path


@pytest.mark.parametrize("option", ["--study", "--arm"])
def test_import_npz_names(place, capsys, option):
    tmp_path, _cwd, out = place
    npz = _results_npz(tmp_path / "results.npz")
    for value in HOSTILE:
        _run(
            ["datasets", "import-npz", str(npz), "--out", str(out), f"{option}={_name(value, tmp_path)}"],
            tmp_path,
            out,
            capsys,
        )


def test_import_npz_file_stems(place, capsys):
    """Without ``--arm`` the arm is the file's stem: every stem a file can have."""
    tmp_path, _cwd, out = place
    inputs = tmp_path / "inputs"
    inputs.mkdir()
    for value in HOSTILE:
        if "/" in value or "\x00" in value or not value or len(value) > 200 or value == "ABSOLUTE":
            continue
        npz = _results_npz(inputs / "r.npz").rename(inputs / f"{value}.npz")
        _run(["datasets", "import-npz", str(npz), "--out", str(out)], tmp_path, out, capsys)
        npz.unlink()


@pytest.mark.parametrize("option", ["--study", pytest.param("--arm", marks=pytest.mark.slow)])
def test_import_ros2_names(place, capsys, option):
    from tests.record.test_ros2_bag import _bag

    tmp_path, _cwd, out = place
    (tmp_path / "bag").mkdir()
    bag, _, _ = _bag(tmp_path / "bag", steps=20)
    for value in HOSTILE:
        _run(
            ["datasets", "import-ros2", str(bag), "--out", str(out), f"{option}={_name(value, tmp_path)}"],
            tmp_path,
            out,
            capsys,
        )


def test_study_file_names(place, capsys):
    """A study is named after its file: every file name a study can have."""
    tmp_path, _cwd, out = place
    studies = tmp_path / "studies"
    studies.mkdir()
    text = (STUDIES / "single-fsm-vs-mdp.toml").read_text()
    recorded = 0
    for value in HOSTILE:
        if "/" in value or "\x00" in value or not value or len(value) > 200 or value == "ABSOLUTE":
            continue
        study = studies / f"{value}.toml"
        study.write_text(text)
        _run(
            [
                "record",
                str(study),
                "--out",
                str(out),
                "--trials",
                "1",
                "--arms",
                "fsm-T0",
                "--workers",
                "1",
                "--no-progress",
            ],
            tmp_path,
            out,
            capsys,
        )
        recorded += (out / value / "episodes" / "fsm-T0" / "trial-000000.mcap").exists()
        study.unlink()
    assert recorded == 1  # "CON", the corpus's one safe name, is recorded; every other is refused


def test_split_and_part_names(place, capsys):
    """A split writes only its assignment (``ROOT/.groundhog/``) and its parts (under ``--out``)."""
    tmp_path, cwd, out = place
    root = cwd / "root"
    npz = _results_npz(tmp_path / "results.npz")
    assert main(["datasets", "import-npz", str(npz), "--out", str(root)]) == 0
    capsys.readouterr()
    meta = root / ".groundhog"
    for value in HOSTILE:
        name = _name(value, tmp_path)
        _run(["datasets", "split", str(root), "--seed", "1", "--force", f"--name={name}"], tmp_path, out, capsys, meta)
        _run(
            [
                "datasets",
                "split",
                str(root),
                "--seed",
                "1",
                "--name",
                "p",
                f"--names={name},other",
                "--out",
                str(out),
                "--force",
            ],
            tmp_path,
            out,
            capsys,
            meta,
        )
    assert sorted(os.listdir(cwd)) == ["out", "root"]
    assert set(os.listdir(out)) == {"CON", "other"}, "only the corpus's one safe name became a part"


def test_a_split_or_merge_into_its_own_root_is_refused(tmp_path, capsys):
    root = tmp_path / "root"
    npz = _results_npz(tmp_path / "results.npz")
    assert main(["datasets", "import-npz", str(npz), "--out", str(root)]) == 0
    capsys.readouterr()
    assert main(["datasets", "split", str(root), "--seed", "1", "--out", str(root / "parts")]) == 2
    assert "overlaps the dataset root" in capsys.readouterr().err
    assert main(["datasets", "merge", str(root), str(root), "--out", str(root / "merged")]) == 2
    assert "overlaps the dataset root" in capsys.readouterr().err
    assert main(["datasets", "split", str(root), "--seed", "1", "--names", "a,a"]) == 2
    assert "part names repeat" in capsys.readouterr().err
