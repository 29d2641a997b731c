"""Transition model A, the true grab probabilities and the reward table (spec §2.1, §2.7, §2.11)."""

from __future__ import annotations

import numpy as np
import pytest

from policies import Action
from record.config import parse_map
from record.episode import BatteryDiedEvent, DeliveryEvent, GrabEvent
from record.worlds import FullMapWorld, true_grab_probability
from tests.conftest import MAPS


def world(name="5x5-t0", *, heading=1, seed=0, fallthrough=0):
    grid = parse_map((MAPS / f"{name}.txt").read_text())
    return FullMapWorld(
        grid,
        battery_size=10,
        headings=[heading],
        rng=np.random.default_rng(seed),
        reward_fallthrough=fallthrough,
    )


@pytest.mark.parametrize(
    ("robot", "food", "p"),
    [
        (1, 1, 0.9),
        (1, 2, 0.5),
        (2, 1, 0.5),
        (1, 3, 0.1),
        (1, 7, 0.1),
        (1, 4, 0.0),
        (1, 5, 0.0),
        (1, 6, 0.0),
        (8, 1, 0.5),
        (1, 8, 0.5),
        (5, 1, 0.0),
        (3, 1, 0.1),
    ],
)
def test_true_grab_probability_table(robot, food, p):
    assert true_grab_probability(robot, food) == p


def place(w, x, y, *, battery=9, has_food=False):
    r = w.robots[0]
    r.x, r.y, r.battery, r.has_food = x, y, battery, has_food


def test_moves_off_the_map_do_not_move_but_cost():
    w = world()
    events: list = []
    assert w.apply(0, Action.MOVE_W, 0, events) == -1
    r = w.robots[0]
    assert (r.x, r.y) == (0, 0)
    assert r.battery == 9  # no displacement, no battery cost (model A)
    assert w.apply(0, Action.MOVE_SE, 0, events) == -1  # leaves the map in y only: no move at all
    assert (r.x, r.y) == (0, 0)


def test_battery_drops_only_on_real_displacement_and_refills_on_home():
    w = world()
    place(w, 2, 2, battery=5)
    events: list = []
    w.apply(0, Action.MOVE_N, 0, events)
    assert w.robots[0].battery == 4
    assert w.apply(0, Action.STAY, 0, events) == 0
    assert w.robots[0].battery == 4  # STAY elsewhere costs nothing
    place(w, 2, 1, battery=3)
    w.apply(0, Action.MOVE_SW, 0, events)  # arrive home at (1, 0)
    assert w.robots[0].battery == 9


def test_battery_death_is_charged_once():
    w = world()
    place(w, 3, 3, battery=1)
    events: list = []
    assert w.apply(0, Action.MOVE_N, 5, events) == -1000
    assert events == [BatteryDiedEvent(step=5, agent=0, x=3, y=4)]
    assert w.apply(0, Action.MOVE_N, 6, events) == 0  # already dead: no move, no reward
    assert (w.robots[0].x, w.robots[0].y) == (3, 4)
    assert w.apply(0, Action.GRAB, 6, events) == 0


def test_grab_success_rate_follows_the_heading_difference():
    """Under T1^t the north-west food heads N: a robot heading E grabs it 10 % of the time."""
    successes = 0
    for seed in range(2000):
        w = world("5x5-t1", seed=seed)
        place(w, 0, 3)
        successes += w.apply(0, Action.GRAB, 0, []) == 20
    assert successes / 2000 == pytest.approx(0.1, abs=0.02)


def test_grab_and_drop_rewards_and_events():
    w = world()
    place(w, 4, 4)
    events: list = []
    rewards = [w.apply(0, Action.GRAB, t, events) for t in range(5)]
    assert 20 in rewards  # 0.9 success; five tries practically always succeed
    first = rewards.index(20)
    assert all(r == -20 for r in rewards[:first])
    assert all(r == 0 for r in rewards[first + 1 :])  # GRAB while carrying: fall-through 0
    assert w.food_mask == 0b011111  # food index 5 at (4, 4) is gone
    assert isinstance(events[first], GrabEvent) and events[first].success
    place(w, 1, 0, has_food=True)
    assert w.apply(0, Action.DROP, 9, events) == 100
    assert events[-1] == DeliveryEvent(step=9, agent=0, x=1, y=0)
    assert w.apply(0, Action.DROP, 10, events) == 0


def test_grab_on_empty_cell_fails_and_april_fallthrough_applies():
    w = world(fallthrough=-10000)
    place(w, 2, 2)
    events: list = []
    assert w.apply(0, Action.GRAB, 0, events) == -20
    assert events[0].food_heading is None and not events[0].success
    assert w.apply(0, Action.DROP, 0, events) == -10000  # DROP without food, April-2022 rule


def test_heading_must_be_valid():
    grid = parse_map((MAPS / "5x5-t0.txt").read_text())
    with pytest.raises(ValueError, match=r"headings must be 1\.\.8"):
        FullMapWorld(grid, battery_size=10, headings=[9], rng=np.random.default_rng(0))
