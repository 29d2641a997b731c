"""Transition model B, perception, food pushing and heading changes (spec foraging.md §2.5–2.9)."""

from __future__ import annotations

import numpy as np
import pytest

from policies import Action
from policies.swarm import EntryKind
from record.config import parse_map
from record.episode import BatteryDiedEvent, FoodPushedEvent, HeadingChangedEvent
from record.worlds.swarm import PUSH_PROBABILITY, SwarmRules, heading_after_change, heading_of
from record.worlds.swarm_world import SwarmWorld

# 7x5 test map: home at (3,0); food heading E at (2,2) and (5,2); robots a (0,0), b (1,0).
MAP = """\
.......
.......
..1..1.
.......
ab.H...
"""


def world(text=MAP, *, headings=None, pr=1, seed=0, **kw):
    grid = parse_map(text)
    n = len(grid.robots)
    kw.setdefault("heading_change_times", ())
    kw["heading_change_times"] = tuple(kw["heading_change_times"])
    rules = SwarmRules(battery_size=10, perception_range=pr, **kw)
    rng = np.random.default_rng(seed)
    return SwarmWorld(grid, rules, personalities=[16] * n, headings=headings or [1] * n, rng=rng)


def place(w, i, x, y, *, battery=9, has_food=False):
    r = w.robots[i]
    del w.occupied[(r.x, r.y)]
    r.x, r.y, r.battery, r.has_food = x, y, battery, has_food
    w.occupied[(x, y)] = i


def test_perception_lists_cells_x_major_with_robots_twice_and_outside_as_obstacle():
    w = world()
    entries = w.observe(0).entries  # robot 0 at (0,0), radius 1
    kinds = [(e.dx, e.dy, e.kind) for e in entries]
    assert kinds == [
        (-1, -1, EntryKind.OBSTACLE),
        (-1, 0, EntryKind.OBSTACLE),
        (-1, 1, EntryKind.OBSTACLE),
        (0, -1, EntryKind.OBSTACLE),
        (1, -1, EntryKind.OBSTACLE),
        (1, 0, EntryKind.ROBOT),
        (1, 0, EntryKind.OBSTACLE),
    ]
    robot = entries[5].value
    assert robot.id == 1 and robot.personality == 16 and not robot.virtual


def test_clipped_perception_omits_outside_cells():
    entries = world(out_of_map="omit").observe(0).entries
    assert [(e.dx, e.dy, e.kind) for e in entries] == [(1, 0, EntryKind.ROBOT), (1, 0, EntryKind.OBSTACLE)]


def test_food_and_home_entries_and_own_cell():
    w = world(pr=2)
    place(w, 0, 2, 2)
    obs = w.observe(0)
    assert any(e.kind is EntryKind.FOOD and (e.dx, e.dy) == (0, 0) and e.value == 1 for e in obs.entries)
    assert any(e.kind is EntryKind.HOME and (e.dx, e.dy) == (1, -2) for e in obs.entries)
    assert not any(e.kind is EntryKind.ROBOT and (e.dx, e.dy) == (0, 0) for e in obs.entries)


def test_moves_into_robots_are_refused_but_cost_battery():
    w = world()
    assert w.apply(0, Action.MOVE_E, 0, []) == -1
    assert (w.robots[0].x, w.robots[0].y) == (0, 0) and w.robots[0].battery == 8
    assert w.apply(0, Action.MOVE_W, 0, []) == -1  # off the map: no move, still costs
    assert w.robots[0].battery == 7


def test_battery_is_decided_by_the_cell_before_the_move():
    w = world()
    place(w, 0, 3, 0, battery=4)  # on home
    w.apply(0, Action.MOVE_N, 0, [])
    assert w.robots[0].battery == 9  # leaving home: refilled, nothing charged
    place(w, 0, 3, 1, battery=1)
    events: list = []
    assert w.apply(0, Action.MOVE_S, 3, events) == -1000  # arrives home with 1 → 0
    assert events == [BatteryDiedEvent(step=3, agent=0, x=3, y=0)]
    assert w.apply(0, Action.STAY, 4, []) == 0 and w.robots[0].battery == 9  # revived on its next turn
    place(w, 0, 5, 4, battery=1)
    w.apply(0, Action.MOVE_N, 5, [])
    assert w.apply(0, Action.MOVE_S, 6, []) == 0  # dead outside home: cannot move, no reward
    assert (w.robots[0].x, w.robots[0].y, w.robots[0].battery) == (5, 4, 0)


