"""Belief of the uncertainty model and arbitration (spec foraging.md §3.4, methods.md §4)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from policies import Action, FullMapObservation, bum_update
from policies.fullmap import FullMapMDP, MultiModelMDP, SolvedModel, grab_model, value_iteration


@pytest.fixture(scope="module")
def models(knowledge_5x5):
    out = []
    for name in ("T0", "T1", "T2", "T3", "T4"):
        mdp = FullMapMDP(knowledge_5x5, grab_model(name))
        sol = value_iteration(mdp)
        out.append(SolvedModel(name=name, mdp=mdp, pi=sol.pi, Q=sol.Q))
    return out


def test_bum_update_is_bayes_rule():
    b = bum_update([0.2, 0.2, 0.2, 0.2, 0.2], [0.1, 0.5, 0.5, 0.9, 1.0])
    assert b == pytest.approx(np.array([0.1, 0.5, 0.5, 0.9, 1.0]) / 3.0)


def test_zero_likelihood_eliminates_for_good():
    b = bum_update([0.25, 0.25, 0.25, 0.25], [0.5, 0.0, 0.5, 0.5])
    assert b[1] == 0.0
    assert bum_update(b, [0.1, 1.0, 0.1, 0.1])[1] == 0.0


def test_all_zero_likelihoods_keep_the_belief():
    assert bum_update([0.5, 0.5], [0.0, 0.0]) == (0.5, 0.5)


@given(
    st.lists(st.floats(0.01, 1.0), min_size=2, max_size=6).flatmap(
        lambda w: st.tuples(st.just(w), st.lists(st.floats(0.0, 1.0), min_size=len(w), max_size=len(w)))
    )
)
def test_bum_update_stays_a_distribution(pair):
    weights, likelihoods = pair
    b = bum_update(weights, likelihoods)
    assert all(x >= 0 for x in b)
    if any(w * p > 0 for w, p in zip(weights, likelihoods, strict=True)):
        assert sum(b) == pytest.approx(1.0)


def _agent(models, method):
    agent = MultiModelMDP(models, arbitration=method)
    agent.reset(rng=np.random.default_rng(0))
    return agent


def test_majority_vote_ties_go_to_the_lowest_action(models):
    """At the start T0..T2 vote N (3) and T3, T4 vote NE (2): MV plays N."""
    d = _agent(models, "mv").act(FullMapObservation(0, 0, False, 9, 63))
    assert d.arbitration.votes == (3, 3, 3, 2, 2)
    assert d.action == Action.MOVE_N
    assert d.arbitration.scores[3] == 3.0 and d.arbitration.scores[2] == 2.0


def test_failed_grabs_shift_the_belief_to_t4(models):
    """Repeated failures at the north-west food make T4 (west impossible) the most credible model."""
    agent = _agent(models, "wmv")
    o = FullMapObservation(0, 3, False, 6, 63)
    agent.act(o)  # first observation: previous state = this state
    for _ in range(30):
        agent._prev_action = int(Action.GRAB)
        agent.act(o)
    weights = agent.weights
    assert max(range(5), key=lambda k: weights[k]) == 4
    assert weights[4] == pytest.approx(1.0 / (1.0 + 0.9**30 + 0.5**30 * 2 + 0.1**30), rel=1e-9)


def test_success_in_the_west_eliminates_t4(models):
    agent = _agent(models, "wmv")
    agent.act(FullMapObservation(0, 3, False, 6, 63))
    agent._prev_action = int(Action.GRAB)
    agent.act(FullMapObservation(0, 3, True, 6, 62))
    assert agent.weights[4] == 0.0


def test_unknown_arbitration_rejected(models):
    with pytest.raises(ValueError, match="arbitration must be one of"):
        MultiModelMDP(models, arbitration="borda")
