"""One trial: a pure function (study arm, trial index) → episode file.

The trial builds the world and the decision-makers from the arm's resolved scenario, draws every
random number from the trial's own streams (:mod:`record.run.seeding`), and records each step as it
happens. Running the same trial twice gives a byte-identical file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from policies.errors import parameter

from ..config.arms import Arm
from ..config.maps import GridMap
from ..config.scenario import ExternalPolicy, GymnasiumScenario, SwarmScenario, TrafficScenario
from ..episode.layout import episode_id
from ..episode.schema import EPISODE_FORMAT, EpisodeInfo
from ..episode.writer import EpisodeWriter
from ..errors import RecordError
from ..version import CODE_VERSION
from ..worlds.gym_env import gym_note, make_env
from .decision_makers import policy_name
from .external import ExternalCode, Factory, load_factory
from .groundhog_day import VirtualAgents, VirtualAgentsLoader
from .loops import FoxgloveTopics, run_fullmap, run_swarm, run_traffic
from .loops.gym import run_gym
from .resources import Resources
from .seeding import trial_generators, trial_spawn_key

__all__ = ["TrialContext", "episode_info", "run_trial", "trial_attachments"]


@dataclass(frozen=True)
class TrialContext:
    """What every trial of an arm shares.

    Attributes:
        study: the study name; ``arm`` the arm; ``root_seed`` the root of every random stream.
        foxglove: also write the Foxglove visualisation topics.
        replay: Groundhog Day — the prior episodes replayed as virtual agents, in virtual-id order;
            ``virtual_agents`` opens them (``replay`` provides it).
        stream: spawn-key offset of the arm index (training stages draw from streams of their own).
        external: the code of the arm's external decision-maker (``module:factory`` or the factory;
            :mod:`record.run.external`), for an arm that declares one.
        reference: POMDP traffic controllers with Groundhog 0.1's NumPy arithmetic (to re-simulate
            traffic episodes recorded by a version in :data:`record.version.NUMPY_TRAFFIC_VERSIONS`).
    """

    study: str
    arm: Arm
    root_seed: int
    foxglove: bool = False
    replay: tuple[Path, ...] = ()
    virtual_agents: VirtualAgentsLoader | None = None
    stream: int = 0
    external: str | Factory | None = None
    reference: bool = False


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
        spawn_key=list(trial_spawn_key(arm.stream_index + ctx.stream, trial)),
        steps=sc.steps,
        agents=_n_agents(arm),
        code_version=CODE_VERSION,
        scenario_sha256=arm.scenario_sha256,
        replayed=replayed or [],
    )


def trial_attachments(arm: Arm) -> dict[str, tuple[str, bytes]]:
    """The attachments of every episode of ``arm``: its resolved scenario, and its map."""
    attachments = {"scenario.toml": ("application/toml", arm.scenario_toml.encode())}
    if arm.grid is not None:
        attachments["map.txt"] = ("text/plain", arm.grid.to_text().encode())
    return attachments


def _n_agents(arm: Arm) -> int:
    return 1 if arm.grid is None else len(arm.grid.robots)


def run_trial(ctx: TrialContext, trial: int, path: Path, resources: Resources, *, defer_commit: bool = False) -> Path:
    """Simulate trial ``trial`` of ``ctx.arm`` and write it to ``path`` (atomically).

    With ``defer_commit`` the finished file is left as ``.partial`` and that path is returned, for
    :func:`record.episode.commit_episodes` to commit with a batch.
    """
    arm = ctx.arm
    attachments = trial_attachments(arm)
    world_rng, agent_rngs = trial_generators(ctx.root_seed, arm.stream_index + ctx.stream, trial, _n_agents(arm))
    sc = arm.scenario
    external = _external(ctx, resources)
    if isinstance(sc, GymnasiumScenario):
        env = resources.built((arm.scenario_sha256, "gym-env"), lambda: make_env(sc))
        attachments["gym.json"] = ("application/json", gym_note(sc, env))
        with EpisodeWriter(path, episode_info(ctx, trial), attachments=attachments, batch=True) as writer:
            summary = run_gym(arm, sc, env, writer, world_rng, agent_rngs[0], resources, external)
            return writer.finish(summary, defer_commit=defer_commit)
    if isinstance(sc, TrafficScenario):
        info = episode_info(ctx, trial)
        with EpisodeWriter(path, info, attachments=attachments, batch=True) as writer:
            summary = run_traffic(
                arm, sc, writer, world_rng, resources, external, agent_rngs[0], reference=ctx.reference
            )
            return writer.finish(summary, defer_commit=defer_commit)
    grid = arm.grid
    assert grid is not None  # every foraging arm has a map (checked when the study is loaded)
    swarm = _virtual_agents(ctx, sc, grid, resources) if isinstance(sc, SwarmScenario) else None
    info = episode_info(ctx, trial, list(swarm.sources) if swarm is not None else None)
    with EpisodeWriter(path, info, attachments=attachments, batch=True) as writer:
        viz = FoxgloveTopics(writer, grid) if ctx.foxglove else None
        if isinstance(sc, SwarmScenario):
            summary = run_swarm(arm, sc, grid, writer, world_rng, agent_rngs, resources, viz, swarm)
        else:
            summary = run_fullmap(arm, sc, grid, writer, world_rng, agent_rngs, resources, viz, external)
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
        lambda: loader(
            ctx.replay,
            first_id=len(grid.robots),
            steps=sc.steps,
            map_text=grid.to_text(),
            allow_short=sc.replay_allow_short,
        ),
    )


def _external(ctx: TrialContext, resources: Resources) -> ExternalCode | None:
    """The factory of the arm's external decision-maker, imported once per process (None when the
    arm's decision-maker is Groundhog's own)."""
    if not isinstance(getattr(ctx.arm.scenario, "policy", None), ExternalPolicy):
        return None
    code = ctx.external
    if code is None:
        raise RecordError(
            f"arm {ctx.arm.name} declares an external decision-maker and no code was given for it "
            f"({parameter('policies')})"
        )
    factory = resources.built(
        ("external-factory", code if isinstance(code, str) else id(code)), lambda: load_factory(code)
    )
    return ExternalCode(factory, ctx.root_seed)