def test_the_robots_battery_rule_is_decided_by_the_cell_after_the_move():
    """``battery_rule = "after-move"`` (the real robot's interface): arriving home refills at once —
    no death on the doorstep — and leaving home costs one."""
    w = world(battery_rule="after-move")
    place(w, 0, 3, 0, battery=4)  # on home
    w.apply(0, Action.MOVE_N, 0, [])
    assert w.robots[0].battery == 3  # leaving home: charged, not refilled
    place(w, 0, 3, 1, battery=1)
    events: list = []
    assert w.apply(0, Action.MOVE_S, 3, events) == -1 and not events  # arrives home with 1: refilled
    assert w.robots[0].battery == 9
    place(w, 0, 5, 4, battery=1)
    assert w.apply(0, Action.MOVE_N, 5, []) == -1000  # dies away from home, as in the simulator
    assert w.apply(0, Action.STAY, 6, []) == 0 and w.robots[0].battery == 0


def test_a_later_scenario_key_at_its_default_leaves_the_scenario_text_as_it_was():
    """Keys added after episodes were first recorded (``battery_rule``) are written only when set, so
    the scenario.toml — and the sha256 resuming compares — of every earlier scenario is unchanged."""
    import msgspec

    from record.config import load_study
    from record.config.scenario import scenario_toml
    from tests.conftest import STUDIES

    arm = load_study(STUDIES / "air-hockey-sim.toml").arm("baseline-air")
    assert "battery_rule" not in arm.scenario_toml
    robot = load_study(STUDIES / "air-hockey-sim.toml").arm("baseline-robot").scenario
    assert 'battery_rule = "after-move"' in scenario_toml(robot)
    assert msgspec.toml.decode(scenario_toml(robot), type=type(robot)) == robot


def test_stay_grab_and_drop_cost_no_battery():
    w = world()
    place(w, 0, 4, 3, battery=5)
    for a in (Action.STAY, Action.GRAB, Action.DROP):
        w.apply(0, a, 0, [])
    assert w.robots[0].battery == 5


def test_grab_on_empty_cell_fails_and_drop_needs_home():
    w = world()
    place(w, 0, 4, 3)
    assert w.apply(0, Action.GRAB, 0, []) == -20
    place(w, 0, 4, 3, has_food=True)
    assert w.apply(0, Action.DROP, 0, []) == 0 and w.robots[0].has_food
    place(w, 0, 3, 0, has_food=True)
    assert w.apply(0, Action.DROP, 0, []) == 100 and not w.robots[0].has_food and w.delivered == 1


@pytest.mark.parametrize("heading", [1, 3, 5, 7])
@pytest.mark.parametrize("direction", [1, 2, 3, 4, 5, 6, 7, 8])
def test_push_probability_depends_on_move_direction_relative_to_heading(heading, direction):
    """A robot moving onto food pushes it with P[(d − h) mod 8] (checked over 400 seeds)."""
    from policies import DELTAS

    dx, dy = DELTAS[direction]
    pushes = 0
    trials = 400
    for seed in range(trials):
        w = world(".......\n.......\n.......\n.......\n.....ab\n", headings=[heading, 1], pr=1, seed=seed)
        place(w, 1, 6, 4)
        place(w, 0, 3 - dx, 2 - dy)
        w.food[(3, 2)] = 1
        events: list = []
        w.apply(0, direction, 0, events)
        assert (w.robots[0].x, w.robots[0].y) == (3, 2)
        pushes += any(isinstance(e, FoodPushedEvent) for e in events)
    expected = PUSH_PROBABILITY[(direction - heading) % 8]
    assert pushes / trials == pytest.approx(expected, abs=0.08)


