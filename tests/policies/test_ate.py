"""The AT&E search FSM on hand-built situations (spec foraging.md §3.1, §3.5)."""

from __future__ import annotations

import msgspec
import numpy as np
import pytest

from policies import Action
from policies.swarm import (
    NO_MEMORY,
    ApproachMPM,
    ATEOptions,
    ATESearch,
    Entry,
    EntryKind,
    Heard,
    PerceivedRobot,
    SearchMPM,
    SharedMemory,
    SwarmKnowledge,
    SwarmObservation,
    SwarmTask,
    avoid,
    blocked_directions,
)
from policies.swarm.avoidance import _leaky

K = SwarmKnowledge(
    width=25,
    height=25,
    home_cells=((11, 5), (12, 5), (13, 5), (11, 6), (12, 6), (13, 6), (11, 7), (12, 7), (13, 7)),
    home_pos=(12, 6),
    init_pos=(11, 8),
    perception_range=2,
    battery_size=50,
    personality=16,
)


def robot(listen=True, seed=0, **options):
    p = ATESearch(K, ATEOptions(listen=listen, **options))
    p.reset(rng=np.random.default_rng(seed))
    return p


def obs(x=11, y=8, *, has_food=False, battery=49, entries=()):
    return SwarmObservation(x, y, has_food, battery, tuple(entries))


HEARD = SharedMemory(4, 15, -1, -1, 7)


def neighbour(rid, *, personality=16, has_food=True, memory=HEARD, dx=1, dy=0):
    return [
        Entry(dx, dy, EntryKind.ROBOT, PerceivedRobot(rid, personality, has_food, 30, memory, False)),
        Entry(dx, dy, EntryKind.OBSTACLE),
    ]


def test_leaky_avoidance_distribution():
    """One blocked direction keeps 1/64 of the mass, every other gets 9/64 (§3.1)."""
    p = _leaky([3])
    assert p[2] == pytest.approx(1 / 64) and all(v == pytest.approx(9 / 64) for i, v in enumerate(p) if i != 2)
    assert sum(_leaky([3, 3, 5])) == pytest.approx(1.0)


def test_blocked_directions_follow_submap_order_with_duplicates():
    entries = [*neighbour(2, dx=1, dy=0), Entry(0, 1, EntryKind.OBSTACLE), Entry(2, 2, EntryKind.OBSTACLE)]
    assert blocked_directions(entries) == [1, 1, 3]
    rng = np.random.default_rng(0)
    assert avoid(Action.MOVE_N, [1, 1], rng) == Action.MOVE_N  # not blocked: unchanged
    assert avoid(Action.STAY, [1], rng) == Action.STAY
    assert avoid(Action.MOVE_E, list(range(1, 9)), rng, mode="bug") in range(1, 9)
    assert avoid(Action.MOVE_E, [1, 2], rng, mode="bug") == Action.MOVE_E  # the routine as written
    assert avoid(Action.MOVE_E, [1], rng, mode="bug-fixed") == Action.MOVE_SE  # clockwise from E
    assert avoid(Action.MOVE_E, [1], rng, mode="clean") != Action.MOVE_E


def test_listens_only_to_same_personality_carrying_food_once_per_trip():
    p = robot()
    entries = neighbour(2) + neighbour(3, personality=17, dx=-1) + neighbour(4, has_food=False, dx=0, dy=1)
    d = p.act(obs(entries=entries))
    heard = [n for n in d.notes if isinstance(n, Heard)]
    assert [h.speaker for h in heard] == [2] and p.use_local_influence
    changed = neighbour(2, memory=SharedMemory(9, 9, -1, -1, 2))
    d = p.act(obs(entries=changed))
    assert not [n for n in d.notes if isinstance(n, Heard)]  # one snapshot per robot per trip home
    assert p.heard[2] == SharedMemory(4, 15, -1, -1, 7)
    p.act(obs(battery=10))  # low battery: GO_HOME clears what was heard
    assert p.heard == {} and not p.use_local_influence


def test_baseline_never_listens():
    p = robot(listen=False)
    p.act(obs(entries=neighbour(2)))
    assert p.heard == {} and not p.use_local_influence


