"""POMDP model, belief update, exact and point-based solvers: the Tiger oracles of the literature."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from policies import ModelError
from policies.pomdp import POMDP, AlphaVectorPolicy, belief_update, prune, solve_exact, solve_perseus
from record.config import data_dir
from record.importers import dumps_pomdp, read_alpha, read_pomdp, write_alpha, write_pomdp
from tests.support.models import tiger

LISTEN, OPEN_LEFT, OPEN_RIGHT = 0, 1, 2
HEAR_LEFT, HEAR_RIGHT = 0, 1
B0 = np.array([0.5, 0.5])


@pytest.fixture(scope="module")
def converged():
    return solve_exact(tiger(), tol=1e-9)


def test_belief_update_and_its_normaliser():
    m = tiger()
    b, p = belief_update(m, B0, LISTEN, HEAR_LEFT)
    assert b[0] == pytest.approx(0.85) and p == pytest.approx(0.5)
    b2, p2 = belief_update(m, b, LISTEN, HEAR_LEFT)
    assert b2[0] == pytest.approx(0.85**2 / (0.85**2 + 0.15**2)) and round(b2[0], 4) == 0.9698
    assert p2 == pytest.approx(float((b @ m.T[LISTEN]) @ m.O[LISTEN, :, HEAR_LEFT]))
    b3, _ = belief_update(m, b2, OPEN_LEFT, HEAR_RIGHT)
    assert b3 == pytest.approx(B0)


TIGER_FINITE = [
    -1.0,
    -1.95,
    2.3098,
    1.7955442187,
    2.7630961931,
    4.4285313150,
    4.5842659676,
    5.3240207765,
    6.4236484761,
    6.6933684318,
]
TIGER_COUNTS = [3, 5, 9, 7, 13, 15, 19, 25, 27, 27]


def test_exact_finite_horizon_values_and_vector_counts():
    m = tiger()
    for h, (value, count) in enumerate(zip(TIGER_FINITE, TIGER_COUNTS, strict=True), start=1):
        s = solve_exact(m, horizon=h)
        assert s.policy.value(B0) == pytest.approx(value, abs=1e-9), h
        assert len(s.policy) == count, h
    s20 = solve_exact(m, horizon=20)
    assert s20.policy.value(B0) == pytest.approx(11.8795687288, abs=1e-9) and len(s20.policy) == 59


TIGER_VECTORS = [
    (OPEN_LEFT, -81.5972000, 28.4028000),
    (LISTEN, 0.6908882, 25.0049728),
    (LISTEN, 3.0147790, 24.6956810),
    (LISTEN, 16.4934850, 21.5418371),
    (LISTEN, 19.3713684, 19.3713684),
    (LISTEN, 21.5418371, 16.4934850),
    (LISTEN, 24.6956810, 3.0147790),
    (LISTEN, 25.0049728, 0.6908882),
    (OPEN_RIGHT, 28.4027999, -81.5972000),
]


def test_exact_infinite_horizon_reaches_the_nine_vectors(converged):
    pol = converged.policy
    assert converged.converged and len(pol) == 9
    for action, tl, tr in TIGER_VECTORS:
        d = np.abs(pol.vectors - [tl, tr]).max(axis=1)
        k = int(np.argmin(d))
        assert d[k] < 1e-6 and pol.actions[k] == action
    assert pol.value(B0) == pytest.approx(19.3713684, abs=1e-6)
    assert pol.value(np.array([0.85, 0.15])) == pytest.approx(21.443546, abs=1e-5)
    twice = 0.85**2 / (0.85**2 + 0.15**2)  # b(TL) after hearing left twice (0.9698)
    assert pol.value(np.array([twice, 1 - twice])) == pytest.approx(25.080652, abs=1e-5)


def test_tiger_policy_thresholds_and_symmetry(converged):
    pol = converged.policy
    assert pol.action(np.array([0.9605, 0.0395])) == OPEN_RIGHT
    assert pol.action(np.array([0.9602, 0.0398])) == LISTEN
    assert pol.action(np.array([0.0396, 0.9604])) == OPEN_LEFT
    assert pol.action(np.array([0.0398, 0.9602])) == LISTEN
    for p in np.linspace(0, 1, 41):
        b = np.array([p, 1 - p])
        assert pol.value(b) == pytest.approx(pol.value(b[::-1]), abs=1e-6)


def test_point_based_lower_bound(converged):
    s = solve_perseus(tiger(), n_beliefs=300, seed=1, tol=1e-7)
    v = s.policy.value(B0)
    assert v <= 19.3713684 + 1e-7 and 19.3713684 - v < 1e-3
    assert all(b <= a + 1e-9 for a, b in zip(s.history[1:], s.history[:-1], strict=False))  # monotone


def test_prune_keeps_exactly_the_useful_vectors():
    V = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.3, 0.3, 0.3], [0.4, 0.4, 0.4], [0.5, 0.5, -1]])
    kept, _ = prune(V, np.zeros(len(V), dtype=int))
    assert {tuple(v) for v in kept} == {(1, 0, 0), (0, 1, 0), (0, 0, 1), (0.4, 0.4, 0.4)}


def test_tiger_file_parses_to_the_hand_built_model():
    m = read_pomdp(data_dir() / "pomdp" / "tiger.95.pomdp")
    ref = tiger()
    assert m.discount == 0.95 and m.actions == ref.actions and m.states == ref.states
    np.testing.assert_array_equal(m.T, ref.T)
    np.testing.assert_array_equal(m.O, ref.O)
    np.testing.assert_array_equal(m.R, ref.R)


def test_pomdp_file_round_trip_and_alpha_files(tmp_path, converged):
    path = write_pomdp(tiger(), tmp_path / "t.pomdp", comment="round trip")
    back = read_pomdp(path)
    for a, b in ((back.T, tiger().T), (back.O, tiger().O), (back.R, tiger().R)):
        np.testing.assert_array_equal(a, b)
    alpha = write_alpha(converged.policy, tmp_path / "t.alpha")
    again = read_alpha(alpha, 2)
    np.testing.assert_array_equal(again.vectors, converged.policy.vectors)
    np.testing.assert_array_equal(again.actions, converged.policy.actions)


@st.composite
def pomdps(draw):
    S, A, Z = draw(st.integers(1, 4)), draw(st.integers(1, 3)), draw(st.integers(1, 3))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    T = rng.dirichlet(np.ones(S), size=(A, S))
    O = rng.dirichlet(np.ones(Z), size=(A, S))
    R = np.round(rng.normal(0, 10, (A, S)), draw(st.integers(0, 6)))
    start = rng.dirichlet(np.ones(S)) if draw(st.booleans()) else None
    return POMDP.from_arrays(T, O, R, draw(st.floats(0.0, 1.0)), start=start)


@settings(max_examples=40, deadline=None)
@given(pomdps())
def test_any_model_round_trips_through_the_text_format(tmp_path_factory, model):
    path = tmp_path_factory.mktemp("rt") / "m.pomdp"
    back = read_pomdp(write_pomdp(model, path))
    np.testing.assert_array_equal(back.T, model.T)
    np.testing.assert_array_equal(back.O, model.O)
    np.testing.assert_allclose(back.R, model.R, rtol=0, atol=1e-12)  # R is re-derived as Σ T·O·R
    assert back.discount == model.discount
    if model.start is not None:
        np.testing.assert_array_equal(back.start, model.start)


def test_bad_rows_and_files_are_refused(tmp_path):
    T = np.full((1, 2, 2), 0.6)
    with pytest.raises(ModelError, match=r"transition table row action 0, state 0 sums to 1\.2, not 1"):
        POMDP.from_arrays(T, np.ones((1, 2, 1)), np.zeros((1, 2)), 0.9)
    text = dumps_pomdp(tiger()).replace("0.85 0.15\n", "0.85 0.25\n")
    (tmp_path / "bad.pomdp").write_text(text)
    from record.errors import ConfigError

    with pytest.raises(ConfigError, match=r"bad\.pomdp: observation table row action 0, next state 0 sums to 1\.1"):
        read_pomdp(tmp_path / "bad.pomdp")
    assert read_pomdp(tmp_path / "bad.pomdp", allow_unnormalized=True).O[0, 0, 1] == 0.25
    (tmp_path / "syntax.pomdp").write_text("discount: 0.9\nstates: 2\nactions: 1\nobservations: 1\nT: 0 : 0 : 5 1.0\n")
    with pytest.raises(ConfigError, match="line 5: state index 5 is out of range"):
        read_pomdp(tmp_path / "syntax.pomdp")
    with pytest.raises(ModelError, match="shape"):
        AlphaVectorPolicy(np.zeros((0, 2)), np.zeros(0))


@pytest.mark.parametrize(
    ("preamble", "message"),
    [
        ("states: 0\nactions: 2\nobservations: 2", "states: 0, but a model needs at least one"),
        ("states: -3\nactions: 2\nobservations: 2", "states: -3, but a model needs at least one"),
        ("states: 2\nactions: 2\nobservations: 0", "observations: 0, but a model needs at least one"),
        ("states: 2\nactions: 0\nobservations: 2", "actions: 0, but a model needs at least one"),
        ("states: 99999999999\nactions: 2\nobservations: 2", "beyond the reader's limit of 100,000"),
        ("states: 20000\nactions: 5\nobservations: 30", "MB of dense tables, beyond the reader's limit"),
        ("states: 15000\nactions: 1\nobservations: 2", "MB of dense tables, beyond the reader's limit of 256 MB"),
    ],
)
def test_sizes_a_model_cannot_have_are_refused_before_any_table_is_built(tmp_path, preamble, message):
    from record.errors import ConfigError

    path = tmp_path / "m.pomdp"
    path.write_text(f"discount: 0.95\nvalues: reward\n{preamble}\nT: * identity\n")
    with pytest.raises(ConfigError, match=message):
        read_pomdp(path)
    path.write_bytes(b"discount: 0.95\nstates: 2 \xff\xfe\n")
    with pytest.raises(ConfigError, match="not UTF-8 text"):
        read_pomdp(path)


def _pomdp_py_value(model: POMDP, b: np.ndarray, horizon: int) -> float:
    """V_h(b) by pomdp-py's exact tree enumeration, on adapters over our arrays."""
    import pomdp_py
    from pomdp_py.algorithms.value_function import value

    class T(pomdp_py.TransitionModel):
        def probability(self, next_state, state, action):
            return float(model.T[action, state, next_state])

    class O(pomdp_py.ObservationModel):  # noqa: E742 - the standard name
        def probability(self, observation, next_state, action):
            return float(model.O[action, next_state, observation])

    class R(pomdp_py.RewardModel):
        def sample(self, state, action, next_state):
            return float(model.R[action, state])

    S, A, Z = list(range(model.n_states)), list(range(model.n_actions)), list(range(model.n_observations))
    belief = {s: float(p) for s, p in zip(S, b, strict=True)}
    return value(belief, S, A, Z, T(), O(), R(), model.discount, horizon=horizon)


