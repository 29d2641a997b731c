"""Scale-out gives the same episodes: a sharded run and a Ray run are byte-identical to a local one."""

from __future__ import annotations

import importlib.util

import pytest

from record.config import load_study
from record.run import record_study
from tests.conftest import STUDIES

ARMS = {"single-fsm-vs-mdp": ["fsm-T1", "mdp-T0"], "swarm-map-d": ["ate-d"]}


def _files(root):
    return {p.relative_to(root): p.read_bytes() for p in sorted(root.rglob("*.mcap"))}


def _record(out, **kw):
    for name, arms in ARMS.items():
        record_study(load_study(STUDIES / f"{name}.toml"), out=out, trials=5, arms=arms, progress=False, **kw)
    return _files(out)


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    return _record(tmp_path_factory.mktemp("local"), workers=1)


def test_a_sharded_run_is_byte_identical_to_a_local_one(local, tmp_path):
    for i in range(3):
        _record(tmp_path, workers=1, shard=(i, 3))
    assert _files(tmp_path) == local and len(local) == 15


@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="Ray is an optional extra (pip install '.[ray]')")
def test_a_ray_run_is_byte_identical_to_a_local_one(local, tmp_path):
    assert _record(tmp_path, workers=2, engine="ray") == local  # a local Ray instance, started by the runner
