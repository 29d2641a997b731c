"""Build the decision-makers a scenario asks for (the bridge between configs and ``policies``)."""

from __future__ import annotations

from typing import Any

from policies import ForagingFSM, FullMapKnowledge, MDPAgent, MultiModelMDP, SolvedModel, grab_model
from policies.ate import ATEOptions, ATESearch, SwarmKnowledge

from .maps import GridMap
from .policy_cache import PolicyCache
from .scenario import FSMPolicy, MDPPolicy, MultiModelMDPPolicy, PolicySpec, SwarmScenario
from .worlds.swarm import listens

__all__ = ["build_policy", "policy_name", "prepare_policy", "swarm_policies"]


def policy_name(scenario: Any) -> str:
    """Short name of a scenario's policy for the ``episode`` record (e.g. ``mm-mdp/wmv``, ``ate``)."""
    if isinstance(scenario, SwarmScenario):
        kinds = sorted({"ate" if listens(p) else "ate-baseline" for p in scenario.personalities})
        return "+".join(kinds)
    spec = scenario.policy
    if isinstance(spec, MultiModelMDPPolicy):
        return f"mm-mdp/{spec.arbitration}"
    if isinstance(spec, MDPPolicy):
        return f"mdp/{spec.model}"
    return f"fsm/{spec.selection}"


def _solve(
    spec: MDPPolicy | MultiModelMDPPolicy,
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


def build_policy(
    spec: PolicySpec, knowledge: FullMapKnowledge, cache: PolicyCache, *, reward_fallthrough: int = 0
) -> Any:
    """A fresh decision-maker for one robot (call ``reset(rng=...)`` before use)."""
    if isinstance(spec, FSMPolicy):
        return ForagingFSM(knowledge, selection=spec.selection)
    if isinstance(spec, MDPPolicy):
        model = _solve(spec, knowledge, spec.model, cache, reward_fallthrough)
        return MDPAgent(model.mdp, model.pi)
    if isinstance(spec, MultiModelMDPPolicy):
        models = [_solve(spec, knowledge, m, cache, reward_fallthrough) for m in spec.models]
        return MultiModelMDP(models, arbitration=spec.arbitration)
    raise TypeError(f"unknown policy spec {type(spec).__name__}")


def swarm_policies(scenario: SwarmScenario, grid: GridMap) -> list[ATESearch]:
    """One AT&E search FSM per robot of a swarm scenario (call ``reset(rng=...)`` before use)."""
    out = []
    for i, personality in enumerate(scenario.personalities):
        knowledge = SwarmKnowledge(
            width=grid.width,
            height=grid.height,
            home_cells=grid.home,
            home_pos=grid.home_pos,
            init_pos=grid.robots[i],
            perception_range=scenario.perception_range,
            battery_size=scenario.battery_size,
            personality=personality,
            footprint=scenario.footprint,
        )
        options = ATEOptions(
            listen=listens(personality),
            theta_g=scenario.theta_g,
            search_mpm=scenario.search_mpm,
            listen_rule=scenario.listen_rule,
            after_drop=scenario.after_drop,
            reached_latch=scenario.reached_latch,
            avoidance=scenario.avoidance,
        )
        out.append(ATESearch(knowledge, options))
    return out