@pytest.mark.parametrize("which", ["tiger", "traffic"])
def test_exact_finite_horizon_values_agree_with_pomdp_py(which):
    """An independent oracle (pomdp-py's tree enumeration) at random beliefs."""
    pytest.importorskip("pomdp_py")
    from policies.traffic import traffic_pomdp

    model = tiger() if which == "tiger" else traffic_pomdp(c_max=1, start="uniform")
    rng = np.random.default_rng(0)
    beliefs = [model.uniform_belief(), *rng.dirichlet(np.ones(model.n_states), size=3)]
    for h in range(1, 5 if which == "tiger" else 4):
        policy = solve_exact(model, horizon=h).policy
        for b in beliefs:
            assert policy.value(b) == pytest.approx(_pomdp_py_value(model, b, h), abs=1e-6), (h, b)


@pytest.mark.parametrize(
    "stay", [0.999999999, *(pytest.param(s, marks=pytest.mark.slow) for s in (1 - 1e-9, 1 - 1e-12))]
)
def test_the_two_state_envelope_is_exact_under_near_ties(stay):
    """Tiger with the listen transition written as 0.999999999 (as pomdp-py writes it) or with a
    tiny leak: the slopes of two envelope lines then differ by rounding noise; the flat line with
    the higher intercept must not be dropped (V₃(b0) was −0.2714 instead of 2.3098)."""
    m = tiger()
    T = np.array(m.T)
    T[LISTEN] = [[stay, 1 - stay], [1 - stay, stay]]
    leaky = POMDP.from_arrays(T, m.O, m.R, 0.95)
    for h, value in enumerate(TIGER_FINITE[:6], start=1):
        assert solve_exact(leaky, horizon=h).policy.value(B0) == pytest.approx(value, abs=1e-5), h
    assert solve_exact(leaky, tol=1e-9, max_epochs=2000).converged