def test_theta_g_divides_around_successes_and_ignores_coordinate_zero():
    p = robot()
    base = 1 / 625
    p.memory = SharedMemory(5, 10, -1, -1, -1)
    g, w = p._weights(obs(x=20, y=20))
    assert g[5, 10] == pytest.approx(base / 2)  # |0 − 1| + 1 = 2 at the success cell
    assert g[6, 10] == pytest.approx(base)  # ring at distance 1: factor 1 (the peak)
    assert g[8, 10] == pytest.approx(base / 3)  # distance 3: factor 3
    assert w[20, 17] == pytest.approx(g[20, 17] / 3)  # search weight: divided by the distance to the robot
    p.memory = SharedMemory(0, 10, -1, -1, -1)  # x = 0 counts as unset (the "> 0" test)
    g, _ = p._weights(obs(x=20, y=20))
    assert np.allclose(g, base)
    p.memory = SharedMemory(-1, -1, 5, 10, -1)
    g, _ = p._weights(obs(x=20, y=20))
    assert g[5, 10] == pytest.approx(base * 2) and g[9, 10] == pytest.approx(base * 4)


def test_search_goal_lies_outside_the_perception_range():
    for seed in range(30):
        p = robot(seed=seed)
        d = p.act(obs())
        assert p.task is SwarmTask.SEARCH and p.goal is not None
        assert max(abs(p.goal[0] - 11), abs(p.goal[1] - 8)) > K.perception_range
        assert 1 <= d.action <= 8


def test_search_mpm_after_five_empty_goals_clears_own_memory():
    p = robot()
    p.memory = SharedMemory(5, 10, 7, 12, 3)
    for n in range(1, 6):
        p.act(obs())
        gx, gy = p.goal
        d = p.act(obs(x=gx, y=gy))
        if n < 5:
            assert p.memory.last_success_x == 5
    assert any(isinstance(x, SearchMPM) and x.empty_goals == 5 for x in d.notes)
    assert p.memory == SharedMemory(-1, -1, -1, -1, 3)  # θ_A is kept
    assert p.failed_searches == 0


def test_theta_a_is_resampled_after_a_failed_grab_and_kept_after_success():
    food = [Entry(1, 1, EntryKind.FOOD, 1)]
    p = robot(seed=3)
    p.act(obs(entries=food))  # food visible: approach; θ_A drawn
    direction = p.memory.last_approach_dir
    assert 1 <= direction <= 8 and p.task is SwarmTask.APPROACH
    # fail a grab on the target
    p.target, p.approach_cell, p.reached = (12, 9), (13, 9), True
    assert p.act(obs(x=12, y=9, entries=[Entry(0, 0, EntryKind.FOOD, 1)])).action == Action.GRAB
    d = p.act(obs(x=12, y=9))
    assert any(isinstance(n, ApproachMPM) for n in d.notes)
    assert p.memory.last_approach_dir == -1 and (p.memory.last_failure_x, p.memory.last_failure_y) == (12, 9)
    assert (12, 9) in p.failed_food
    # a success keeps θ_A and records the success cell, going home
    q = robot(seed=4)
    q.memory = SharedMemory(-1, -1, -1, -1, 6)
    q.task = SwarmTask.CONFIRM_COLLECT
    d = q.act(obs(x=3, y=16, has_food=True))
    assert q.memory == SharedMemory(3, 16, -1, -1, 6) and d.task == "GO_HOME"


def test_goes_home_below_half_battery_and_drops_there():
    p = robot()
    d = p.act(obs(battery=24))
    assert d.task == "GO_HOME" and d.action == Action.MOVE_SE  # toward home_pos (12, 6)
    d = p.act(obs(x=12, y=7, has_food=True, battery=24))
    assert d.action == Action.DROP and p.task is SwarmTask.GO_TO_INIT
    q = robot(after_drop="search")
    q.task = SwarmTask.GO_HOME
    q.act(obs(x=12, y=7))
    assert q.task is SwarmTask.SEARCH


def test_memory_is_shared_through_the_decision():
    p = robot()
    p.memory = msgspec.structs.replace(NO_MEMORY, last_success_x=3)
    assert p.act(obs()).memory == p.memory


def test_options_are_validated():
    with pytest.raises(ValueError, match="avoidance must be one of"):
        ATEOptions(avoidance="magic")
