"""``groundhog reproduce``: studies recorded and analysed in order, an index, nothing redone."""

from __future__ import annotations

import pytest

from groundhog.cli import main
from groundhog.reproduce import reproduce
from record.errors import ConfigError


@pytest.mark.slow  # two studies recorded, analysed and reported
def test_reproduce_runs_the_chosen_studies_and_indexes_them(tmp_path, capsys):
    done = reproduce(tmp_path, trials=2, only=["Table 4.7.2", "single-fsm-vs-mdp"], progress=False, figures=False)
    assert [d.reproduces for d in done] == ["Table 4.5.2", "Table 4.7.2"]  # in the order of the tables
    assert all(d.recorded > 0 and (d.reports / "percent_change.md").exists() for d in done)
    assert all((d.reports / "report.html").exists() for d in done)  # each study's report, linked below
    index = (tmp_path / "index.md").read_text()
    assert "[report](single-fsm-vs-mdp/reports/report.html)" in index
    assert "href='single-mmmdp-voting/reports/report.html'" in (tmp_path / "index.html").read_text()
    assert "| Table 4.5.2 | single-fsm-vs-mdp" in index and "| Table 4.7.2 | single-mmmdp-voting" in index
    assert (tmp_path / "index.html").read_text().count("<tr>") == 3
    assert "## Differences from the original experiments" in index
    assert "* MCTS arms added: the dissertation describes the method but did not run it." in index
    assert "HP and WHP arms added" in (tmp_path / "index.html").read_text()
    assert (
        main(
            [
                "reproduce",
                "--out",
                str(tmp_path),
                "--trials",
                "2",
                "--only",
                "Table 4.5.2",
                "--no-progress",
                "--no-figures",
                "--no-report",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "0 recorded" in out and "18 present" in out  # nothing redone


def test_unknown_tables_are_refused(tmp_path):
    with pytest.raises(ConfigError, match=r"no bundled study reproduces or is named Table 9\.9\.9"):
        reproduce(tmp_path, only=["Table 9.9.9"])


def _reports(root) -> dict[str, bytes]:
    """Every report file's bytes, the measured seconds left out of the summary."""
    out = {}
    for path in sorted(root.glob("*/reports/**/*")):
        if path.is_file():
            data = path.read_bytes()
            if path.name == "summary.json":
                data = b"\n".join(line for line in data.splitlines() if b'"seconds"' not in line)
            out[path.relative_to(root).as_posix()] = data
    return out


@pytest.mark.slow  # two studies recorded and analysed twice, in fresh processes
def test_overlapped_analyses_write_the_same_reports_as_serial_ones(tmp_path):
    """In a fresh process the studies overlap (each analysed in the lane while the next records);
    the reports are byte for byte those of the serial run."""
    import subprocess
    import sys

    runs = {}
    for mode in ("overlap", "serial"):
        out = tmp_path / mode
        command = [sys.executable, "-m", "groundhog", "reproduce", "--out", str(out), "--trials", "3"]
        command += ["--only", "swarm-map-d", "diverse-swarm-map-d", "--no-progress"]
        done = subprocess.run(command + (["--no-overlap"] if mode == "serial" else []), capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        runs[mode] = _reports(out)
        index = (out / "index.md").read_text()
        assert ("while the next one recorded" in index) == (mode == "overlap")
    assert len(runs["overlap"]) > 20 and runs["overlap"] == runs["serial"]
