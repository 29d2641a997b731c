"""Factory for synthetic episode files used by the format tests.

The trials are made by the full-map world itself (:class:`record.worlds.FullMapWorld`) from a
fixed action sequence — GRAB at even steps, MOVE_E at odd ones — on a 3×3 map, so they obey every
rule validation checks; the scenario is a real full-map scenario of that length.
"""

from __future__ import annotations

from pathlib import Path

import msgspec
import numpy as np

from policies import HomeArea
from record.config import FSMPolicy, FullMapScenario, parse_map, scenario_sha256, scenario_toml
from record.episode import EPISODE_FORMAT, AgentStep, EpisodeInfo, EpisodeWriter, Event, GrabEvent, Step, summarize

MAP = "...\n.H.\na..\n"
BATTERY = 10


def scenario(steps: int) -> bytes:
    """The scenario of a synthetic trial of ``steps`` steps."""
    sc = FullMapScenario(
        map="maps/synthetic-3x3.txt", policy=FSMPolicy(), true_model="T0^t", steps=steps, battery_size=BATTERY
    )
    return scenario_toml(sc).encode()


#: The scenario of a five-step trial (the default length).
SCENARIO = scenario(5)


def info(*, steps: int = 5, agents: int = 1, episode_id: str = "s/g-c/000000", **over) -> EpisodeInfo:
    fields = dict(
        format=EPISODE_FORMAT,
        episode_id=episode_id,
        study="s",
        arm="g-c",
        group="g",
        column="c",
        world="foraging-fullmap",
        policy="fsm/weighted",
        true_model="T0^t",
        trial=0,
        seed_entropy=1,
        spawn_key=[0, 0],
        steps=steps,
        agents=agents,
        code_version="groundhog test",
        scenario_sha256=scenario_sha256(scenario(steps).decode()),
    )
    fields.update(over)
    return EpisodeInfo(**fields)


def _trial(n: int) -> tuple[list[Step], list[tuple[int, Event]], list[tuple[int, int, bool, int]]]:
    """``n`` steps of the world under the fixed actions: the steps, the (step, event) pairs, the final state."""
    from record.worlds import FullMapWorld

    grid = parse_map(MAP, name="synthetic-3x3")
    world = FullMapWorld(grid, battery_size=BATTERY, headings=[1], rng=np.random.default_rng(0))
    steps, events = [], []
    for t in range(n):
        r = world.robots[0]
        action = 9 if t % 2 == 0 else 1
        state = (r.x, r.y, r.has_food, r.battery)
        happened: list[Event] = []
        reward = world.apply(0, action, t, happened)
        agent = AgentStep(
            id=0,
            x=state[0],
            y=state[1],
            has_food=state[2],
            battery=state[3],
            heading=1,
            task="SEARCH",
            action=action,
            reward=reward,
        )
        steps.append(Step(step=t, agents=[agent]))
        events += [(t, e) for e in happened]
    r = world.robots[0]
    return steps, events, [(r.x, r.y, r.has_food, r.battery)]


def steps(n: int, agents: int = 1) -> list[Step]:
    """A trial of ``n`` steps (``agents`` copies of the robot in each step, for round trips)."""
    return [
        Step(step=s.step, agents=[msgspec.structs.replace(s.agents[0], id=i) for i in range(agents)])
        for s in _trial(n)[0]
    ]


def write_episode(
    path: Path, *, n: int = 5, agents: int = 1, finish: bool = True, chunk_size: int = 32 * 1024, **info_over
) -> Path:
    """Write an episode with ``n`` steps; without ``finish`` leave the ``.partial`` file open-ended."""
    ep_info = info(steps=n, agents=agents, **info_over)
    writer = EpisodeWriter(
        path,
        ep_info,
        attachments={
            "scenario.toml": ("application/toml", scenario(n)),
            "map.txt": ("text/plain", MAP.encode()),
        },
        chunk_size=chunk_size,
    )
    writer.open()
    all_steps, events, final = _trial(n)
    for s in all_steps:
        for t, e in events:
            if t == s.step:
                writer.write("/events", e, s.step)
        writer.write("/step", s, s.step)
    if not finish:
        writer._writer.flush()  # the complete chunks reach the file; no summary
        writer.abort()
        return writer.partial
    summary = summarize(all_steps, [e for _t, e in events], final, HomeArea(parse_map(MAP).home))
    return writer.finish(summary)


def mixed_message(kind: int, t: int, k: int) -> tuple[str, Step | GrabEvent, int]:
    """Message ``t`` of a mixed trial: a ``/step`` (``kind`` 0) or a grab ``/events`` message, its
    fields drawn from ``k``."""
    if kind == 0:
        task = None if k % 3 else "SEARCH"
        agent = AgentStep(
            id=0,
            x=k % 7,
            y=k % 5,
            has_food=bool(k % 2),
            battery=k % 90,
            heading=1 + k % 8,
            task=task,
            action=k % 11,
            reward=-k,
        )
        return "/step", Step(step=t, agents=[agent]), t
    return "/events", GrabEvent(step=t, agent=0, x=k % 7, y=k % 5, success=bool(k % 2), food_heading=None), t
