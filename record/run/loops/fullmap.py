"""The trial loop of the full-map world (the single-robot studies): one decision per robot and step.

Each step every robot, in id order, is told its true state and the food bitmask, decides, and the
world applies the action (:mod:`record.worlds.fullmap`); a multi-model decision-maker's vote goes
to ``/arbitration``, every step's states, actions and rewards to ``/step``.
"""

from __future__ import annotations

from functools import partial

import numpy as np

from policies import ForagingPolicy, FullMapObservation
from policies.fullmap.compiled import table_robot

from ...config.arms import Arm
from ...config.maps import GridMap
from ...config.scenario import FullMapScenario
from ...episode.schema import AgentStep, EpisodeSummary, Event, Step
from ...episode.summary import summarize
from ...episode.writer import EpisodeWriter
from ...worlds.fullmap import FullMapWorld, full_map_rules
from ..decision_makers import build_policy
from ..external import ExternalCode, ExternalRobot
from ..resources import Resources
from .fullmap_tables import TableTrial, run_table_trial
from .steps import FoxgloveTopics, arbitration_message, write_step

__all__ = ["act_fullmap", "food_on_map", "fullmap_summary", "run_fullmap"]


def run_fullmap(
    arm: Arm,
    sc: FullMapScenario,
    grid: GridMap,
    writer: EpisodeWriter,
    world_rng: np.random.Generator,
    agent_rngs: list[np.random.Generator],
    resources: Resources,
    viz: FoxgloveTopics | None,
    external: ExternalCode | None = None,
) -> EpisodeSummary:
    """A full-map trial; ``external``: the code of the arm's external decision-maker, if it has one."""
    n = len(grid.robots)
    world = FullMapWorld(
        grid,
        battery_size=sc.battery_size,
        headings=[sc.heading] * n,
        rng=world_rng,
        reward_fallthrough=sc.reward_fallthrough,
    )
    policies = []
    for i in range(n):
        # A decision-maker is built once per process and arm; reset() starts a fresh trial.
        knowledge = world.knowledge(i)
        p: ForagingPolicy[FullMapObservation]
        if external is not None:
            p = resources.built(
                (arm.scenario_sha256, grid.sha256, i, "external", id(external.factory), external.seed),
                partial(ExternalRobot, arm, external),
            )
        else:
            p = resources.built(
                (arm.scenario_sha256, grid.sha256, i),
                partial(
                    build_policy, sc.policy, knowledge, resources.policies, reward_fallthrough=sc.reward_fallthrough
                ),
            )
        p.reset(rng=agent_rngs[i])
        policies.append(p)
    if external is None and viz is None and n == 1 and len(grid.food) < 63 and not writer.flushes_every_step:
        kit = resources.built(
            (arm.scenario_sha256, grid.sha256, 0, "tables"), partial(_table_trial, sc, grid, policies[0])
        )
        if kit is not None:
            return run_table_trial(kit, writer, world_rng)
    model_names = list(getattr(sc.policy, "models", []))
    steps: list[Step] = []
    all_events: list[Event] = []
    for t in range(sc.steps):
        agents = []
        events: list[Event] = []
        food = food_on_map(world) if viz is not None else None
        for i in range(n):
            decision = policies[i].act(world.observe(i))
            agents.append(act_fullmap(world, i, t, int(decision.action), decision.task, events))
            if decision.arbitration is not None:
                writer.write("/arbitration", arbitration_message(t, i, model_names, decision.arbitration), t)
        write_step(writer, t, agents, events, viz, food, steps, all_events)
    return fullmap_summary(world, steps, all_events)


def _table_trial(sc: FullMapScenario, grid: GridMap, policy: object) -> TableTrial | None:
    """The compiled trial of a table robot (the MDP or multi-model MDP robot), or None for another."""
    robot = table_robot(policy)
    if robot is None:
        return None
    rules = full_map_rules(grid, battery_size=sc.battery_size, reward_fallthrough=sc.reward_fallthrough)
    return TableTrial(sc, grid, rules, robot)


def food_on_map(world: FullMapWorld) -> dict[tuple[int, int], int]:
    """The food still on the map: cell → heading (what the Foxglove grid of a step shows)."""
    cells = zip(world.food_cells, world.food_headings, strict=True)
    return {c: h for k, (c, h) in enumerate(cells) if (world.food_mask >> k) & 1}


def act_fullmap(world: FullMapWorld, i: int, t: int, action: int, task: str | None, events: list[Event]) -> AgentStep:
    """Apply robot ``i``'s ``action`` at step ``t``: its ``/step`` entry (the state before, the
    action, the reward); the world's events are appended to ``events``."""
    r = world.robots[i]
    x, y, has_food, battery, heading = r.x, r.y, r.has_food, r.battery, r.heading
    reward = world.apply(i, action, t, events)
    return AgentStep(
        id=i, x=x, y=y, has_food=has_food, battery=battery, heading=heading, task=task, action=action, reward=reward
    )


def fullmap_summary(world: FullMapWorld, steps: list[Step], events: list[Event]) -> EpisodeSummary:
    """The summary of a finished full-map trial."""
    final = [(r.x, r.y, r.has_food, r.battery) for r in world.robots]
    return summarize(steps, events, final, world.home_area)