@pytest.mark.parametrize(
    ("start", "belief"),
    [
        ("start include: tiger-left", [1.0, 0.0]),
        ("start include: 0 1", [0.5, 0.5]),
        ("start exclude: tiger-left", [0.0, 1.0]),
        ("start exclude: 1", [1.0, 0.0]),
    ],
)
def test_start_include_and_exclude_after_the_observations(tmp_path, start, belief):
    """The construct follows ``observations:`` in most files; its words used to become observation
    names and the start belief was silently ignored."""
    text = dumps_pomdp(tiger())
    head, _, rest = text.partition("\nT:")
    lines = [line for line in head.splitlines() if not line.startswith("start")]
    path = tmp_path / "tiger-start.pomdp"
    path.write_text("\n".join(lines) + f"\n{start}\n\nT:" + rest)
    model = read_pomdp(path)
    assert model.n_observations == 2
    assert model.start_belief() == pytest.approx(belief)


def test_start_exclude_of_every_state_is_refused(tmp_path):
    from record.errors import ConfigError

    text = dumps_pomdp(tiger())
    head, _, rest = text.partition("\nT:")
    path = tmp_path / "none.pomdp"
    path.write_text(head + "\nstart exclude: 0 1\n\nT:" + rest)
    with pytest.raises(ConfigError, match="excludes every state"):
        read_pomdp(path)


