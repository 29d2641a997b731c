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
