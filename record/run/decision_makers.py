"""Build the decision-makers a scenario asks for (the bridge between configs and ``policies``)."""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from policies import ForagingPolicy, FullMapObservation, TrafficController
from policies.fullmap import (
    ForagingFSM,
    FullMapKnowledge,
    MCTSAgent,
    MCTSSettings,
    MDPAgent,
    MultiModelMDP,
    SolvedModel,
    grab_model,
)
from policies.pomdp import POMDP, AlphaVectorPolicy
from policies.swarm import ATEOptions, ATESearch, SwarmKnowledge, SwarmObservation
from policies.traffic import FixedTimeController, MultiModelPOMDP, POMDPController

from ..config.arms import Arm
from ..config.maps import GridMap
from ..config.scenario import (
    ExternalPolicy,
    FixedTimePolicy,
    FSMPolicy,
    FullMapScenario,
    MCTSPolicy,
    MDPPolicy,
    MultiModelMDPPolicy,
    MultiModelPOMDPPolicy,
    PolicySpec,
    SinglePOMDPPolicy,
    SwarmScenario,
    TrafficScenario,
    policy_name,
)
from ..worlds.fullmap import fullmap_knowledge
from ..worlds.swarm import listens
from .policy_cache import PolicyCache

__all__ = [
    "build_policy",
    "policy_name",
    "prepare_arm",
    "prepare_policy",
    "solve_traffic_policies",
    "swarm_policies",
    "traffic_controller",
    "traffic_requests",
]


def _solve(
    spec: MDPPolicy | MultiModelMDPPolicy | MCTSPolicy,
    knowledge: FullMapKnowledge,
    model: str,
    cache: PolicyCache,
    reward_fallthrough: int,
) -> SolvedModel:
    mdp, sol = cache.solve(
        knowledge,
        grab_model(model, t2_west=spec.t2_west_grab),
        reward_fallthrough=reward_fallthrough,
        solver=spec.solver,
        gamma=spec.gamma,
        epsilon=spec.epsilon,
        max_iterations=spec.max_iterations,
    )
    return SolvedModel(name=model, mdp=mdp, pi=sol.pi, Q=sol.Q)


def prepare_policy(
    spec: PolicySpec, knowledge: FullMapKnowledge, cache: PolicyCache, *, reward_fallthrough: int = 0
) -> None:
    """Solve (and cache) whatever ``spec`` needs, so worker processes only load."""
    if isinstance(spec, MDPPolicy):
        _solve(spec, knowledge, spec.model, cache, reward_fallthrough)
    elif isinstance(spec, MultiModelMDPPolicy):
        for m in spec.models:
            _solve(spec, knowledge, m, cache, reward_fallthrough)
    elif isinstance(spec, MCTSPolicy):
        _solve(spec, knowledge, spec.model, cache, reward_fallthrough)


def prepare_arm(arm: Arm, cache: PolicyCache, *, announce: Callable[[str], None] | None = None) -> None:
    """Solve (and cache) the policies an arm's decision-makers need, so worker processes only load
    them; ``announce`` is told about long solves (the traffic POMDPs)."""
    sc = arm.scenario
    if isinstance(sc, FullMapScenario):
        assert arm.grid is not None
        knowledge = fullmap_knowledge(arm.grid, battery_size=sc.battery_size, robot=0)
        prepare_policy(sc.policy, knowledge, cache, reward_fallthrough=sc.reward_fallthrough)
    elif isinstance(sc, TrafficScenario) and not isinstance(sc.policy, ExternalPolicy):
        cache.announce = announce
        try:
            traffic_controller(sc, cache)
        finally:
            cache.announce = None


def build_policy(
    spec: PolicySpec, knowledge: FullMapKnowledge, cache: PolicyCache, *, reward_fallthrough: int = 0
) -> ForagingPolicy[FullMapObservation]:
    """A fresh decision-maker for one robot (call ``reset(rng=...)`` before use)."""
    if isinstance(spec, FSMPolicy):
        return ForagingFSM(knowledge, selection=spec.selection)
    if isinstance(spec, MDPPolicy):
        model = _solve(spec, knowledge, spec.model, cache, reward_fallthrough)
        return MDPAgent(model.mdp, model.pi)
    if isinstance(spec, MultiModelMDPPolicy):
        models = [_solve(spec, knowledge, m, cache, reward_fallthrough) for m in spec.models]
        return MultiModelMDP(models, arbitration=spec.arbitration)
    if isinstance(spec, MCTSPolicy):
        mdp, sol = cache.solve(
            knowledge,
            grab_model(spec.model, t2_west=spec.t2_west_grab),
            reward_fallthrough=reward_fallthrough,
            solver=spec.solver,
            gamma=spec.gamma,
            epsilon=spec.epsilon,
            max_iterations=spec.max_iterations,
        )
        settings = MCTSSettings(
            iterations=spec.iterations,
            exploration=spec.exploration,
            depth=spec.depth,
            gamma=spec.gamma,
            final=spec.final,
            rollout=spec.rollout,
            leaf=spec.leaf,
        )
        return MCTSAgent(mdp, settings, values=sol.V)
    raise TypeError(f"unknown policy spec {type(spec).__name__}")


def _traffic_options(sc: TrafficScenario, spec: SinglePOMDPPolicy | MultiModelPOMDPPolicy) -> dict[str, Any]:
    return {
        "c_max": sc.c_max,
        "discount": sc.discount,
        "boundary": sc.boundary,
        "t4": sc.t4,
        "with_light": spec.with_light,
        "solve_observations": spec.solve_observations,
        "beliefs": spec.beliefs,
        "solver_seed": spec.solver_seed,
        "tolerance": spec.tolerance,
    }


