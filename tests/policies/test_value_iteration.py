"""Value iteration reproduces the original's stored policies exactly (spec foraging.md §3.3)."""

from __future__ import annotations

import numpy as np
import pytest

from policies.fullmap import FullMapMDP, grab_model, policy_hash, policy_iteration, value_iteration

# model: (pi(639), V(639), action histogram, sha256 prefix, iterations) — spec §3.3.
ORACLE = {
    "T0": (
        3,
        90.274961,
        [7406, 1361, 802, 1463, 2293, 3271, 4328, 2810, 5962, 1728, 576],
        "fdffbc86b198d4ec",
        41,
    ),
    "T1": (
        3,
        57.105734,
        [7957, 1289, 762, 1367, 2229, 3143, 4289, 2746, 5914, 1728, 576],
        "ea90fa83ca980021",
        28,
    ),
    "T2": (
        3,
        51.884110,
        [8237, 1108, 353, 1110, 2242, 3534, 4986, 2794, 5834, 1226, 576],
        "8a65b33216554d2a",
        28,
    ),
    "T3": (
        2,
        62.776030,
        [9152, 1416, 1704, 888, 1040, 2408, 3904, 2632, 7416, 864, 576],
        "94b0aaf4cd669dec",
        34,
    ),
    "T4": (
        2,
        44.757128,
        [9512, 1328, 1656, 816, 1024, 2392, 3904, 2600, 7328, 864, 576],
        "18212a5b034ac55c",
        28,
    ),
}


@pytest.fixture(scope="module")
def solutions(knowledge_5x5):
    return {m: (FullMapMDP(knowledge_5x5, grab_model(m)), None) for m in ORACLE}


@pytest.mark.parametrize("model", sorted(ORACLE))
def test_value_iteration_reproduces_stored_policy(knowledge_5x5, model):
    """Policy hash, histogram, V(639), π(639) and iteration count match the original's files."""
    mdp = FullMapMDP(knowledge_5x5, grab_model(model))
    sol = value_iteration(mdp)
    a639, v639, hist, digest, iterations = ORACLE[model]
    assert mdp.index(0, 0, False, 9, 63) == 639
    assert mdp.num_states == 32000
    assert policy_hash(sol.pi) == digest
    assert np.bincount(sol.pi, minlength=11).tolist() == hist
    assert int(sol.pi[639]) == a639
    assert round(float(sol.V[639]), 6) == pytest.approx(v639, abs=5e-7)
    assert sol.iterations == iterations
    assert sol.Q.shape == (32000, 11)


def test_t2_with_table_471_probability_differs(knowledge_5x5):
    """Model T2 with the west probability of Table 4.7.1 (0.9) is not the stored policy (§9 B3)."""
    sol = value_iteration(FullMapMDP(knowledge_5x5, grab_model("T2", t2_west=0.9)))
    assert policy_hash(sol.pi) != ORACLE["T2"][3]


def test_terminal_and_inadmissible_entries_stay_zero(knowledge_5x5):
    mdp = FullMapMDP(knowledge_5x5, grab_model("T0"))
    sol = value_iteration(mdp)
    dead = mdp.terminal()
    assert np.all(sol.pi[dead] == 0) and np.all(sol.V[dead] == 0) and np.all(sol.Q[dead] == 0)
    assert np.all(sol.Q[~mdp.admissible()] == 0)


def test_decode_inverts_index(knowledge_5x5):
    mdp = FullMapMDP(knowledge_5x5, grab_model("T0"))
    for s in (0, 639, 12345, mdp.num_states - 1):
        assert mdp.index(*mdp.decode(s)) == s


def test_policy_iteration_is_greedy_and_at_least_as_good(knowledge_5x5):
    """Policy iteration converges to a policy that is greedy with respect to its own exact values."""
    mdp = FullMapMDP(knowledge_5x5, grab_model("T0"))
    pi = policy_iteration(mdp)
    vi = value_iteration(mdp)
    live = ~mdp.terminal()
    # Exact values dominate the loosely converged VI values (which started at 0 and stopped early).
    assert np.all(pi.V[live] >= vi.V[live] - 1.0)
    # One more Bellman backup changes nothing: the policy is optimal for its values.
    out = mdp.outcomes()
    Q = out.p1 * (out.r1 + 0.9 * pi.V[out.next1]) + out.p2 * (out.r2 + 0.9 * pi.V[out.next2])
    Q = np.where(mdp.admissible(), Q, -np.inf)
    best = Q.max(axis=1)
    chosen = Q[np.arange(mdp.num_states), pi.pi]
    assert np.all(np.abs(best[live] - chosen[live]) < 1e-6)


def test_outcome_probabilities_sum_to_one(knowledge_5x5):
    out = FullMapMDP(knowledge_5x5, grab_model("T3")).outcomes()
    assert np.allclose(out.p1 + out.p2, 1.0)
    assert np.all((out.next1 >= 0) & (out.next1 < 32000))
