"""Factory for synthetic episode files used by the format tests."""

from __future__ import annotations

from pathlib import Path

from policies import HomeArea
from record.config import scenario_sha256
from record.episode import EPISODE_FORMAT, AgentStep, EpisodeInfo, EpisodeWriter, GrabEvent, Step, summarize

MAP = "...\n.H.\na..\n"
SCENARIO = b"world = 'x'\n"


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
        scenario_sha256=scenario_sha256(SCENARIO.decode()),
    )
    fields.update(over)
    return EpisodeInfo(**fields)


def _x(t: int) -> int:
    """The cell along x at step t: a grab at every even step, a move east at every odd one (to x = 2)."""
    return min((t + 1) // 2, 2)


def steps(n: int, agents: int = 1) -> list[Step]:
    """A trial that obeys the world's rules: GRAB at even steps, MOVE_E at odd ones."""
    return [
        Step(
            step=t,
            agents=[
                AgentStep(
                    id=i,
                    x=_x(t),
                    y=i % 3,
                    has_food=False,
                    battery=9,
                    heading=1,
                    task="SEARCH",
                    action=9 if t % 2 == 0 else 1,
                    reward=-1,
                )
                for i in range(agents)
            ],
        )
        for t in range(n)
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
            "scenario.toml": ("application/toml", SCENARIO),
            "map.txt": ("text/plain", MAP.encode()),
        },
        chunk_size=chunk_size,
    )
    writer.open()
    all_steps = steps(n, agents)
    events = []
    for s in all_steps:
        if s.step % 2 == 0:
            e = GrabEvent(step=s.step, agent=0, x=_x(s.step), y=0, success=False, food_heading=None)
            events.append(e)
            writer.write("/events", e, s.step)
        writer.write("/step", s, s.step)
    if not finish:
        writer._writer.flush()  # the complete chunks reach the file; no summary
        writer.abort()
        return writer.partial
    final = [(_x(n), a.y, a.has_food, a.battery) for a in all_steps[-1].agents]
    summary = summarize(all_steps, events, final, HomeArea([(1, 1)]))
    return writer.finish(summary)