def test_rewards_are_expected_alike_whether_they_depend_on_the_outcome_or_not(tmp_path):
    """R(s, a) from entries over every outcome (held as R(a, s)) equals R(s, a) from the same entries
    with one outcome-dependent entry on top (held densely), where that entry changes nothing."""
    from record.importers.pomdp_file import _Rewards

    m = tiger()
    flat, dense = _Rewards(3, 2, 2), _Rewards(3, 2, 2)
    for r in (flat, dense):
        r.set([0, 1, 2], [0, 1], None, None, 0.0)
        r.set([0], [0, 1], None, None, -1.0)
        r.set([1], [0], None, None, -100.0)
        r.set([1], [1], None, None, 10.0)
        r.set([2], [0], None, None, 10.0)
        r.set([2], [1], None, None, -100.0)
    dense.set([0], [0], [0], [0], -1.0)  # outcome-specific, same value: forces the dense table
    assert flat.dense is None and dense.flat is None
    assert np.array_equal(flat.expected(m.T, m.O), m.R) and np.allclose(dense.expected(m.T, m.O), m.R)


def test_the_simulated_average_discounted_reward_of_the_optimal_tiger_policy_is_its_value(converged):
    from policies.pomdp import simulate

    e = simulate(tiger(), converged.policy, runs=4000, steps=150, rng=np.random.default_rng(3))
    assert abs(e.adr - 19.3713684) < 3 * e.standard_error, e
    with pytest.raises(ValueError, match="runs and steps"):
        simulate(tiger(), converged.policy, runs=0, steps=1, rng=np.random.default_rng(0))


def test_pomdp_solve_and_simulate_from_the_command_line(tmp_path, capsys):
    from groundhog.cli import main

    model = tmp_path / "tiger.pomdp"
    model.write_text(dumps_pomdp(tiger()))
    assert (
        main(["pomdp", "solve", str(model), "--solver", "exact", "--tol", "1e-9", "--out", str(tmp_path / "t.alpha")])
        == 0
    )
    out = capsys.readouterr().out
    assert "exact converged" in out and "9 vectors, V(b0) = 19.371368" in out
    policy = read_alpha(tmp_path / "t.alpha", 2)
    assert len(policy) == 9
    assert main(["pomdp", "simulate", str(model), str(tmp_path / "t.alpha"), "--runs", "500", "--steps", "100"]) == 0
    captured = capsys.readouterr()
    assert "average discounted reward" in captured.out
    # 100 steps at γ = 0.95 leave up to 0.95^100 · 100 / 0.05 ≈ 11.8 uncounted: more than 1 % of V(b0), said
    assert "100 steps leave up to 11.84 of the discounted reward uncounted" in captured.err
    assert "--steps 181 would bound it below 1 %" in captured.err  # 0.95^181 · 2000 ≤ 0.19 < 0.95^180 · 2000
    assert main(["pomdp", "simulate", str(model), str(tmp_path / "t.alpha"), "--runs", "50", "--steps", "300"]) == 0
    assert "uncounted" not in capsys.readouterr().err  # 0.95^300 · 2000 ≈ 4e-4: nothing to say


