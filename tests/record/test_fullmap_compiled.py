"""The compiled trial of the table robots (the MDP and multi-model MDP robots): the compiled world
rule as the Python world's, and the same episode bytes as the step-by-step loop."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import record.run.loops.fullmap as fullmap_loop
from policies.fullmap.compiled import METHODS, decide, table_robot
from record.config import parse_map
from record.episode import BatteryDiedEvent, DeliveryEvent, GrabEvent
from record.run import Resources, TrialContext, run_trial
from record.worlds import FullMapWorld
from record.worlds.fullmap import E_DELIVERY, E_DIED, E_GRAB, apply_compiled, full_map_rules
from tests.conftest import MAPS

_KINDS = {E_DIED: BatteryDiedEvent, E_GRAB: GrabEvent, E_DELIVERY: DeliveryEvent}


@settings(max_examples=60, deadline=None)
@given(
    name=st.sampled_from(["5x5-t0", "5x5-t1", "5x5-t2"]),
    heading=st.integers(1, 8),
    fallthrough=st.sampled_from([0, -10000]),
    battery_size=st.integers(2, 10),
    seed=st.integers(0, 2**32 - 1),
    # moves toward the food and home more often than not, so grabs, deliveries and deaths all occur
    actions=st.lists(st.sampled_from([0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 10, 10, 2, 3, 4]), min_size=1, max_size=80),
)
def test_the_compiled_world_rule_is_the_python_world(name, heading, fallthrough, battery_size, seed, actions):
    grid = parse_map((MAPS / f"{name}.txt").read_text())
    python = FullMapWorld(
        grid,
        battery_size=battery_size,
        headings=[heading],
        rng=np.random.default_rng(seed),
        reward_fallthrough=fallthrough,
    )
    rules = full_map_rules(grid, battery_size=battery_size, reward_fallthrough=fallthrough)
    (x0, y0), masks = grid.robots[0], (1 << len(grid.food)) - 1
    robot = np.array([x0, y0, 0, battery_size - 1, heading, masks], dtype=np.int64)
    rng = np.random.default_rng(seed)
    log = np.zeros((len(actions), 7), dtype=np.int64)
    n = 0
    for t, a in enumerate(actions):
        events: list = []
        expected = python.apply(0, a, t, events)
        reward, n_after = apply_compiled(rules, robot, 0, a, t, rng, log, n)
        assert reward == expected
        r = python.robots[0]
        assert robot.tolist() == [r.x, r.y, int(r.has_food), r.battery, heading, python.food_mask]
        assert n_after - n == len(events)
        for row, e in zip(log[n:n_after].tolist(), events, strict=True):
            step, kind, agent, x, y, success, food_heading = row
            assert isinstance(e, _KINDS[kind]) and (step, agent, x, y) == (e.step, e.agent, e.x, e.y)
            if isinstance(e, GrabEvent):
                assert (bool(success), food_heading if food_heading >= 0 else None) == (e.success, e.food_heading)
        n = n_after
    assert rng.random() == python.rng.random()  # the same draws, no more, no fewer


def _record(study, arm: str, trials: int, out: Path) -> list[bytes]:
    ctx = TrialContext(study.name, study.arm(arm), study.seed)
    resources = Resources()
    return [run_trial(ctx, t, out / f"{arm}-{t}.mcap", resources).read_bytes() for t in range(trials)]


@pytest.mark.parametrize(
    ("study", "arm"),
    [
        ("fsm_vs_mdp", "mdp-T1"),
        ("mmmdp_voting", "mv-T2"),
        ("mmmdp_voting", "wmv-T1"),
        ("mmmdp_voting", "hp-T1"),
        ("mmmdp_voting", "whp-T0"),
    ],
)
def test_the_compiled_trial_writes_the_bytes_of_the_step_by_step_loop(study, arm, request, tmp_path, monkeypatch):
    """Issue 27: the table robots' trials compiled, their /arbitration bytes kept."""
    study = request.getfixturevalue(study)
    taken = []

    def spy(*args, **kwargs):
        taken.append(arm)
        return run_compiled(*args, **kwargs)

    run_compiled = fullmap_loop.run_table_trial
    monkeypatch.setattr(fullmap_loop, "run_table_trial", spy)
    compiled = _record(study, arm, 3, tmp_path / "compiled")
    assert len(taken) == 3  # the compiled trial ran
    monkeypatch.setattr(fullmap_loop, "table_robot", lambda policy: None)
    stepwise = _record(study, arm, 3, tmp_path / "stepwise")
    assert len(taken) == 3  # and now it did not
    assert compiled == stepwise


def test_a_table_robot_is_only_the_mdp_or_the_multi_model_robot(knowledge_5x5):
    from policies.fullmap import ForagingFSM

    assert table_robot(ForagingFSM(knowledge_5x5)) is None
    assert METHODS[0] == "mdp"


def test_a_multi_model_decision_with_no_likely_model_keeps_its_weights():
    """Every model gives the observed transition probability 0: the BUM stays as it was (as
    policies.bum.bum_update), and the first best score wins."""
    pi = (np.array([3, 3]), np.array([4, 4]))
    zero = np.zeros((2, 11))
    nowhere = np.full((2, 11), 1, dtype=np.int64)  # every outcome lands in state 1
    tables = (pi, (zero, zero), (nowhere, nowhere), (zero, zero), (nowhere, nowhere), (zero, zero))
    weights, votes, scores = np.array([0.25, 0.75]), np.zeros(2, dtype=np.int64), np.zeros(11)
    assert decide(2, tables, 0, 0, 0, weights, votes, scores) == 4
    assert weights.tolist() == [0.25, 0.75] and votes.tolist() == [3, 4]
    assert decide(1, tables, 0, 0, 0, weights, votes, scores) == 3  # MV: a tie, the lower action
