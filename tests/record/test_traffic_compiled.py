"""The compiled traffic trial: the world step as the Python world's, the controllers' arithmetic,
the same experiment as Groundhog 0.1's NumPy arithmetic, and old episodes re-simulated with theirs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import record.run.trial as trial_module
from groundhog.bench.traffic_equivalence import compare_arms, median_interval
from policies.bum import bum_update as python_bum_update
from policies.traffic import compiled
from record.config import load_study
from record.episode import read_episode
from record.run import Resources, TrialContext, run_trial
from record.version import CODE_VERSION, NUMPY_TRAFFIC_VERSIONS
from record.worlds.traffic import TrafficWorld, world_step
from replay.verify import verify_episode
from tests.support.studies import small_study


@settings(max_examples=40, deadline=None)
@given(
    transition=st.sampled_from(["T0", "T1", "T2", "T3", "T4"]),
    observation=st.sampled_from(["O0", "O1"]),
    boundary=st.sampled_from(["saturate", "renormalise"]),
    c_max=st.integers(1, 6),
    seed=st.integers(0, 2**32 - 1),
    actions=st.lists(st.integers(0, 1), min_size=1, max_size=60),
)
def test_the_compiled_world_step_moves_and_reads_as_the_python_world(
    transition, observation, boundary, c_max, seed, actions
):
    python = TrafficWorld(transition, observation, c_max=c_max, rng=np.random.default_rng(seed), boundary=boundary)
    tables = python.tables()
    u = np.random.default_rng(seed).random(3 * len(actions))
    state = np.zeros(3, dtype=np.int64)
    for t, a in enumerate(actions):
        expected = python.step(a)
        reward, o_ns, o_ew = world_step(tables, state, a, u, t)
        assert (reward, (o_ns, o_ew)) == expected
        assert state.tolist() == [python.light, python.m, python.n]


@settings(max_examples=60, deadline=None)
@given(
    weights=st.lists(st.floats(0, 1), min_size=1, max_size=9),
    data=st.data(),
)
def test_the_compiled_bum_is_the_python_bum_bit_for_bit(weights, data):
    likelihoods = data.draw(st.lists(st.floats(0, 1), min_size=len(weights), max_size=len(weights)))
    w = np.array(weights)
    compiled.bum_update(w, np.array(likelihoods))
    assert tuple(w.tolist()) == python_bum_update(weights, likelihoods)


def test_a_vote_takes_the_first_best_vector_and_skips_no_value():
    # two models over 3 states; the second model's vectors tie at its belief: the first wins
    V = [np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 2.0]]), np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 0.0]])]
    actions = [np.array([0, 1, 1]), np.array([1, 0])]
    d = compiled.Deciders(
        np.zeros((2, 2, 3, 3)),
        np.zeros((2, 2, 9, 3)),
        np.zeros((2, 3, 3), dtype=np.float32),
        np.zeros((2, 3), dtype=np.int64),
        np.array([3, 2]),
    )
    for j in range(2):
        d.V[j, :, : len(V[j])] = V[j].T
        d.actions[j, : len(V[j])] = actions[j]
    B = np.array([[0.2, 0.3, 0.5], [0.5, 0.5, 0.0]])
    votes = np.zeros(2, dtype=np.int64)
    compiled.best_actions(d, B, votes, np.zeros(3, dtype=np.float32))
    assert votes.tolist() == [1, 1]  # model 0: vector 2 (value 1.0); model 1: vector 0 of the tie
    scores = np.zeros(2)
    assert compiled.tally(votes, np.array([0.25, 0.75]), True, scores) == 1 and scores.tolist() == [0.0, 1.0]
    assert compiled.tally(np.array([0, 1]), np.array([0.5, 0.5]), False, scores) == 0  # a tie: the lower action


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    return load_study(small_study(tmp_path_factory.mktemp("traffic")))


def _record(study, arm: str, trials: int, out: Path, *, reference: bool) -> list[Path]:
    ctx = TrialContext(study.name, study.arm(arm), study.seed, reference=reference)
    resources = Resources()
    return [run_trial(ctx, t, out / f"{arm}-{t}.mcap", resources) for t in range(trials)]


def _returns(paths: list[Path]) -> np.ndarray:
    return np.array([read_episode(p).summary.U_total for p in paths])


def test_the_compiled_trial_and_numpy_arithmetic_are_the_same_experiment(small, tmp_path):
    """Acceptance 3 (issue 27): the compiled and the reference trial agree in distribution."""
    u_ref, u_new, steps, same_steps = {}, {}, 0, 0
    for arm in ("wmv-T4O1", "mv-T2O0", "pomdp-T1O1", "fsm-T0O0"):
        ref = _record(small, arm, 30, tmp_path / "ref", reference=True)
        new = _record(small, arm, 30, tmp_path / "new", reference=False)
        u_ref[arm], u_new[arm] = _returns(ref), _returns(new)
        for a, b in zip(ref, new, strict=True):
            sa = read_episode(a).decode_all("/traffic/step")
            sb = read_episode(b).decode_all("/traffic/step")
            steps += len(sa)
            same_steps += sum(x.action == y.action for x, y in zip(sa, sb, strict=True))
    rows = compare_arms(u_ref, u_new)
    assert len(rows) == 4
    for r in rows:
        assert r.ks_q >= 0.05 and r.mw_q >= 0.05, r
        assert r.medians_agree, r
    assert same_steps / steps > 0.9  # the same world draws: most decisions are the same decisions


def test_the_median_interval_holds_the_median_and_narrows_with_more_trials():
    rng = np.random.default_rng(0)
    m, lo, hi = median_interval(rng.normal(size=100))
    m2, lo2, hi2 = median_interval(rng.normal(size=10_000))
    assert lo <= m <= hi and lo2 <= m2 <= hi2 and hi2 - lo2 < (hi - lo) / 5


def test_an_episode_of_groundhog_0_1_re_simulates_with_its_numpy_arithmetic(small, tmp_path, monkeypatch):
    """Old episodes still verify with the arithmetic that made them; the version says which."""
    assert "groundhog 0.1.0" in NUMPY_TRAFFIC_VERSIONS and CODE_VERSION not in NUMPY_TRAFFIC_VERSIONS
    monkeypatch.setattr(trial_module, "CODE_VERSION", "groundhog 0.1.0")
    (old,) = _record(small, "wmv-T4O1", 1, tmp_path / "old", reference=True)
    monkeypatch.setattr(trial_module, "CODE_VERSION", CODE_VERSION)
    (forged,) = _record(small, "wmv-T4O1", 1, tmp_path / "forged", reference=True)
    (new,) = _record(small, "wmv-T4O1", 1, tmp_path / "new", reference=False)
    assert read_episode(old).info.code_version == "groundhog 0.1.0"
    assert verify_episode(old).ok
    assert verify_episode(new).ok
    # NumPy arithmetic under today's version: re-simulated compiled, it differs (and says where)
    result = verify_episode(forged)
    assert not result.ok and "/arbitration" in (result.difference or "")