def test_the_truncation_bound_of_a_simulation_horizon():
    from groundhog.pomdp_commands import truncation

    left, enough = truncation(0.999, 1.0, 250, 530.9)  # aloha-10max's case: most of the value is beyond 250 steps
    assert left == pytest.approx(0.999**250 * 1000) and enough is not None and 0.999**enough * 1000 <= 5.309
    assert truncation(0.95, 10.0, 1000, 19.37) == (pytest.approx(0.95**1000 * 200), None)
    assert truncation(1.0, 5.0, 10, 1.0) == (0.0, None)  # undiscounted: no bound to state


def test_the_upper_bound_of_a_finite_horizon_solve_is_the_mdps_value_over_that_horizon():
    """Also found (issue 27): bridge-repair at discount 1, horizon 5, got an "upper bound" of −22
    million below V(b0) — infinite-horizon sweeps of an undiscounted MDP with costs. Now the H-step
    MDP value bounds the H-step POMDP value, for any discount."""
    import dataclasses

    from policies.pomdp import mdp_upper_bound, solve_exact

    undiscounted = dataclasses.replace(tiger(), discount=1.0)
    b0 = undiscounted.start_belief()
    for horizon in (1, 3, 5):
        value = solve_exact(undiscounted, horizon=horizon).policy.value(b0)
        upper = float(b0 @ mdp_upper_bound(undiscounted, horizon=horizon))
        assert value <= upper + 1e-9 <= 10 * horizon + 1e-9, (horizon, value, upper)  # at most +10 a step
    # one step: the MDP knows where the tiger is and opens the other door (+10); listening costs 1
    assert float(b0 @ mdp_upper_bound(undiscounted, horizon=1)) == pytest.approx(10.0)


@pytest.mark.parametrize(("catch", "terminal"), [(0.0, [1]), (1.0, [])])
def test_an_absorbing_state_is_terminal_when_its_best_reward_is_zero(tmp_path, catch, terminal):
    """TagAvoid's shape: state 1 absorbs every action; moving there costs 1 and catching pays
    ``catch`` — terminal when that best reward is 0, not when staying still earns something."""
    from policies.pomdp.simulation import terminal_states
    from record.importers import read_pomdp

    text = (
        "discount: 0.95\nvalues: reward\nstates: 2\nactions: move catch\nobservations: 1\n"
        "T: move\n0 1\n0 1\nT: catch\n0 1\n0 1\nO: * : * : 0 1.0\n"
        f"R: move : * : * : * -1\nR: catch : 0 : * : * -1\nR: catch : 1 : * : * {catch}\n"
    )
    path = tmp_path / "absorbing.pomdp"
    path.write_text(text)
    assert np.flatnonzero(terminal_states(read_pomdp(path))).tolist() == terminal


def test_a_time_limit_stops_an_exact_solve_in_the_middle_of_an_epoch():
    """Also found (issue 27): --time-limit was checked between epochs only (4x3.95 ran past 600 s
    in one epoch, nothing written). Now a solve stops inside an epoch and returns the last whole one."""
    import time

    from policies.pomdp import solve_exact

    started = time.perf_counter()
    cut = solve_exact(tiger(), time_limit=0.0)
    assert not cut.converged and cut.epochs == 0 and len(cut.policy) == 1  # Γ0 = {0}: no whole epoch
    assert time.perf_counter() - started < 1.0
    some = solve_exact(tiger(), time_limit=0.3)
    full = solve_exact(tiger(), horizon=some.epochs)
    assert not some.converged and np.allclose(
        np.sort(some.policy.vectors, axis=0), np.sort(full.policy.vectors, axis=0)
    )


