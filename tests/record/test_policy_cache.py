"""Solved policies are cached on disk, keyed by model and solver settings, sealed with the user's key,
never unpickled, and checked (seal, size, manifest, sha256, values against the model) before they are
used."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import record.run.policy_cache as policy_cache
from policies.fullmap import FullMapMDP, check_solution, grab_model, policy_hash, policy_iteration, value_iteration
from record.errors import PolicyCacheWarning
from record.run import PolicyCache, RunOptions, record_study
from record.seal import seal_file, seal_path
from tests.support.forgery import rewrite_cache_file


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
    with pytest.warns(PolicyCacheWarning, match="not a numpy archive"):
        _, sol = PolicyCache(tmp_path).solve(knowledge_5x5, grab_model("T1"))
    assert policy_hash(sol.pi) == "ea90fa83ca980021"


def test_pickled_arrays_are_refused(tmp_path, knowledge_5x5):
    """A cache file holding object arrays (pickle) is not loaded; the policy is solved again."""
    cache = PolicyCache(tmp_path)
    key = cache.key(
        knowledge_5x5,
        grab_model("T2"),
        reward_fallthrough=0.0,
        solver="value-iteration",
        gamma=0.9,
        epsilon=1.0,
        max_iterations=10000,
    )
    path = tmp_path / "policies" / f"{key}.npz"
    path.parent.mkdir(parents=True)
    manifest = np.array("{}")
    np.savez(
        path, manifest=manifest, pi=np.array([object()], dtype=object), V=np.zeros(1), Q=np.zeros((1, 11)), iterations=1
    )
    seal_file(path)  # even a file of the user's own
    with pytest.warns(PolicyCacheWarning, match="pickled"):
        _, sol = cache.solve(knowledge_5x5, grab_model("T2"))
    assert policy_hash(sol.pi) == "8a65b33216554d2a"


def test_unknown_solver_is_rejected(tmp_path, knowledge_5x5):
    with pytest.raises(ValueError, match="unknown solver"):
        PolicyCache(tmp_path).solve(knowledge_5x5, grab_model("T0"), solver="mcts")


# --- the cache is checked before it is trusted -------------------------------------------------


def _flip_one_action(arrays) -> None:
    pi = arrays["pi"]
    s = int(np.flatnonzero(pi)[0])
    pi[s] = 0 if pi[s] != 0 else 1


def _raise_one_value(arrays) -> None:
    arrays["Q"][np.unravel_index(np.argmax(arrays["Q"]), arrays["Q"].shape)] += 5.0


def _flip_a_tie(arrays) -> None:
    """Move the action of a state to another with the same Q value (to the last bit): every value
    check holds — what a forger who knows the format does to steer the robot unseen."""
    Q, pi = arrays["Q"], arrays["pi"]
    for s in np.flatnonzero(pi):
        tied = np.flatnonzero((Q[s] == Q[s, pi[s]]) & (Q[s] != 0.0))
        others = tied[tied != pi[s]]
        if others.size:
            pi[s] = others[0]
            return
    raise AssertionError("no tied state in this policy")


MDP_POISONS = {  # change, sha256 recomputed, sealed with the user's key; the warning expected
    "action-flipped": (_flip_one_action, False, False, "not sealed"),
    "action-flipped-sha256-stale-sealed": (_flip_one_action, False, True, "sha256"),
    "action-flipped-resealed": (_flip_one_action, True, False, "not sealed"),
    "tie-flipped-resealed": (_flip_a_tie, True, False, "not sealed"),
    "q-raised-resealed": (_raise_one_value, True, False, "not sealed"),
    # a damaged file of the user's own (sealed): the value checks behind the seal catch it
    "action-flipped-sealed": (_flip_one_action, True, True, "fail the check"),
    "q-raised-sealed": (_raise_one_value, True, True, "fail the check"),
    "v-scaled-sealed": (lambda a: a.__setitem__("V", a["V"] * 1.01), True, True, "fail the check"),
    "iterations-sealed": (lambda a: a.__setitem__("iterations", np.int64(0)), True, True, "fail the check"),
}


@pytest.mark.parametrize("poison", sorted(MDP_POISONS))
def test_a_poisoned_mdp_cache_file_is_detected_and_solved_again(tmp_path, knowledge_5x5, poison):
    _, clean = PolicyCache(tmp_path).solve(knowledge_5x5, grab_model("T0"))
    (path,) = (tmp_path / "policies").glob("*.npz")
    change, reseal, seal, reason = MDP_POISONS[poison]
    rewrite_cache_file(path, change, reseal=reseal, seal=seal)
    with pytest.warns(PolicyCacheWarning, match=reason):
        _, again = PolicyCache(tmp_path).solve(knowledge_5x5, grab_model("T0"))
    assert np.array_equal(again.pi, clean.pi) and np.array_equal(again.Q, clean.Q)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the re-solved file replaced the poisoned one
        PolicyCache(tmp_path).solve(knowledge_5x5, grab_model("T0"))


def test_a_truncated_cache_file_is_solved_again_with_a_warning(tmp_path, knowledge_5x5):
    PolicyCache(tmp_path).solve(knowledge_5x5, grab_model("T1"))
    (path,) = (tmp_path / "policies").glob("*.npz")
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.warns(PolicyCacheWarning, match="not a numpy archive|unreadable"):
        _, sol = PolicyCache(tmp_path).solve(knowledge_5x5, grab_model("T1"))
    assert policy_hash(sol.pi) == "ea90fa83ca980021"


def test_another_keys_file_is_not_used(tmp_path, knowledge_5x5):
    cache = PolicyCache(tmp_path)
    cache.solve(knowledge_5x5, grab_model("T0"))
    cache.solve(knowledge_5x5, grab_model("T1"))
    a, b = sorted((tmp_path / "policies").glob("*.npz"))
    a.write_bytes(b.read_bytes())  # a valid file, sealed, but solved for the other model
    seal_path(a).write_bytes(seal_path(b).read_bytes())
    with pytest.warns(PolicyCacheWarning, match="manifest field 'key'"):
        PolicyCache(tmp_path).solve(knowledge_5x5, grab_model("T0"))
        PolicyCache(tmp_path).solve(knowledge_5x5, grab_model("T1"))


@pytest.mark.parametrize("solver", ["value-iteration", "policy-iteration"])
def test_check_solution_accepts_what_the_solver_computes(knowledge_5x5, solver):
    for model in ("T0", "T1", "T2"):
        mdp = FullMapMDP(knowledge_5x5, grab_model(model))
        solve = value_iteration if solver == "value-iteration" else policy_iteration
        settings = dict(gamma=0.9, epsilon=1.0, max_iterations=10000)
        sol = solve(mdp, **({k: v for k, v in settings.items() if solver == "value-iteration" or k != "epsilon"}))
        assert check_solution(mdp, sol, solver=solver, **settings) is None
        other = FullMapMDP(knowledge_5x5, grab_model("T2" if model != "T2" else "T0"))
        assert check_solution(other, sol, solver=solver, **settings) is not None


def test_a_poisoned_traffic_cache_file_is_detected_and_solved_again(tmp_path):
    settings = dict(c_max=2, discount=0.95, beliefs=100, tolerance=1e-3)
    _, clean = PolicyCache(tmp_path).traffic_policy("T0", "O0", **settings)
    (path,) = (tmp_path / "policies").glob("traffic-*.npz")
    for change, reseal, seal, reason in (
        (lambda a: a["vectors"].__setitem__((0, 0), a["vectors"][0, 0] + 1e-3), False, True, "sha256"),
        (lambda a: a["vectors"].__setitem__((0, 0), a["vectors"][0, 0] - 1e-3), True, False, "not sealed"),
        (lambda a: a["vectors"].__setitem__((0, 0), 1.0), True, True, "bounds"),  # above max R / (1 − γ) = 0
        (lambda a: a["actions"].__setitem__(0, 7), True, True, "action outside"),
    ):
        rewrite_cache_file(path, change, reseal=reseal, seal=seal)
        with pytest.warns(PolicyCacheWarning, match=reason):
            _, again = PolicyCache(tmp_path).traffic_policy("T0", "O0", **settings)
        assert np.array_equal(again.vectors, clean.vectors) and np.array_equal(again.actions, clean.actions)


def test_episodes_recorded_after_a_poisoned_cache_are_byte_identical_to_a_clean_run(tmp_path, fsm_vs_mdp):
    arms = ["mdp-T0", "mdp-T1"]
    record_study(
        fsm_vs_mdp,
        out=tmp_path / "clean",
        trials=3,
        arms=arms,
        run=RunOptions(workers=1, progress=False, cache_dir=tmp_path / "cache"),
    )
    for i, path in enumerate(sorted((tmp_path / "cache" / "policies").glob("*.npz"))):
        if i % 2:
            path.write_bytes(path.read_bytes()[:1000])  # truncated
        else:
            rewrite_cache_file(path, _flip_a_tie, reseal=True)  # poisoned by someone who knows the format
    with pytest.warns(PolicyCacheWarning):
        record_study(
            fsm_vs_mdp,
            out=tmp_path / "again",
            trials=3,
            arms=arms,
            run=RunOptions(workers=1, progress=False, cache_dir=tmp_path / "cache"),
        )
    clean = sorted((tmp_path / "clean").rglob("*.mcap"))
    again = sorted((tmp_path / "again").rglob("*.mcap"))
    assert len(clean) == len(again) == 6
    for a, b in zip(clean, again, strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name


def _sealed_archive(path, **arrays) -> None:
    np.savez_compressed(path, **arrays)
    seal_file(path)


def _declaring(path, arrays, name: str, shape: tuple[int, ...]) -> None:
    """A sealed archive whose member ``name`` declares ``shape`` in its header and holds 1 kB."""
    import io
    import zipfile

    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as z:
        for key, value in arrays.items():
            buf = io.BytesIO()
            if key == name:
                header = {"descr": "<f8", "fortran_order": False, "shape": shape}
                np.lib.format.write_array_header_1_0(buf, header)
                buf.write(bytes(1024))
            else:
                np.lib.format.write_array(buf, np.asanyarray(value), allow_pickle=False)
            z.writestr(f"{key}.npy", buf.getvalue())
    seal_file(path)


def test_a_nested_or_inflating_archive_is_refused_in_one_line(tmp_path, knowledge_5x5):
    """Even sealed (a damaged file of the user's own; an unsealed one is never parsed): a manifest
    nested 5,000 deep, and a small archive declaring gigabytes of Q, are refused from their
    headers, without a traceback or the memory they declare."""
    import resource

    cache = PolicyCache(tmp_path)
    _, clean = cache.solve(knowledge_5x5, grab_model("T0"))
    (path,) = (tmp_path / "policies").glob("*.npz")
    with np.load(path) as f:
        arrays = {k: f[k] for k in f.files}
    _sealed_archive(path, **{**arrays, "manifest": np.array("[" * 5_000 + "]" * 5_000)})
    with pytest.warns(PolicyCacheWarning, match="nested beyond"):
        _, again = PolicyCache(tmp_path).solve(knowledge_5x5, grab_model("T0"))
    assert np.array_equal(again.pi, clean.pi)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    _declaring(path, arrays, "Q", (1 << 27, 11))  # 11 GB declared, a few kB stored
    assert path.stat().st_size < 3 << 20
    with pytest.warns(PolicyCacheWarning, match="more than a policy of this model takes"):
        PolicyCache(tmp_path).solve(knowledge_5x5, grab_model("T0"))
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 500_000  # kB


def test_a_policy_file_that_is_a_link_or_fifo_is_not_read(tmp_path, knowledge_5x5):
    import os

    PolicyCache(tmp_path).solve(knowledge_5x5, grab_model("T1"))
    (path,) = (tmp_path / "policies").glob("*.npz")
    path.unlink()
    os.mkfifo(path)
    with pytest.warns(PolicyCacheWarning, match="not a regular file"):
        _, sol = PolicyCache(tmp_path).solve(knowledge_5x5, grab_model("T1"))
    assert policy_hash(sol.pi) == "ea90fa83ca980021"


def test_the_traffic_policies_a_run_needs_are_solved_several_at_once_into_the_cache(tmp_path):
    """Issue 25/27: the eight traffic POMDPs solved in parallel (one BLAS thread each), then only loaded."""
    from record import load_study
    from record.run.decision_makers import prepare_arm, solve_traffic_policies, traffic_requests
    from tests.support.studies import small_study

    study = load_study(small_study(tmp_path))
    requests = traffic_requests(study.arms)
    assert len(requests) == 8  # T0-T3 × O0-O1, each once however many arms use it
    cache = PolicyCache(tmp_path / "cache")
    assert solve_traffic_policies(study.arms, cache, workers=2) == 8
    assert all(cache.has_traffic_policy(t, o, **options) for t, o, options in requests)
    said: list[str] = []
    for arm in study.arms:
        prepare_arm(arm, PolicyCache(tmp_path / "cache"), announce=said.append)
    assert not said  # nothing left to solve: every policy loads from the cache
    assert solve_traffic_policies(study.arms, cache, workers=2) == 0
