"""The trial loop of the full-map world (the single-robot studies): one decision per robot and step.

Each step every robot, in id order, is told its true state and the food bitmask, decides, and the
world applies the action (:mod:`record.worlds.fullmap`); a multi-model decision-maker's vote goes
to ``/arbitration``, every step's states, actions and rewards to ``/step``.
"""

from __future__ import annotations

from functools import partial

import numpy as np

from ...config.arms import Arm
from ...config.maps import GridMap
from ...config.scenario import FullMapScenario
from ...episode.schema import AgentStep, ArbitrationMsg, EpisodeSummary, Event, Step
from ...episode.summary import summarize
from ...episode.writer import EpisodeWriter
from ...worlds.fullmap import FullMapWorld
from ..decision_makers import build_policy
from ..resources import Resources
from .steps import FoxgloveTopics, write_step

__all__ = ["run_fullmap"]


def run_fullmap(
    arm: Arm,
    sc: FullMapScenario,
    grid: GridMap,
    writer: EpisodeWriter,
    world_rng: np.random.Generator,
    agent_rngs: list[np.random.Generator],
    resources: Resources,
    viz: FoxgloveTopics | None,
) -> EpisodeSummary:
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
        p = resources.built(
            (arm.scenario_sha256, grid.sha256, i),
            partial(build_policy, sc.policy, knowledge, resources.policies, reward_fallthrough=sc.reward_fallthrough),
        )
        p.reset(rng=agent_rngs[i])
        policies.append(p)
    model_names = list(getattr(sc.policy, "models", []))
    steps: list[Step] = []
    all_events: list[Event] = []
    robots = world.robots
    for t in range(sc.steps):
        agents = []
        events: list[Event] = []
        food_at_start = (
            {
                c: h
                for k, (c, h) in enumerate(zip(world.food_cells, world.food_headings, strict=True))
                if (world.food_mask >> k) & 1
            }
            if viz is not None
            else None
        )
        for i in range(n):
            r = robots[i]
            x, y, has_food, battery, heading = r.x, r.y, r.has_food, r.battery, r.heading
            decision = policies[i].act(world.observe(i))
            reward = world.apply(i, decision.action, t, events)
            agents.append(
                AgentStep(
                    id=i,
                    x=x,
                    y=y,
                    has_food=has_food,
                    battery=battery,
                    heading=heading,
                    task=decision.task,
                    action=int(decision.action),
                    reward=reward,
                )
            )
            arb = decision.arbitration
            if arb is not None:
                writer.write(
                    "/arbitration",
                    ArbitrationMsg(
                        step=t,
                        agent=i,
                        method=arb.method,
                        models=model_names,
                        votes=list(arb.votes),
                        weights=list(arb.weights),
                        scores=list(arb.scores),
                        chosen=arb.chosen,
                    ),
                    t,
                )
        write_step(writer, t, agents, events, viz, food_at_start, steps, all_events)
    final = [(r.x, r.y, r.has_food, r.battery) for r in robots]
    return summarize(steps, all_events, final, world.home_area)