def test_pairwise_pruning_in_blocks_keeps_the_same_vectors(monkeypatch):
    import policies.pomdp.exact as exact

    rng = np.random.default_rng(7)
    vectors = rng.normal(size=(300, 4)).round(1)
    actions = rng.integers(3, size=300)
    whole = exact._pointwise(vectors, actions, 1e-9)
    monkeypatch.setattr(exact, "_BLOCK", 16)  # a few rows at a time
    blocked = exact._pointwise(vectors, actions, 1e-9)
    assert np.array_equal(whole[0], blocked[0]) and np.array_equal(whole[1], blocked[1])
    a = exact.AlphaVectorPolicy(vectors[:50], actions[:50])
    b = exact.AlphaVectorPolicy(vectors[:50][::-1] + 1e-10, actions[:50][::-1])
    assert exact._same(a, b, 1e-9) and not exact._same(a, exact.AlphaVectorPolicy(vectors[50:100], actions[:50]), 1e-9)


def test_perseus_can_start_from_the_blind_policies():
    """Also found (issue 27): on Tag the floor min R / (1 − γ) makes the first stages crawl; SARSOP
    starts from the blind policies' values — each action taken for ever — a lower bound too."""
    from policies.pomdp import blind_policies, solve_perseus

    model = tiger()
    blind = blind_policies(model)
    assert np.allclose(blind.vectors[0], -1.0 / (1 - model.discount))  # action 0, listening, for ever: −20
    floor = model.R.min() / (1 - model.discount)
    assert (blind.vectors.max(axis=0) >= floor).all()  # never below the floor
    a = solve_perseus(model, n_beliefs=300, seed=1, tol=1e-6, initial="floor")
    b = solve_perseus(model, n_beliefs=300, seed=1, tol=1e-6, initial="blind")
    b0 = model.start_belief()
    assert b.policy.value(b0) == pytest.approx(a.policy.value(b0), abs=1e-3) == pytest.approx(19.3713684, abs=1e-3)
    assert b.iterations < a.iterations  # fewer stages to the same value
    with pytest.raises(ValueError, match="initial must be 'floor' or 'blind'"):
        solve_perseus(model, n_beliefs=10, initial="zero")  # type: ignore[arg-type]


@settings(max_examples=40, deadline=None)
@given(pomdps(), st.integers(1, 4))
def test_the_fast_informed_bound_lies_between_the_h_step_optimum_and_the_mdps(model, horizon):
    """For any model and horizon: V*_H(b0) (exact) ≤ the H-step fast informed bound ≤ the H-step MDP
    value — and at b0 of every belief the FIB is below the MDP bound."""
    from policies.pomdp import informed_upper_bound, mdp_upper_bound

    b0 = model.start_belief()
    exact = solve_exact(model, horizon=horizon).policy.value(b0)
    Q = informed_upper_bound(model, horizon=horizon)
    assert Q is not None
    fib, mdp = float((b0 @ Q).max()), float(b0 @ mdp_upper_bound(model, horizon=horizon))
    slack = 1e-9 * (1 + abs(mdp))
    assert exact <= fib + slack and fib <= mdp + slack, (exact, fib, mdp)


def test_the_fast_informed_bound_equals_the_mdps_when_observations_reveal_the_state():
    rng = np.random.default_rng(5)
    S, A = 4, 3
    T = rng.dirichlet(np.ones(S), size=(A, S))
    O = np.repeat(np.eye(S)[None], A, axis=0)  # observation z = the state reached
    model = POMDP.from_arrays(T, O, rng.normal(0, 5, (A, S)), 0.9)
    from policies.pomdp import informed_upper_bound, mdp_upper_bound

    Q = informed_upper_bound(model, tol=1e-12)
    assert Q is not None
    np.testing.assert_allclose(Q.max(axis=1), mdp_upper_bound(model, tol=1e-12), rtol=0, atol=1e-8)


def test_tiger_is_bracketed_much_tighter_by_the_informed_bound(converged):
    """Tiger: the MDP bound (200: it never needs to listen) against the FIB (87.18) around the exact
    optimum 19.3713684; too large a model gets None (the MDP bound is all there is)."""
    from policies.pomdp import INFORMED_BOUND_WORK, informed_upper_bound, mdp_upper_bound

    m = tiger()
    Q = informed_upper_bound(m)
    assert Q is not None
    fib, mdp = float((B0 @ Q).max()), float(B0 @ mdp_upper_bound(m))
    optimum = converged.policy.value(B0)
    assert optimum == pytest.approx(19.3713684, abs=1e-6) and optimum < fib < 0.5 * mdp
    assert fib == pytest.approx(87.179487, abs=1e-5) and mdp == pytest.approx(200.0)
    S = int(np.sqrt(INFORMED_BOUND_WORK)) + 1  # a dense T of one action, one observation: S² entries
    big = POMDP.from_arrays(np.full((1, S, S), 1.0 / S), np.ones((1, S, 1)), np.zeros((1, S)), 0.9)
    assert informed_upper_bound(big) is None


