"""Scale-out gives the same episodes: a sharded run and a Ray run are byte-identical to a local one."""

from __future__ import annotations

import importlib.util

import pytest

from record.config import load_study
from record.run import RunOptions, record_study
from tests.conftest import STUDIES

ARMS = {"single-fsm-vs-mdp": ["fsm-T1", "mdp-T0"], "swarm-map-d": ["ate-d"]}


def _files(root):
    return {p.relative_to(root): p.read_bytes() for p in sorted(root.rglob("*.mcap"))}


def _record(out, **kw):
    for name, arms in ARMS.items():
        record_study(
            load_study(STUDIES / f"{name}.toml"), out=out, trials=5, arms=arms, run=RunOptions(progress=False, **kw)
        )
    return _files(out)


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    return _record(tmp_path_factory.mktemp("local"), workers=1)


def test_a_sharded_run_is_byte_identical_to_a_local_one(local, tmp_path):
    for i in range(3):
        _record(tmp_path, workers=1, shard=(i, 3))
    assert _files(tmp_path) == local and len(local) == 15


@pytest.mark.slow
@pytest.mark.xdist_group("processes")  # never beside the Ray cluster test (see test_ray_cluster.py)
@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="Ray is an optional extra (pip install '.[ray]')")
def test_a_ray_run_is_byte_identical_to_a_local_one(local, tmp_path):
    assert _record(tmp_path, workers=2, engine="ray") == local  # a local Ray instance, started by the runner


def test_a_pool_run_forks_its_workers_after_recording_each_arms_first_trial(tmp_path, monkeypatch):
    import os

    from record.run import engines

    study = load_study(STUDIES / "single-fsm-vs-mdp.toml")
    arms = ["fsm-T1", "mdp-T0"]
    record_study(study, out=tmp_path / "one", trials=10, arms=arms, run=RunOptions(workers=1, progress=False))
    log = tmp_path / "batches.txt"
    batch = engines.run_batch

    def logged(ctx, trials, *args, **kwargs):  # runs in the workers too: they are forked
        with log.open("a") as f:
            f.write(f"{os.getpid()} {ctx.arm.name} {' '.join(map(str, trials))}\n")
        return batch(ctx, trials, *args, **kwargs)

    monkeypatch.setattr(engines, "run_batch", logged)
    record_study(study, out=tmp_path / "two", trials=10, arms=arms, run=RunOptions(workers=2, progress=False))
    assert _files(tmp_path / "two") == _files(tmp_path / "one") and len(_files(tmp_path / "one")) == 20
    batches = [line.split() for line in log.read_text().splitlines()]
    child = batches[0][0]  # a child forked first records each arm's first trial (it compiles, if anything)
    assert [(arm, trials) for pid, arm, *trials in batches if pid == child] == [("fsm-T1", ["0"]), ("mdp-T0", ["0"])]
    here = [(arm, trials) for pid, arm, *trials in batches if int(pid) == os.getpid()]
    assert here == [("fsm-T1", ["1"]), ("mdp-T0", ["1"])]  # the warm-up, then the workers did the rest
    done = sorted(
        (arm, int(t)) for pid, arm, *trials in batches if pid != child and int(pid) != os.getpid() for t in trials
    )
    assert done == sorted((arm, t) for arm in arms for t in range(2, 10))


def test_when_the_warm_up_child_fails_the_runner_records_its_trials(tmp_path, monkeypatch):
    """Whatever ends the child early (here: it reports failure at once), the runner records the
    first trials itself: the same episodes."""
    from record.run import engines

    study = load_study(STUDIES / "single-fsm-vs-mdp.toml")
    arms = ["fsm-T1", "mdp-T0"]
    record_study(study, out=tmp_path / "one", trials=6, arms=arms, run=RunOptions(workers=1, progress=False))
    monkeypatch.setattr(engines, "_child_trials", lambda *args: 1)
    record_study(study, out=tmp_path / "two", trials=6, arms=arms, run=RunOptions(workers=2, progress=False))
    assert _files(tmp_path / "two") == _files(tmp_path / "one") and len(_files(tmp_path / "one")) == 12
