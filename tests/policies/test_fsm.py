"""The April-2022 FSM baseline (spec foraging.md §3.2) on hand-built situations."""

from __future__ import annotations

import numpy as np
import pytest

from policies import Action, Decision, FullMapObservation
from policies.fullmap import ForagingFSM


def obs(x=0, y=0, has_food=False, battery=9, mask=0b111111):
    return FullMapObservation(x, y, has_food, battery, mask)


def make(knowledge, seed=0, selection="weighted"):
    fsm = ForagingFSM(knowledge, selection=selection)
    fsm.reset(rng=np.random.default_rng(seed))
    return fsm


def test_first_action_approaches_a_sampled_target(knowledge_5x5):
    d = make(knowledge_5x5).act(obs())
    assert isinstance(d, Decision)
    assert d.task == "APPROACH"
    assert d.action in (Action.MOVE_N, Action.MOVE_NE, Action.MOVE_E)


def test_weights_are_inverse_distance_plus_one(knowledge_5x5):
    """Target frequencies follow 1/(d+1): from (0,2) food (0,3) at d=1 is drawn with weight 1/2."""
    cells = knowledge_5x5.food_cells
    counts = np.zeros(len(cells))
    for seed in range(3000):
        fsm = make(knowledge_5x5, seed)
        fsm.act(obs(x=0, y=2))
        counts[fsm._target] += 1
    d = np.array([max(abs(cx - 0), abs(cy - 2)) for cx, cy in cells])
    w = 1.0 / (d + 1)
    expected = w / w.sum()
    assert np.allclose(counts / counts.sum(), expected, atol=0.03)


def test_grab_on_target_then_a_single_failure_reselects(knowledge_5x5):
    """CONFIRM_COLLECT increments twice in one step: one failed grab triggers re-selection (§9 B10)."""
    fsm = make(knowledge_5x5, selection="nearest")
    assert fsm.act(obs(x=0, y=3)).action == Action.GRAB  # nearest food is (0,3), we stand on it
    d = fsm.act(obs(x=0, y=3))  # the grab failed: same state, no food
    assert fsm._failed == 0  # reset by SELECT_TARGET after the double increment
    assert d.action == Action.GRAB and d.task == "APPROACH"  # nearest is still (0,3)


def test_success_goes_home_in_the_same_step(knowledge_5x5):
    fsm = make(knowledge_5x5, selection="nearest")
    fsm.act(obs(x=0, y=3))
    d = fsm.act(obs(x=0, y=3, has_food=True, mask=0b111110))
    assert d.task == "GO_HOME" and d.action == Action.MOVE_SE


def test_low_battery_goes_home_and_drops(knowledge_5x5):
    fsm = make(knowledge_5x5)
    fsm.act(obs())
    d = fsm.act(obs(x=2, y=2, battery=4))  # below battery_size // 2 = 5
    assert d.task == "GO_HOME" and d.action == Action.MOVE_SW
    d = fsm.act(obs(x=1, y=0, has_food=True, battery=9))
    assert d.action == Action.DROP


def test_no_food_left_returns_to_start_and_stays(knowledge_5x5):
    fsm = make(knowledge_5x5)
    d = fsm.act(obs(x=2, y=2, mask=0))
    assert d.task == "GO_TO_INIT" and d.action == Action.MOVE_SW
    assert fsm.act(obs(x=2, y=2, battery=1, mask=0)).action == Action.STAY


def test_act_before_reset_is_an_error(knowledge_5x5):
    with pytest.raises(RuntimeError, match="reset"):
        ForagingFSM(knowledge_5x5).act(obs())


def test_unknown_selection_rejected(knowledge_5x5):
    with pytest.raises(ValueError, match="selection must be one of"):
        ForagingFSM(knowledge_5x5, selection="random")
