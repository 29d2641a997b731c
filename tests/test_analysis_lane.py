"""The analysis lane of ``groundhog reproduce``: studies analysed in order in a background process,
results and failures reported back, a run that stops early not left with a stray analysis."""

from __future__ import annotations

import os
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

from groundhog import reproduce as reproduce_module
from groundhog.analysis_lane import AnalysisLane
from record.config import load_study, resolve_study
from record.errors import ConfigError


def _missing_by_name(study, *, out, trials, workers, figures, report):
    (Path(out) / f"{study.name}.analysed").write_text(f"{trials} {workers} {figures} {report}")
    return SimpleNamespace(missing={study.arms[0].name: trials - 1})


def _slow(study, *, out, **_options):
    (Path(out) / f"{study.name}.started").touch()
    time.sleep(60)


def test_studies_are_analysed_in_order_and_reported(tmp_path):
    lane = AnalysisLane(_missing_by_name, tmp_path, workers=1, figures=False, report=True)
    studies = [load_study(resolve_study(name)) for name in ("swarm-map-d", "diverse-swarm-map-d")]
    try:
        for k, study in enumerate(studies):
            lane.submit(study, 3 + k)
        results = []
        while lane.pending:
            results += lane.wait()
    finally:
        lane.close()
    assert [r.name for r in results] == ["swarm-map-d", "diverse-swarm-map-d"]
    assert [r.missing for r in results] == [{studies[0].arms[0].name: 2}, {studies[1].arms[0].name: 3}]
    assert all(r.error is None and r.seconds > 0 for r in results)
    assert (tmp_path / "swarm-map-d.analysed").read_text() == "3 1 False True"  # the options reach the child


def test_closing_interrupts_the_analysis_in_progress_and_drops_the_rest(tmp_path):
    lane = AnalysisLane(_slow, tmp_path)
    lane.submit(load_study(resolve_study("swarm-map-d")), 2)
    lane.submit(load_study(resolve_study("diverse-swarm-map-d")), 2)
    deadline = time.monotonic() + 30
    while lane._child is None and time.monotonic() < deadline:  # the first child has started
        lane.ready()
        time.sleep(0.05)
    child = lane._child
    t0 = time.monotonic()
    lane.close()
    assert time.monotonic() - t0 < 30  # interrupted, not waited out
    assert child is not None and _state(child) == "Z"  # exited (its new parent may reap it later)
    time.sleep(0.5)
    assert (tmp_path / "swarm-map-d.started").exists() and not (tmp_path / "diverse-swarm-map-d.started").exists()


@pytest.mark.slow  # a study recorded
def test_a_failed_background_analysis_raises_its_own_error(tmp_path, monkeypatch):
    pids = tmp_path / "pids"

    def refuse(study, **_options):
        with pids.open("a") as f:
            f.write(f"{os.getpid()}\n")
        raise ConfigError(study.path, "a refusal made for this test")

    monkeypatch.setattr(reproduce_module, "_analyze_study", refuse)
    with pytest.raises(ConfigError, match="a refusal made for this test"):
        reproduce_module.reproduce(
            tmp_path, trials=1, only=["swarm-map-d"], progress=False, figures=False, overlap=True
        )
    tried = pids.read_text().split()
    assert len(tried) == 2 and tried[0] != str(os.getpid()) and tried[1] == str(os.getpid())  # there, then here


def test_a_killed_caller_leaves_no_analysis_running(tmp_path):
    """The caller killed outright (no ``close``): the lane notices, stops its child and exits."""
    import signal
    import subprocess
    import sys

    script = """
import sys, time
from groundhog.analysis_lane import AnalysisLane
from record.config import load_study, resolve_study

def slow(study, **options):
    time.sleep(120)

lane = AnalysisLane(slow, sys.argv[1])
lane.submit(load_study(resolve_study("swarm-map-d")), 2)
while lane._child is None:
    lane.ready()
    time.sleep(0.05)
print(lane._process.pid, lane._child, flush=True)
time.sleep(120)
"""
    caller = subprocess.Popen([sys.executable, "-c", script, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    try:
        pids = [int(p) for p in caller.stdout.readline().split()]
    finally:
        caller.send_signal(signal.SIGKILL)
        caller.wait()
    assert len(pids) == 2
    deadline = time.monotonic() + 20
    while any(Path(f"/proc/{p}").exists() and "Z" not in _state(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(Path(f"/proc/{p}").exists() and "Z" not in _state(p) for p in pids)


def _state(pid: int) -> str:
    """The process's state letter; "Z" for one that has exited (reaped or not)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0]
    except OSError:
        return "Z"
