"""Solved policies are cached on disk, keyed by model and solver settings, and never unpickled."""

from __future__ import annotations

import numpy as np
import pytest

import record.run.policy_cache as policy_cache
from policies.fullmap import grab_model, policy_hash
from record.run import PolicyCache


def test_solve_once_then_load(tmp_path, knowledge_5x5, monkeypatch):
    first = PolicyCache(tmp_path)
    _, solved = first.solve(knowledge_5x5, grab_model("T0"))
    files = list((tmp_path / "policies").glob("*.npz"))
    assert len(files) == 1
    assert policy_hash(solved.pi) == "fdffbc86b198d4ec"

    def must_not_solve(*args, **kwargs):
        raise AssertionError("should have been loaded from the cache")

    monkeypatch.setattr(policy_cache, "value_iteration", must_not_solve)
    _, loaded = PolicyCache(tmp_path).solve(knowledge_5x5, grab_model("T0"))
    assert np.array_equal(loaded.pi, solved.pi) and np.array_equal(loaded.Q, solved.Q)
    assert loaded.iterations == 41


def test_key_depends_on_model_and_solver_settings(knowledge_5x5):
    key = PolicyCache.key
    base = dict(reward_fallthrough=0, solver="value-iteration", gamma=0.9, epsilon=1.0, max_iterations=10000)
    k0 = key(knowledge_5x5, (0.9, 0.9), **base)
    assert k0 == key(knowledge_5x5, (0.9, 0.9), **base)
    assert k0 != key(knowledge_5x5, (0.3, 0.5), **base)
    assert k0 != key(knowledge_5x5, (0.9, 0.9), **{**base, "epsilon": 0.5})
    assert k0 != key(knowledge_5x5, (0.9, 0.9), **{**base, "reward_fallthrough": -10000})


def test_a_damaged_cache_file_is_solved_again(tmp_path, knowledge_5x5):
    PolicyCache(tmp_path).solve(knowledge_5x5, grab_model("T1"))
    (path,) = (tmp_path / "policies").glob("*.npz")
    path.write_bytes(b"not a numpy archive")
    _, sol = PolicyCache(tmp_path).solve(knowledge_5x5, grab_model("T1"))
    assert policy_hash(sol.pi) == "ea90fa83ca980021"


def test_pickled_arrays_are_refused(tmp_path, knowledge_5x5):
    """A cache file holding object arrays (pickle) is not loaded; the policy is solved again."""
    cache = PolicyCache(tmp_path)
    key = cache.key(knowledge_5x5, grab_model("T2"), reward_fallthrough=0.0, solver="value-iteration",
                    gamma=0.9, epsilon=1.0, max_iterations=10000)  # fmt: skip
    path = tmp_path / "policies" / f"{key}.npz"
    path.parent.mkdir(parents=True)
    np.savez(path, pi=np.array([object()], dtype=object), V=np.zeros(1), Q=np.zeros((1, 11)), iterations=1)
    _, sol = cache.solve(knowledge_5x5, grab_model("T2"))
    assert policy_hash(sol.pi) == "8a65b33216554d2a"


def test_unknown_solver_is_rejected(tmp_path, knowledge_5x5):
    with pytest.raises(ValueError, match="unknown solver"):
        PolicyCache(tmp_path).solve(knowledge_5x5, grab_model("T0"), solver="mcts")
