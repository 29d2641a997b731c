"""Shared fixtures: an isolated policy cache, Hypothesis profiles, small study helpers."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile("default", max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("thorough", max_examples=1000, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

REPO = Path(__file__).resolve().parent.parent
STUDIES = REPO / "data" / "studies"
MAPS = REPO / "data" / "maps"


@pytest.fixture(scope="session", autouse=True)
def _isolated_cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Solved policies go to a per-session directory, never to the user's cache."""
    cache = tmp_path_factory.mktemp("policy-cache")
    old = os.environ.get("GROUNDHOG_CACHE")
    os.environ["GROUNDHOG_CACHE"] = str(cache)
    yield cache
    if old is None:
        os.environ.pop("GROUNDHOG_CACHE", None)
    else:
        os.environ["GROUNDHOG_CACHE"] = old


@pytest.fixture(scope="session")
def fsm_vs_mdp():
    from record.config import load_study

    return load_study(STUDIES / "single-fsm-vs-mdp.toml")


@pytest.fixture(scope="session")
def mmmdp_voting():
    from record.config import load_study

    return load_study(STUDIES / "single-mmmdp-voting.toml")


@pytest.fixture(scope="session")
def knowledge_5x5():
    from record.config import load_map
    from record.worlds import fullmap_knowledge

    return fullmap_knowledge(load_map(MAPS / "5x5-t0.txt"), battery_size=10, robot=0)


@pytest.fixture(scope="session")
def recorded_fsm_vs_mdp(tmp_path_factory, fsm_vs_mdp):
    """The FSM-vs-MDP study recorded once with 40 trials per arm (shared, read-only)."""
    from record.run import RunOptions, record_study

    out = tmp_path_factory.mktemp("recorded")
    record_study(fsm_vs_mdp, out=out, trials=40, run=RunOptions(workers=2, progress=False))
    return out


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Keep each module's tests on one xdist worker (``--dist loadgroup``), so a module-scoped
    fixture — a recorded study — is built once, not once per worker; tests that name a group of
    their own (``processes``: Ray, process kills) keep it."""
    for item in items:
        if not any(m.name == "xdist_group" for m in item.iter_markers()):
            item.add_marker(pytest.mark.xdist_group(item.module.__name__ if item.module else item.nodeid))
