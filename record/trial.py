"""One trial: a pure function (study arm, trial index) → episode file.

The trial builds the world and the decision-makers from the arm's resolved scenario, draws every
random number from the trial's own streams (:mod:`record.seeding`), and records each step as it
happens. Running the same trial twice gives a byte-identical file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .agents import build_policy, policy_name
from .policy_cache import PolicyCache
from .schema import EPISODE_FORMAT, AgentStep, ArbitrationMsg, EpisodeInfo, Step
from .seeding import trial_generators, trial_spawn_key
from .study import Arm
from .summary import summarize
from .version import CODE_VERSION
from .worlds.fullmap import FullMapWorld
from .writer import EpisodeWriter

__all__ = ["TrialContext", "episode_id", "episode_path", "run_trial"]


@dataclass(frozen=True)
class TrialContext:
    """What every trial of an arm shares."""

    study: str
    arm: Arm
    root_seed: int


def episode_id(study: str, arm: str, trial: int) -> str:
    """Stable episode id ``<study>/<arm>/<trial:06d>``."""
    return f"{study}/{arm}/{trial:06d}"


def episode_path(episodes_dir: Path, arm: str, trial: int) -> Path:
    """``<episodes_dir>/<arm>/trial-<trial:06d>.mcap``."""
    return episodes_dir / arm / f"trial-{trial:06d}.mcap"


def episode_info(ctx: TrialContext, trial: int) -> EpisodeInfo:
    arm = ctx.arm
    sc = arm.scenario
    return EpisodeInfo(
        format=EPISODE_FORMAT,
        episode_id=episode_id(ctx.study, arm.name, trial),
        study=ctx.study,
        arm=arm.name,
        group=arm.group,
        column=arm.column,
        world=type(sc).__struct_config__.tag,
        policy=policy_name(sc.policy),
        true_model=sc.true_model,
        trial=trial,
        seed_entropy=ctx.root_seed,
        spawn_key=list(trial_spawn_key(arm.index, trial)),
        steps=sc.steps,
        agents=len(arm.grid.robots),
        code_version=CODE_VERSION,
        scenario_sha256=arm.scenario_sha256,
    )


def run_trial(ctx: TrialContext, trial: int, path: Path, cache: PolicyCache, *, defer_commit: bool = False) -> Path:
    """Simulate trial ``trial`` of ``ctx.arm`` and write it to ``path`` (atomically).

    With ``defer_commit`` the finished file is left as ``.partial`` and that path is returned, for
    :func:`record.writer.commit_episodes` to commit with a batch.
    """
    arm = ctx.arm
    sc = arm.scenario
    grid = arm.grid
    n = len(grid.robots)
    world_rng, agent_rngs = trial_generators(ctx.root_seed, arm.index, trial, n)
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
        p = cache.instance(
            (arm.scenario_sha256, arm.grid.sha256, i),
            lambda i=i: build_policy(sc.policy, world.knowledge(i), cache, reward_fallthrough=sc.reward_fallthrough),
        )
        p.reset(rng=agent_rngs[i])
        policies.append(p)
    model_names = list(getattr(sc.policy, "models", []))
    info = episode_info(ctx, trial)
    attachments = {
        "scenario.toml": ("application/toml", arm.scenario_toml.encode()),
        "map.txt": ("text/plain", grid.to_text().encode()),
    }
    steps: list[Step] = []
    all_events: list[object] = []
    robots = world.robots
    with EpisodeWriter(path, info, attachments=attachments) as writer:
        for t in range(sc.steps):
            agents = []
            events: list[object] = []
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
            for e in events:
                writer.write("/events", e, t)
            step = Step(step=t, agents=agents)
            writer.write("/step", step, t)
            writer.end_step()
            steps.append(step)
            all_events.extend(events)
        final = [(r.x, r.y, r.has_food, r.battery) for r in robots]
        summary = summarize(steps, all_events, final, world.at_home)
        return writer.finish(summary, defer_commit=defer_commit)
