"""One trial: a pure function (study arm, trial index) → episode file.

The trial builds the world and the decision-makers from the arm's resolved scenario, draws every
random number from the trial's own streams (:mod:`record.run.seeding`), and records each step as it
happens. Running the same trial twice gives a byte-identical file.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from pathlib import Path

import msgspec
import numpy as np

from policies.swarm import ApproachMPM, ApproachSampled, GoalSampled, Heard, Note, SearchMPM
from policies.traffic import MultiModelPOMDP

from ..config.maps import GridMap
from ..config.scenario import FullMapScenario, SwarmScenario, TrafficScenario
from ..config.study import Arm
from ..episode import schema as S
from ..episode.foxglove import grid_message, scene_message
from ..episode.layout import episode_id
from ..episode.schema import EPISODE_FORMAT, AgentStep, ArbitrationMsg, EpisodeInfo, Event, Step
from ..episode.summary import summarize
from ..episode.writer import EpisodeWriter
from ..errors import RecordError
from ..version import CODE_VERSION
from ..worlds.fullmap import FullMapWorld
from ..worlds.swarm import SwarmWorld
from ..worlds.traffic import TrafficWorld
from .decision_makers import build_policy, policy_name, swarm_policies, traffic_controller
from .resources import Resources
from .seeding import trial_generators, trial_spawn_key
from .virtual_agents import VirtualAgents, VirtualAgentsLoader

__all__ = ["TrialContext", "run_trial"]


@dataclass(frozen=True)
class TrialContext:
    """What every trial of an arm shares.

    Attributes:
        study: the study name; ``arm`` the arm; ``root_seed`` the root of every random stream.
        foxglove: also write the Foxglove visualisation topics.
        replay: Groundhog Day — the prior episodes replayed as virtual agents, in virtual-id order;
            ``virtual_agents`` opens them (``replay`` provides it).
        stream: spawn-key offset of the arm index (training stages draw from streams of their own).
    """

    study: str
    arm: Arm
    root_seed: int
    foxglove: bool = False
    replay: tuple[Path, ...] = ()
    virtual_agents: VirtualAgentsLoader | None = None
    stream: int = 0


def episode_info(ctx: TrialContext, trial: int, replayed: list[str] | None = None) -> EpisodeInfo:
    arm = ctx.arm
    sc = arm.scenario
    return EpisodeInfo(
        format=EPISODE_FORMAT,
        episode_id=episode_id(ctx.study, arm.name, trial),
        study=ctx.study,
        arm=arm.name,
        group=arm.group,
        column=arm.column,
        world=str(type(sc).__struct_config__.tag),
        policy=policy_name(sc),
        true_model=sc.true_model,
        trial=trial,
        seed_entropy=ctx.root_seed,
        spawn_key=list(trial_spawn_key(arm.index + ctx.stream, trial)),
        steps=sc.steps,
        agents=_n_agents(arm),
        code_version=CODE_VERSION,
        scenario_sha256=arm.scenario_sha256,
        replayed=replayed or [],
    )


def _n_agents(arm: Arm) -> int:
    return 1 if arm.grid is None else len(arm.grid.robots)


def run_trial(ctx: TrialContext, trial: int, path: Path, resources: Resources, *, defer_commit: bool = False) -> Path:
    """Simulate trial ``trial`` of ``ctx.arm`` and write it to ``path`` (atomically).

    With ``defer_commit`` the finished file is left as ``.partial`` and that path is returned, for
    :func:`record.episode.commit_episodes` to commit with a batch.
    """
    arm = ctx.arm
    attachments = {"scenario.toml": ("application/toml", arm.scenario_toml.encode())}
    if arm.grid is not None:
        attachments["map.txt"] = ("text/plain", arm.grid.to_text().encode())
    world_rng, agent_rngs = trial_generators(ctx.root_seed, arm.index + ctx.stream, trial, _n_agents(arm))
    sc = arm.scenario
    if isinstance(sc, TrafficScenario):
        info = episode_info(ctx, trial)
        with EpisodeWriter(path, info, attachments=attachments) as writer:
            summary = _run_traffic(arm, sc, writer, world_rng, resources)
            return writer.finish(summary, defer_commit=defer_commit)
    grid = arm.grid
    assert grid is not None  # every foraging arm has a map (checked when the study is loaded)
    swarm = _virtual_agents(ctx, sc, grid, resources) if isinstance(sc, SwarmScenario) else None
    info = episode_info(ctx, trial, list(swarm.sources) if swarm is not None else None)
    with EpisodeWriter(path, info, attachments=attachments) as writer:
        viz = _Foxglove(writer, grid) if ctx.foxglove else None
        if isinstance(sc, SwarmScenario):
            summary = _run_swarm(arm, sc, grid, writer, world_rng, agent_rngs, resources, viz, swarm)
        else:
            summary = _run_fullmap(arm, sc, grid, writer, world_rng, agent_rngs, resources, viz)
        return writer.finish(summary, defer_commit=defer_commit)


def _virtual_agents(ctx: TrialContext, sc: SwarmScenario, grid: GridMap, resources: Resources) -> VirtualAgents | None:
    """The agents a Groundhog Day arm replays, opened once per process (None when it replays nothing)."""
    if not ctx.replay:
        return None
    loader = ctx.virtual_agents
    if loader is None:
        raise RecordError(f"arm {ctx.arm.name} replays prior episodes but no virtual-agent loader was given")
    return resources.built(
        ("virtual", ctx.replay),
        lambda: loader(ctx.replay, first_id=len(grid.robots), steps=sc.steps, map_text=grid.to_text(),
                       allow_short=sc.replay_allow_short),
    )  # fmt: skip


class _Foxglove:
    """Writes the optional Foxglove topics of a step (the state at its start)."""

    def __init__(self, writer: EpisodeWriter, grid) -> None:
        self.writer = writer
        self.grid = grid

    def step(self, t: int, food: dict, agents: list[AgentStep]) -> None:
        g = self.grid
        self.writer.write("/foxglove/grid", grid_message(t, g.width, g.height, g.home, g.obstacles, food), t)
        self.writer.write("/foxglove/scene", scene_message(t, agents), t)


def _end_step(writer, t, agents, events, viz, food_at_start, steps, all_events, virtual=(), virtual_json=b"") -> None:
    """Write a finished world step: its events, the optional Foxglove topics, then ``/step``.

    ``virtual`` are the replayed agents' entries (after the real ones) and ``virtual_json`` the
    same entries pre-encoded, spliced into ``/step`` without encoding them again.
    """
    for e in events:
        writer.write("/events", e, t)
    if viz is not None:
        viz.step(t, food_at_start, [*agents, *virtual])
    step = Step(step=t, agents=agents)
    if virtual_json:
        writer.write_step(step, t, virtual_json)
    elif virtual:
        writer.write("/step", Step(step=t, agents=[*agents, *virtual]), t)
    else:
        writer.write("/step", step, t)
    writer.end_step()
    steps.append(step)  # the real agents: all the summary scores
    all_events.extend(events)


def _run_fullmap(
    arm: Arm,
    sc: FullMapScenario,
    grid: GridMap,
    writer: EpisodeWriter,
    world_rng: np.random.Generator,
    agent_rngs: list[np.random.Generator],
    resources: Resources,
    viz: _Foxglove | None,
) -> S.EpisodeSummary:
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
            {c: h for k, (c, h) in enumerate(zip(world.food_cells, world.food_headings, strict=True))
             if (world.food_mask >> k) & 1}
            if viz is not None else None
        )  # fmt: skip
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
        _end_step(writer, t, agents, events, viz, food_at_start, steps, all_events)
    final = [(r.x, r.y, r.has_food, r.battery) for r in robots]
    return summarize(steps, all_events, final, world.at_home)


def _note_message(note: Note, step: int, agent: int) -> tuple[str, msgspec.Struct]:
    if isinstance(note, GoalSampled):
        return "/ate", S.GoalSampled(step=step, agent=agent, x=note.x, y=note.y)
    if isinstance(note, ApproachSampled):
        return "/ate", S.ApproachSampled(step=step, agent=agent, direction=note.direction, weights=list(note.weights))
    if isinstance(note, SearchMPM):
        return "/ate", S.SearchMPM(step=step, agent=agent, empty_goals=note.empty_goals)
    if isinstance(note, ApproachMPM):
        return "/ate", S.ApproachMPM(step=step, agent=agent, x=note.x, y=note.y)
    if isinstance(note, Heard):
        return "/interactions", S.Interaction(
            step=step, listener=agent, speaker=note.speaker, speaker_virtual=note.virtual, heard=note.memory
        )
    raise TypeError(f"unknown policy note {type(note).__name__}")


def _run_swarm(
    arm: Arm,
    sc: SwarmScenario,
    grid: GridMap,
    writer: EpisodeWriter,
    world_rng: np.random.Generator,
    agent_rngs: list[np.random.Generator],
    resources: Resources,
    viz: _Foxglove | None,
    swarm: VirtualAgents | None,
) -> S.EpisodeSummary:
    n = len(sc.personalities)
    world = SwarmWorld.for_scenario(grid, sc, world_rng)
    policies = resources.built((arm.scenario_sha256, grid.sha256, "swarm"), lambda: swarm_policies(sc, grid))
    for p, rng in zip(policies, agent_rngs, strict=True):
        p.reset(rng=rng)
    steps: list[Step] = []
    all_events: list[Event] = []
    robots = world.robots
    for t in range(sc.steps):
        agents = []
        events: list[Event] = []
        notes: list[tuple[str, msgspec.Struct]] = []
        food_at_start = dict(world.food.items()) if viz is not None else None
        if swarm is not None:
            world.virtual, virtual_steps = swarm.frame(t)
            virtual_json = swarm.frame_json(t)
        else:
            virtual_steps, virtual_json = [], b""
        for i in range(n):
            r = robots[i]
            if i > 0 and world.frozen():  # the original's terminal quirk: robot 0 keeps acting
                agents.append(
                    AgentStep(id=i, x=r.x, y=r.y, has_food=r.has_food, battery=r.battery, heading=r.heading,
                              task="FROZEN", action=0, reward=0, personality=r.personality, memory=r.memory)
                )  # fmt: skip
                continue
            world.begin_turn(i, t, events)
            x, y, has_food, battery, heading = r.x, r.y, r.has_food, r.battery, r.heading
            decision = policies[i].act(world.observe(i))
            reward = world.apply(i, decision.action, t, events)
            assert decision.memory is not None  # an AT&E robot always shares its memory
            r.memory = decision.memory
            for note in decision.notes:
                notes.append(_note_message(note, t, i))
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
                    personality=r.personality,
                    memory=r.memory,
                )
            )
        world.end_step()
        for topic, msg in notes:
            writer.write(topic, msg, t)
        _end_step(writer, t, agents, events, viz, food_at_start, steps, all_events, virtual_steps, virtual_json)
    final = [(r.x, r.y, r.has_food, r.battery) for r in robots]
    return summarize(steps, all_events, final, world.at_home)


def _run_traffic(
    arm: Arm, sc: TrafficScenario, writer: EpisodeWriter, world_rng: np.random.Generator, resources: Resources
) -> S.EpisodeSummary:
    """A traffic-signal trial: ``/traffic/step`` every step, ``/arbitration`` for the multi-model controller."""
    world = TrafficWorld(sc.true_transition, sc.true_observation, c_max=sc.c_max, rng=world_rng,
                         boundary=sc.boundary, t4=sc.t4)  # fmt: skip
    controller = resources.built((arm.scenario_sha256, "traffic"), lambda: traffic_controller(sc, resources.policies))
    controller.reset()
    multi = isinstance(controller, MultiModelPOMDP)
    names = list(controller.names) if multi else []
    total = 0
    for t in range(sc.steps):
        light, m, n = world.light, world.m, world.n
        if multi:
            means = np.round(controller.queue_means(sc.c_max), 4).tolist()
        action = controller.act()
        reward, (o_ns, o_ew) = world.step(action)
        writer.write(
            "/traffic/step",
            S.TrafficStep(step=t, light=light, m=m, n=n, action=action, observation=[o_ns, o_ew], reward=reward),
            t,
        )
        if multi:
            arb = controller.last
            writer.write(
                "/arbitration",
                ArbitrationMsg(step=t, agent=0, method=arb.method, models=names, votes=list(arb.votes),
                               weights=list(arb.weights), scores=list(arb.scores), chosen=arb.chosen, beliefs=means),
                t,
            )  # fmt: skip
        controller.observe(action, 3 * o_ns + o_ew)
        writer.end_step()
        total += reward
    agent = S.AgentSummary(
        id=0, U=float(total), food_delivered=0, failed_grabs=None, battery_died=False, home_visits=0, distance=0,
        final_x=None, final_y=None, final_has_food=None, final_battery=None,
    )  # fmt: skip
    return S.EpisodeSummary(format=S.SUMMARY_FORMAT, steps_run=sc.steps, agents=[agent], U_total=float(total),
                            food_delivered_total=0)  # fmt: skip
