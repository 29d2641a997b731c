"""The traffic-signal POMDP (Appendix A): tables, resolutions, reference values, controllers."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from policies import ModelError
from policies.pomdp import belief_update, sample_beliefs, solve_exact, solve_perseus
from policies.traffic import (
    FixedTimeController,
    MultiModelPOMDP,
    POMDPController,
    category,
    queue_means,
    traffic_pomdp,
    transition_table,
)

MODELS = ("T0", "T1", "T2", "T3", "T4")


@pytest.mark.parametrize("c_max", [1, 2, 5])
@pytest.mark.parametrize("t", MODELS)
@pytest.mark.parametrize("o", ["O0", "O1"])
def test_every_table_used_sums_to_one(t, o, c_max):
    for with_light in (False, True):
        m = traffic_pomdp(t, o, c_max=c_max, with_light=with_light)
        np.testing.assert_allclose(m.T.sum(axis=2), 1.0, atol=1e-12)
        np.testing.assert_allclose(m.O.sum(axis=2), 1.0, atol=1e-12)
    for a in (0, 1):
        assert transition_table(t, a).sum() == pytest.approx(1.0)


def test_the_printed_t4_is_refused():
    with pytest.raises(ModelError, match=r"T4 / east–west open sums to 0\.64"):
        transition_table("T4", 1, t4="as-printed")
    with pytest.raises(ModelError, match=r"sums to 0\.64"):
        traffic_pomdp("T4", t4="as-printed")


def _swap(table: np.ndarray) -> np.ndarray:
    return table.T  # rows Δm, columns Δn → rows Δn, columns Δm


def test_mirror_symmetries():
    for t in ("T0", "T1", "T3"):
        np.testing.assert_allclose(_swap(transition_table(t, 0)), transition_table(t, 1))
    np.testing.assert_allclose(_swap(transition_table("T2", 0)), transition_table("T4", 1))
    np.testing.assert_allclose(_swap(transition_table("T2", 1)), transition_table("T4", 0))


def test_boundaries_saturate_and_categories():
    m = traffic_pomdp("T0", c_max=5)
    side = 6
    row = m.T[0, 0].reshape(side, side)  # from m = n = 0, north–south open
    assert row[0].sum() == pytest.approx(0.99)  # the Δm = −1 mass saturates at 0, plus the stay mass
    full = m.T[1, 5 * side + 2].reshape(side, side)  # m = c_max, east–west open
    assert full[5].sum() == pytest.approx(1.0)
    assert list(category(np.arange(7))) == [0, 1, 1, 1, 1, 2, 2]
    printed = traffic_pomdp("T0", "O0", c_max=1, observations="as-printed")
    assert printed.O[0].sum(axis=1).max() > 1.3  # not a valid POMDP: kept for one experiment only


def test_the_light_changes_nothing_but_the_state_size():
    small, big = traffic_pomdp(c_max=1, start="uniform"), traffic_pomdp(c_max=1, with_light=True, start="uniform")
    a = solve_exact(small, horizon=3).policy.value(small.uniform_belief())
    b = solve_exact(big, horizon=3).policy.value(big.uniform_belief())
    assert a == pytest.approx(b, abs=1e-9) == pytest.approx(-1.8718937, abs=1e-7)


def test_exact_finite_horizon_values_at_c_max_1():
    m = traffic_pomdp(c_max=1, start="uniform")
    for h, value in enumerate([-1.0, -1.61275, -1.8718937, -2.0928335], start=1):
        assert solve_exact(m, horizon=h).policy.value(m.uniform_belief()) == pytest.approx(value, abs=2e-7), h


# V*(uniform) of (T0, O0): exact at c_max = 1; brackets of established solvers at 2 and 3 (solvers.md §4.4).
@pytest.mark.parametrize(
    ("c_max", "low", "high"),
    [
        (1, -6.1193175 - 1e-4, -6.1193175 + 1e-9),
        pytest.param(2, -9.43525, -9.35811, marks=pytest.mark.slow),
        pytest.param(3, -13.8155, -13.6556, marks=pytest.mark.slow),
    ],
)
def test_point_based_values_fall_inside_the_reference_brackets(c_max, low, high):
    m = traffic_pomdp(c_max=c_max, start="uniform")
    s = solve_perseus(m, n_beliefs=1000, tol=1e-6)
    assert s.converged and low <= s.policy.value(m.uniform_belief()) <= high


@pytest.mark.slow
def test_more_beliefs_do_not_lower_the_bound():
    m = traffic_pomdp(c_max=2, start="uniform")
    rng = np.random.default_rng(0)
    many = sample_beliefs(m, 600, rng)
    few = many[: len(many) // 3]
    v_few = solve_perseus(m, beliefs=few, tol=1e-6).policy.value(m.uniform_belief())
    v_many = solve_perseus(m, beliefs=many, tol=1e-6).policy.value(m.uniform_belief())
    assert v_many >= v_few - 1e-3


def test_bum_likelihood_is_the_normaliser_of_each_models_belief_update():
    models = [traffic_pomdp(t, o, c_max=2) for t in ("T0", "T1") for o in ("O0", "O1")]
    pols = [solve_perseus(m, n_beliefs=100, tol=1e-3).policy for m in models]
    mm = MultiModelPOMDP(
        [(f"m{k}", m, p) for k, (m, p) in enumerate(zip(models, pols, strict=True))], arbitration="wmv"
    )
    rng = np.random.default_rng(3)
    for _ in range(20):
        a = mm.act()
        o = int(rng.integers(9))
        before = [b.copy() for b in mm.beliefs()]
        weights = np.array(mm.weights)
        mm.observe(a, o)
        norms = [belief_update(m, b, a, o)[1] for m, b in zip(models, before, strict=True)]
        expected = weights * norms / np.dot(weights, norms)
        np.testing.assert_allclose(mm.weights, expected, rtol=1e-12)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.integers(0, 1), min_size=1, max_size=8))
def test_weighted_vote_with_uniform_weights_is_the_plain_vote(votes):
    from policies.pomdp import AlphaVectorPolicy

    m = traffic_pomdp(c_max=1)
    deciders = [(f"d{k}", m, AlphaVectorPolicy(np.zeros((1, m.n_states)), np.array([v]))) for k, v in enumerate(votes)]
    mv, wmv = MultiModelPOMDP(deciders, arbitration="mv"), MultiModelPOMDP(deciders, arbitration="wmv")
    assert mv.act() == wmv.act() == (1 if votes.count(1) > votes.count(0) else 0)


def test_fixed_time_and_single_pomdp_controllers():
    fsm = FixedTimeController(4)
    actions = []
    for _ in range(12):
        a = fsm.act()
        actions.append(a)
        fsm.observe(a, 0)
    assert actions == [0, 0, 0, 0, 1, 1, 1, 1, 0, 0, 0, 0]
    act = FixedTimeController(actuated=True)
    assert act.act() == 0
    act.observe(0, 0 * 3 + 2)  # NS reads none, EW (closed) reads high → switch
    assert act.act() == 1
    m = traffic_pomdp(c_max=2)
    c = POMDPController(m, solve_perseus(m, n_beliefs=200, tol=1e-3).policy)
    assert queue_means(c.belief, 2) == (0.0, 0.0)
    c.observe(c.act(), 2 * 3 + 2)  # both read high
    em, en = queue_means(c.belief, 2)
    assert em + en > 0.5  # the readings moved the belief off the empty intersection
