"""docs/examples/q_learning.py runs as a user would run it and ends in a report."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.conftest import REPO


@pytest.mark.slow  # trains a Q-table for 2000 episodes in each worker (~10 s)
def test_the_q_learning_example_ends_in_its_report(tmp_path):
    done = subprocess.run(
        [sys.executable, str(REPO / "docs" / "examples" / "q_learning.py"), "--trials", "3", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "Q-learning (trained under T0) against FSM (baseline)" in done.stdout
    assert (tmp_path / "q-vs-baselines" / "reports" / "report.html").exists()
