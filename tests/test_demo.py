"""``groundhog demo`` records and analyses both single-robot studies."""

from __future__ import annotations

import pytest

from groundhog.demo import DEMO_STUDIES, run_demo


@pytest.mark.slow
def test_demo_writes_both_reports(tmp_path, capsys):
    reports = run_demo(out=tmp_path, trials=3, workers=1, progress=False)
    assert [r.parent.name for r in reports] == list(DEMO_STUDIES)
    for r in reports:
        assert (r / "percent_change.md").exists() and (r / "percent_change.csv").exists()
        assert list((r / "figures").glob("ecdf_*.png"))
        assert (r / "report.html").stat().st_size > 10_000 and (r / "report.tex").exists()
    assert "demo finished" in capsys.readouterr().out