def _traffic_decider(
    sc: TrafficScenario, spec: SinglePOMDPPolicy | MultiModelPOMDPPolicy, pair: str, cache: PolicyCache
) -> tuple[str, POMDP, AlphaVectorPolicy]:
    t, _, o = pair.partition("/")
    model, policy = cache.traffic_policy(t, o, **_traffic_options(sc, spec))
    return pair, model, policy


def traffic_requests(arms: Sequence[Arm]) -> list[tuple[str, str, dict[str, Any]]]:
    """The distinct traffic POMDP policies the arms' controllers need: (transition, observation, options)."""
    found: dict[str, tuple[str, str, dict[str, Any]]] = {}
    for arm in arms:
        sc = arm.scenario
        if not isinstance(sc, TrafficScenario):
            continue
        spec = sc.policy
        if not isinstance(spec, SinglePOMDPPolicy | MultiModelPOMDPPolicy):
            continue
        pairs = [f"{spec.transition}/{spec.observation}"] if isinstance(spec, SinglePOMDPPolicy) else spec.models
        for pair in pairs:
            t, _, o = pair.partition("/")
            options = _traffic_options(sc, spec)
            found.setdefault(json.dumps([t, o, options], sort_keys=True), (t, o, options))
    return list(found.values())


def _solve_traffic(root: str, transition: str, observation: str, options: dict[str, Any]) -> tuple[str, int, float]:
    """Solve one traffic policy into the cache at ``root`` (in a worker process, on one BLAS thread:
    the processes are the parallelism; each with the machine's BLAS threads would spin against the
    others — measured: the eight solves took 2.1 times as long)."""
    from threadpoolctl import threadpool_limits  # type: ignore[import-untyped]

    started = time.perf_counter()
    with threadpool_limits(limits=1):
        _model, policy = PolicyCache(Path(root)).traffic_policy(transition, observation, **options)
    return f"{transition}/{observation}", len(policy), time.perf_counter() - started


def solve_traffic_policies(arms: Sequence[Arm], cache: PolicyCache, *, workers: int, progress: bool = False) -> int:
    """Solve, several at once (``workers`` processes), the traffic policies the arms need and the
    cache lacks — each is an independent Perseus solve of a minute or less — with a progress bar and
    an estimate when ``progress``; returns how many were solved. With one worker, or one policy to
    solve, nothing is done here: :func:`prepare_arm` solves it as it comes."""
    missing = [r for r in traffic_requests(arms) if not cache.has_traffic_policy(r[0], r[1], **r[2])]
    if workers < 2 or len(missing) < 2:
        return 0
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from ..workers import worker_context

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(missing), desc="solving traffic POMDPs", unit="policy", dynamic_ncols=True)
    try:
        with ProcessPoolExecutor(max_workers=min(workers, len(missing)), mp_context=worker_context()) as pool:
            futures = [pool.submit(_solve_traffic, str(cache.root), t, o, options) for t, o, options in missing]
            for future in as_completed(futures):
                pair, vectors, seconds = future.result()
                if bar is not None:
                    bar.set_postfix_str(f"{pair}: {vectors} vectors in {seconds:.0f} s")
                    bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    return len(missing)


def traffic_controller(sc: TrafficScenario, cache: PolicyCache, *, reference: bool = False) -> TrafficController:
    """The signal controller of a traffic scenario (solving or loading its POMDP policies;
    ``reference``: POMDP controllers with Groundhog 0.1's NumPy arithmetic)."""
    spec = sc.policy
    if isinstance(spec, FixedTimePolicy):
        return FixedTimeController(spec.k, actuated=spec.actuated)
    if isinstance(spec, ExternalPolicy):
        raise TypeError("an external controller is built from its factory (record.run.external), not here")
    pairs = [f"{spec.transition}/{spec.observation}"] if isinstance(spec, SinglePOMDPPolicy) else spec.models
    deciders = [_traffic_decider(sc, spec, pair, cache) for pair in pairs]
    model = deciders[0][1]
    start = model.uniform_belief() if sc.initial_belief == "uniform" else model.start_belief()
    if isinstance(spec, SinglePOMDPPolicy):
        return POMDPController(model, deciders[0][2], start=start, reference=reference)
    return MultiModelPOMDP(deciders, arbitration=spec.arbitration, start=start, reference=reference)


def swarm_policies(scenario: SwarmScenario, grid: GridMap) -> list[ForagingPolicy[SwarmObservation]]:
    """One AT&E search FSM per robot of a swarm scenario (call ``reset(rng=...)`` before use)."""
    return [
        ATESearch(swarm_knowledge(scenario, grid, i), ate_options(scenario, p))
        for i, p in enumerate(scenario.personalities)
    ]


def swarm_knowledge(scenario: SwarmScenario, grid: GridMap, robot: int) -> SwarmKnowledge:
    """What robot ``robot`` of a swarm scenario knows before a trial."""
    return SwarmKnowledge(
        width=grid.width,
        height=grid.height,
        home_cells=grid.home,
        home_pos=grid.home_pos,
        init_pos=grid.robots[robot],
        perception_range=scenario.perception_range,
        battery_size=scenario.battery_size,
        personality=scenario.personalities[robot],
        footprint=scenario.footprint,
    )


def ate_options(scenario: SwarmScenario, personality: int) -> ATEOptions:
    """The AT&E switches of a robot of ``personality`` in ``scenario`` (the scenario's fields of the same names)."""
    fields = {f.name for f in dataclasses.fields(ATEOptions)} - {"listen"}
    return ATEOptions(listen=listens(personality), **{name: getattr(scenario, name) for name in sorted(fields)})