def test_push_is_blocked_by_home_food_robots_and_the_edge():
    for blocker in ("home", "food", "robot", "edge"):
        text = ".......\n.......\n.......\n.......\n.....ab\n"
        w = world(text, headings=[2, 1], pr=1, seed=1)  # heading NE, moving E: k = 7 → never; use N
        w.robots[0].heading = 3  # moving E with heading N: k = (1 − 3) mod 8 = 6 → always pushes
        place(w, 1, 6, 4)
        fx, fy = (5, 2) if blocker != "edge" else (6, 2)
        place(w, 0, fx - 1, fy)
        w.food[(fx, fy)] = 1
        beyond = (fx + 1, fy)
        if blocker == "home":
            w.home = w.home | {beyond}
        elif blocker == "food":
            w.food[beyond] = 1
        elif blocker == "robot":
            place(w, 1, *beyond)
        events: list = []
        w.apply(0, Action.MOVE_E, 0, events)
        assert not any(isinstance(e, FoodPushedEvent) for e in events), blocker
        assert (fx, fy) in w.food


def test_heading_changes_turn_90_degrees_with_wrap():
    assert [heading_after_change(h) for h in (1, 3, 5, 7, 8)] == [3, 5, 7, 1, 2]
    assert [heading_after_change(h, "plus4") for h in (1, 3, 5, 7)] == [5, 7, 1, 1]
    w = world(heading_change_times=[150])
    events: list = []
    w.begin_turn(0, 149, events)
    w.begin_turn(0, 150, events)
    assert events == [HeadingChangedEvent(step=150, agent=0, old=1, new=3)]
    assert [heading_of(p) for p in (13, 14, 15, 16, 17, 18)] == [1, 3, 5, 1, 3, 5]


def test_virtual_agents_are_seen_but_never_block():
    from policies.swarm import NO_MEMORY, PerceivedRobot

    w = world()
    w.virtual = [((0, 1), PerceivedRobot(9, 16, True, 30, NO_MEMORY, True))]
    entries = w.observe(0).entries
    robot_entries = [e for e in entries if e.kind is EntryKind.ROBOT and e.value.virtual]
    assert len(robot_entries) == 1 and (robot_entries[0].dx, robot_entries[0].dy) == (0, 1)
    assert not any(e.kind is EntryKind.OBSTACLE and (e.dx, e.dy) == (0, 1) for e in entries)
    w.apply(0, Action.MOVE_N, 0, [])
    assert (w.robots[0].x, w.robots[0].y) == (0, 1)


@pytest.mark.parametrize("arm_name", ["baseline-robot", "baseline-air"])
def test_the_compiled_trial_and_the_python_world_make_the_same_trial(arm_name, tmp_path):
    """The world driven step by step from Python (SwarmWorld with ATESearch robots) and the compiled
    trial loop apply the same rules to the same draws: every step of the recorded episode is what
    the Python loop sees. The robot arm runs the real robot's battery rule (``after-move``), which the
    compiled loop once ignored."""
    from record import RunOptions, load_study, read_episode, record_study, resolve_study
    from record.run import swarm_policies
    from record.run.seeding import trial_generators

    study = load_study(resolve_study("air-hockey-sim"))
    arm = next(a for a in study.arms if a.name == arm_name)
    record_study(study, out=tmp_path, trials=1, arms=[arm.name], run=RunOptions(workers=1, progress=False))
    episode = read_episode(tmp_path / study.name / "episodes" / arm.name / "trial-000000.mcap")
    sc = arm.scenario
    world_rng, agent_rngs = trial_generators(study.seed, arm.stream_index, 0, len(sc.personalities))
    w = SwarmWorld.for_scenario(arm.grid, sc, world_rng)
    robots = swarm_policies(sc, arm.grid)
    for robot, rng in zip(robots, agent_rngs, strict=True):
        robot.reset(rng=rng)
    seen = []
    for t in range(sc.steps):
        for i, robot in enumerate(robots):
            w.begin_turn(i, t, [])
            obs = w.observe(i)
            decision = robot.act(obs)
            reward = w.apply(i, decision.action, t, [])
            w.robots[i].memory = decision.memory
            seen.append((t, i, obs.x, obs.y, obs.has_food, obs.battery, decision.action, reward))
        w.end_step()
    recorded = [
        (s.step, a.id, a.x, a.y, a.has_food, a.battery, a.action, a.reward) for s in episode.steps() for a in s.agents
    ]
    assert recorded == seen
