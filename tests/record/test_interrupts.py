"""Kills, dead workers and concurrent runs: no finished work is thrown away, every end is a message.

Each test runs ``groundhog record`` as a subprocess in its own process group, so that a kill takes
the parent and its workers together, as a scheduler or the out-of-memory killer would.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from record.episode import check_episode
from tests.conftest import REPO

#: These tests kill process groups and time Ctrl-C: one xdist process runs them, one after another.
# Process kills, signals and timing: one process for all of them, in the slow part of the run.
pytestmark = [pytest.mark.xdist_group("processes"), pytest.mark.slow]

ENV = {**os.environ, "PYTHONPATH": str(REPO)}
STUDY = "swarm-map-d"  # two arms of 8-robot trials: fast, and compiled like every swarm study
SINGLE = ("single-fsm-vs-mdp", "--arms", "fsm-T0")  # about 200 short trials a second on 2 cores


def _command(out: Path, trials: int, *extra: str, study: tuple[str, ...] = (STUDY,)) -> list[str]:
    return [
        sys.executable,
        "-m",
        "groundhog",
        "record",
        *study,
        "--out",
        str(out),
        "--trials",
        str(trials),
        "--workers",
        "2",
        "--no-progress",
        *extra,
    ]


def _finished(out: Path, study: str = STUDY) -> list[Path]:
    return sorted((out / study / "episodes").glob("*/*.mcap"))


def _count_finished(out: Path, study: str = STUDY) -> int:
    """How many episodes have their final name — cheap enough to poll beside a run (a sorted glob of
    thousands of paths every few milliseconds took half a core from the run under test)."""
    root = out / study / "episodes"
    if not root.is_dir():
        return 0
    return sum(1 for arm in os.scandir(root) if arm.is_dir() for e in os.scandir(arm.path) if e.name.endswith(".mcap"))


def _start(cmd: list[str]) -> subprocess.Popen:
    return subprocess.Popen(
        cmd, env=ENV, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def _wait_for(predicate, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.02)


def _children(pid: int) -> list[int]:
    with open(f"/proc/{pid}/task/{pid}/children") as f:
        return [int(p) for p in f.read().split()]


def _same_tree(a: Path, b: Path, study: str = STUDY) -> None:
    files = _finished(a, study)
    assert [f.relative_to(a) for f in files] == [f.relative_to(b) for f in _finished(b, study)]
    for f in files:
        assert f.read_bytes() == (b / f.relative_to(a)).read_bytes(), f
    assert not list((a / study).rglob("*.partial"))


def test_random_kills_of_the_process_group_lose_nothing_and_end_byte_identical(tmp_path):
    # A round gains 50–250 trials on this machine, more on a faster one (1,500 trials once ended
    # after 8 kills): 12 kills, then the last run finishes the rest.
    trials, study = 6000, SINGLE[0]
    most = 12  # then the last run is left to finish (a slow machine would otherwise kill 30 times)
    reference = tmp_path / "reference"
    subprocess.run(_command(reference, trials, study=SINGLE), env=ENV, check=True, capture_output=True, timeout=600)
    out = tmp_path / "killed"
    rng = random.Random(12)
    kills = 0
    before: list[Path] = []
    while True:
        proc = _start(_command(out, trials, study=SINGLE))
        # Kill at a random moment 0.5–2 s after the start, but only once this run has committed
        # something of its own (its first batch comes about a second in): nothing committed may be
        # lost, and every run must move the tree forward.
        deadline = time.monotonic() + rng.uniform(0.5, 2.0)
        while proc.poll() is None and (
            time.monotonic() < deadline or _count_finished(out, study) <= len(before) or kills >= most
        ):
            time.sleep(0.05)
        if proc.poll() is not None:
            _stdout, stderr = proc.communicate()
            assert proc.returncode == 0, stderr
            break
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        kills += 1
        after = _finished(out, study)
        assert set(before) <= set(after), "a committed episode disappeared"
        assert len(after) > len(before), f"kill {kills}: no progress"
        for f in after[-3:]:
            check_episode(f)  # what has a final name is complete
        before = after
    assert kills >= 10, f"only {kills} kills before the run finished: make it longer"
    _same_tree(out, reference, study)


def test_a_killed_worker_ends_the_run_with_a_message_and_a_rerun_completes(tmp_path):
    out = tmp_path / "out"
    proc = _start(_command(out, 200))
    _wait_for(lambda: len(_finished(out)) >= 20)
    workers = _children(proc.pid)
    assert workers, "no worker processes"
    os.kill(workers[0], signal.SIGKILL)
    _stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 2, stderr
    assert "Traceback" not in stderr and stderr.count("\n") == 1, stderr
    assert "a worker process died" in stderr and "run the same command again to resume" in stderr
    kept = _finished(out)
    done = subprocess.run(_command(out, 200), env=ENV, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    reference = tmp_path / "reference"
    subprocess.run(_command(reference, 200), env=ENV, check=True, capture_output=True, timeout=300)
    _same_tree(out, reference)
    assert set(kept) <= set(_finished(out))


def test_a_second_record_on_the_same_output_refuses_or_waits(tmp_path):
    out = tmp_path / "out"
    first = _start(_command(out, 200))
    _wait_for(lambda: len(_finished(out)) >= 1)
    second = subprocess.run(_command(out, 200), env=ENV, capture_output=True, text=True, timeout=60)
    assert second.returncode == 2
    assert f"pid {first.pid}" in second.stderr and "--wait" in second.stderr
    assert second.stderr.count("\n") == 1 and "Traceback" not in second.stderr
    waiting = _start(_command(out, 200, "--wait"))
    _stdout, stderr = first.communicate(timeout=300)
    assert first.returncode == 0, stderr
    stdout, stderr = waiting.communicate(timeout=300)
    assert waiting.returncode == 0, stderr
    assert "0 recorded, 400 already present" in stdout
    assert len(_finished(out)) == 400 and not list((out / STUDY).rglob("*.partial"))


def test_the_first_ctrl_c_stops_within_seconds_and_counts_what_it_committed(tmp_path):
    out = tmp_path / "out"
    proc = _start(_command(out, 3000))
    _wait_for(lambda: len(_finished(out)) >= 20)
    asked = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C reaches the whole group
    stdout, stderr = proc.communicate(timeout=60)
    took = time.monotonic() - asked
    assert proc.returncode == 130, stderr
    assert took < 5, f"the first Ctrl-C took {took:.1f} s to stop"
    finished = _finished(out)
    assert f"{len(finished)} recorded" in stdout, (stdout, len(finished))
    assert not list((out / STUDY).rglob("*.partial"))


def test_workers_die_with_their_parent(tmp_path):
    out = tmp_path / "out"
    proc = _start(_command(out, 3000))
    _wait_for(lambda: len(_finished(out)) >= 10)
    workers = _children(proc.pid)
    assert workers
    os.kill(proc.pid, signal.SIGKILL)  # the parent alone, as the out-of-memory killer would
    proc.communicate()
    _wait_for(lambda: not any(Path(f"/proc/{w}").exists() and "zombie" not in _state(w) for w in workers), 10)


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/status").read_text().split("State:")[1].split("\n")[0].lower()
    except (FileNotFoundError, IndexError):
        return "zombie"


def test_a_second_ctrl_c_stops_at_once(tmp_path):
    out = tmp_path / "out"
    proc = _start(_command(out, 3000))
    _wait_for(lambda: len(_finished(out)) >= 10)
    os.killpg(proc.pid, signal.SIGINT)
    time.sleep(0.05)
    asked = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)
    _stdout, stderr = proc.communicate(timeout=30)
    assert time.monotonic() - asked < 3
    assert proc.returncode == 130 and "Traceback" not in stderr, stderr
    for f in _finished(out):
        check_episode(f)  # whatever carries a final name is complete