def test_perseus_stops_once_the_start_value_reaches_its_target():
    """A target (an upper bound less a gap) ends the solve early, its value at b0 at least the target."""
    m = tiger()
    full = solve_perseus(m, n_beliefs=200, seed=1)
    early = solve_perseus(m, n_beliefs=200, seed=1, target=full.history[-1] - 1.0)
    assert early.reached and not early.converged and early.iterations < full.iterations
    assert early.history[-1] >= full.history[-1] - 1.0
    assert not full.reached


def test_pomdp_solve_gap_and_its_bound_in_the_log(tmp_path, capsys):
    import json

    from groundhog.cli import main

    model = data_dir() / "pomdp" / "tiger.95.pomdp"
    assert main(["pomdp", "solve", str(model), "--out", str(tmp_path / "t.alpha"), "--no-progress", "--gap", "70"]) == 0
    said = capsys.readouterr().out
    assert "stopped within the gap 70 of the upper bound" in said and "the fast informed bound" in said
    log = json.loads((tmp_path / "t.alpha.json").read_text())
    assert log["gap_reached"] and log["bounds_b0"]["upper_by"] == "informed"
    assert log["bounds_b0"]["upper"] - log["value_b0"] <= 70
    assert (
        main(["pomdp", "solve", str(model), "--out", str(tmp_path / "e.alpha"), "--method", "exact", "--gap", "1"]) == 2
    )


@settings(max_examples=200, deadline=None)
@given(
    weights=st.lists(st.one_of(st.just(0.0), st.floats(1e-6, 1.0)), min_size=1, max_size=12),
    seed=st.integers(0, 2**32 - 1),
)
def test_a_belief_walk_draws_what_generator_choice_draws(weights, seed):
    """The sampler's draw is ``rng.choice(n, p=p)``'s number, leaving the generator in its state."""
    from policies.pomdp.perseus import draw

    total = sum(weights)
    p = np.array(weights) / total if total > 0 else np.eye(len(weights))[0]
    ours, numpy = np.random.default_rng(seed), np.random.default_rng(seed)
    for _ in range(5):
        assert draw(ours, p) == int(numpy.choice(len(p), p=p))
    assert ours.random() == numpy.random()


def test_prepared_projection_matrices_give_the_same_solution_bit_for_bit(monkeypatch):
    """The dense models' per-(action, observation) matrices made once or anew each stage: the same
    products, so the same vectors (the traffic study's cached policies depend on it)."""
    import policies.pomdp.perseus as perseus
    from policies.traffic import traffic_pomdp

    for model in (tiger(), traffic_pomdp("T2", "O1", c_max=2)):
        prepared = solve_perseus(model, n_beliefs=200, seed=1, tol=1e-4)
        monkeypatch.setattr(perseus, "DENSE_PREPARED", 0)
        anew = solve_perseus(model, n_beliefs=200, seed=1, tol=1e-4)
        monkeypatch.undo()
        assert prepared.iterations == anew.iterations
        assert prepared.policy.vectors.tobytes() == anew.policy.vectors.tobytes()
        assert prepared.policy.actions.tolist() == anew.policy.actions.tolist()


