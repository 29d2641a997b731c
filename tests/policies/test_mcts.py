"""MCTS / UCT (Alg. 3.3–3.5) on the 5x5 full-map MDP: agreement with value iteration and UCT's invariants."""

from __future__ import annotations

import numpy as np
import pytest

from policies.fullmap import MCTS, FullMapMDP, MCTSSettings, TabularModel, grab_model, value_iteration
from record.config import load_study
from tests.conftest import STUDIES


@pytest.fixture(scope="module")
def setup(knowledge_5x5):
    mdp = FullMapMDP(knowledge_5x5, grab_model("T0"))
    sol = value_iteration(mdp)
    x, y = knowledge_5x5.init_pos
    s0 = mdp.index(x, y, False, knowledge_5x5.battery_size - 1, mdp.num_masks - 1)
    return mdp, sol, TabularModel(mdp), s0


def test_mcts_picks_the_value_iteration_action_at_the_start(setup):
    _mdp, sol, model, s0 = setup
    q = sol.Q[s0]
    best = set(np.flatnonzero(q >= q.max() - 1e-9).tolist())
    assert best == {2, 3}  # MOVE_NE and MOVE_N tie in value iteration (it plays the higher index)
    settings = MCTSSettings(iterations=500, depth=3, exploration=30.0, leaf="value-iteration")
    hits = sum(
        MCTS(model, settings, np.random.default_rng(seed), values=sol.V).search(s0) in best for seed in range(40)
    )
    assert hits >= 38  # ≥ 95 % of seeds


def test_every_action_is_tried_first_and_visits_add_up(setup):
    _mdp, _sol, model, s0 = setup
    actions = model.actions(s0)
    m = MCTS(model, MCTSSettings(iterations=len(actions)), np.random.default_rng(0))
    m.search(s0)
    assert sorted(m.root.n) == sorted(actions) and set(m.root.n.values()) == {1}
    m = MCTS(model, MCTSSettings(iterations=300), np.random.default_rng(0))
    m.search(s0)
    assert sum(m.root.n.values()) == m.root.visits == 300


def test_exploration_constant_extremes(setup):
    _mdp, _sol, model, s0 = setup
    wide = MCTS(model, MCTSSettings(iterations=2000, exploration=1e6), np.random.default_rng(1))
    wide.search(s0)
    counts = np.array(list(wide.root.n.values()))
    assert counts.max() <= 1.5 * counts.min()  # a huge C visits almost uniformly
    greedy = MCTS(model, MCTSSettings(iterations=2000, exploration=0.0), np.random.default_rng(1))
    greedy.search(s0)
    assert max(greedy.root.n.values()) > 1000  # C = 0 exploits after the first sweep


def test_same_seed_same_tree_and_re_rooting(setup):
    _mdp, _sol, model, s0 = setup
    runs = []
    for _ in range(2):
        m = MCTS(model, MCTSSettings(iterations=400), np.random.default_rng(7))
        runs.append((m.search(s0), dict(m.root.n), dict(m.root.q)))
    assert runs[0] == runs[1]
    a = runs[0][0]
    (key, child), *_ = sorted(((k, c) for k, c in m.root.children.items() if k[0] == a), key=lambda kc: -kc[1].visits)
    visits, n = child.visits, dict(child.n)
    m.advance(*key)
    assert m.root == child and m.root.visits == visits and m.root.n == n
    m.search(key[1])
    assert m.root.visits == visits + 400  # the kept subtree grows on
    m.advance(a, -1)  # an outcome the tree never saw: start afresh
    assert m.root is None


def test_simulations_never_exceed_the_depth(setup):
    _mdp, _sol, model, s0 = setup
    for depth in (1, 3, 6):
        m = MCTS(model, MCTSSettings(iterations=300, depth=depth), np.random.default_rng(0))
        m.search(s0)
        assert m.deepest == depth  # some simulation goes all the way, none further


def test_rollout_policies_and_final_choices_are_deterministic_per_seed(setup):
    _mdp, sol, model, s0 = setup
    for rollout in ("random", "safe-random", "fsm"):
        for final in ("mean", "visits"):
            settings = MCTSSettings(iterations=150, depth=8, rollout=rollout, final=final)
            runs = []
            for _ in range(2):
                m = MCTS(model, settings, np.random.default_rng(3), values=sol.V)
                runs.append((m.search(s0), m.root.n, m.root.q))
            assert runs[0] == runs[1]
            a, n, q = runs[0]
            key = (n[a], q[a] / n[a]) if final == "visits" else (q[a] / n[a], n[a])
            assert all(key >= ((n[b], q[b] / n[b]) if final == "visits" else (q[b] / n[b], n[b])) for b in n)


def test_a_long_search_grows_its_tree_and_stream(setup):
    _mdp, _sol, model, s0 = setup
    m = MCTS(model, MCTSSettings(iterations=5000, depth=12, rollout="fsm"), np.random.default_rng(5))
    m.search(s0)
    assert m.root.visits == 5000 and len(m.root.children) > 1


def test_the_single_robot_study_has_an_mcts_arm():
    study = load_study(STUDIES / "single-fsm-vs-mdp.toml")
    arms = [a for a in study.arms if a.group == "mcts"]
    assert len(arms) == 3 and arms[0].scenario.policy.leaf == "value-iteration"
    assert any(c.methods == ("mcts",) or list(c.methods) == ["mcts"] for c in study.comparisons)