def test_a_growing_belief_set_goes_on_from_the_vectors_of_the_last():
    """``grow_perseus`` doubles its belief set each time one converges and starts the next from the
    vectors found: V(b0) never falls, stays below the fast informed bound, and the stages add up."""
    from policies.pomdp import grow_perseus, informed_upper_bound, sample_beliefs
    from policies.traffic import traffic_pomdp

    model = traffic_pomdp("T2", "O1", c_max=2)
    b0 = model.start_belief()
    told: list[int] = []
    grown = grow_perseus(
        model, n_beliefs=40, max_beliefs=320, seed=1, tol=1e-4, progress=lambda i, k, v: told.append(i)
    )
    sizes = [r[0] for r in grown.rounds]
    values = [r[2] for r in grown.rounds]
    assert len(sizes) == 4 and sizes == sorted(set(sizes))  # 40, 80, 160, 320 asked: each set larger
    assert all(r[4] for r in grown.rounds) and grown.converged and not grown.reached
    assert values == sorted(values) and values[-1] == grown.history[-1] == grown.policy.value(b0)
    assert grown.history == sorted(grown.history)  # b0 is in every set: its value never falls
    assert grown.iterations == sum(r[1] for r in grown.rounds) == len(grown.history)
    assert told == list(range(1, grown.iterations + 1))  # stages counted over every set
    Q = informed_upper_bound(model)
    assert Q is not None and grown.policy.value(b0) <= float((b0 @ Q).max()) + 1e-9
    walks = sample_beliefs(model, 40, np.random.default_rng(1))
    first = solve_perseus(model, beliefs=walks, seed=1, tol=1e-4)
    assert first.history[-1] == values[0] and first.iterations == grown.rounds[0][1]  # a plain solve of that set

    once = grow_perseus(model, n_beliefs=40, seed=1, time_limit=1e-9)  # out of time after one stage
    assert len(once.rounds) == 1 and once.iterations == 1 and not once.converged
    with pytest.raises(ValueError, match="n_beliefs <= max_beliefs"):
        grow_perseus(model, n_beliefs=50, max_beliefs=10)


def test_a_growing_set_stops_where_the_walks_find_no_new_beliefs():
    """Tiger's walks reach a few hundred beliefs at most: asking for more grows nothing more."""
    from policies.pomdp import grow_perseus

    model = tiger()
    grown = grow_perseus(model, n_beliefs=200, max_beliefs=100_000, seed=1, tol=1e-6)
    assert grown.converged and grown.rounds[-1][0] < 100_000
    assert grown.policy.value(model.start_belief()) == pytest.approx(19.3713684, abs=1e-3)


def test_pomdp_solve_grow_writes_its_rounds_to_the_log(tmp_path, capsys):
    import json

    from groundhog.cli import main

    model = data_dir() / "pomdp" / "tiger.95.pomdp"
    out = tmp_path / "g.alpha"
    argv = ["pomdp", "solve", str(model), "--out", str(out), "--no-progress", "--beliefs", "20", "--grow"]
    assert main([*argv, "--max-beliefs", "80"]) == 0
    said = capsys.readouterr().out
    assert "grew its belief set to" in said and "belief sets from 20" in said
    log = json.loads((tmp_path / "g.alpha.json").read_text())
    assert log["settings"]["grow"] and log["settings"]["max_beliefs"] == 80
    assert [r["converged"] for r in log["rounds"]] == [True] * len(log["rounds"]) and len(log["rounds"]) >= 2
    assert log["iterations"] == sum(r["stages"] for r in log["rounds"])
    assert main([*argv, "--method", "exact"]) == 2
    assert main([*argv, "--max-beliefs", "10"]) == 2
    assert "--grow goes with --method perseus" in capsys.readouterr().err


def test_the_informed_bound_is_the_same_from_its_dense_and_its_sparse_table(monkeypatch):
    """Small models keep the bound's table dense (no scipy.sparse to import for a small solve)."""
    import policies.pomdp.bounds as bounds
    from policies.pomdp import informed_upper_bound
    from policies.traffic import traffic_pomdp

    for model in (tiger(), traffic_pomdp("T2", "O1", c_max=2)):
        dense = informed_upper_bound(model)
        monkeypatch.setattr(bounds, "DENSE_INFORMED", 0)
        sparse = informed_upper_bound(model)
        monkeypatch.undo()
        assert dense is not None and sparse is not None
        assert np.allclose(dense, sparse, rtol=0, atol=1e-12 * (1 + np.abs(sparse).max()))


def test_pomdp_solve_of_a_small_model_does_not_import_scipy_sparse(tmp_path):
    """Its 0.1–0.3 s import was half of `pomdp solve`'s start-up on Tiger."""
    import subprocess
    import sys

    model = data_dir() / "pomdp" / "tiger.95.pomdp"
    script = (
        "import sys\nfrom groundhog.cli import main\n"
        f"code = main(['pomdp', 'solve', {str(model)!r}, '--out', {str(tmp_path / 't.alpha')!r}, '--no-progress'])\n"
        "assert code == 0, code\nassert 'scipy.sparse' not in sys.modules, 'scipy.sparse imported'\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
