"""Solved MDP and POMDP policies, cached on disk and keyed by a hash of the model and solver settings.

What is *built* from a policy (a decision-maker in its lookup form) is kept per process by
:class:`record.run.resources.Resources`, not here.

Solving one 5x5 model takes well under a second, so nothing solved is committed: the first trial
that needs a policy solves it, and every later one (in any process) loads it from
``$GROUNDHOG_CACHE/policies/<key>.npz`` (default ``~/.cache/groundhog``). Files are plain numpy
archives read with ``allow_pickle=False``; a file that does not load is solved again.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

import numpy as np

from policies.fullmap import FullMapKnowledge, FullMapMDP, Solution, policy_iteration, value_iteration
from policies.pomdp import POMDP, AlphaVectorPolicy, sample_beliefs, solve_perseus
from policies.traffic import traffic_pomdp

__all__ = ["PolicyCache", "default_cache_dir"]

_MODEL_VERSION = "fullmap-mdp/1"
_TRAFFIC_VERSION = "traffic-pomdp/1"


def default_cache_dir() -> Path:
    env = os.environ.get("GROUNDHOG_CACHE")
    if env:
        return Path(env)
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "groundhog"


class PolicyCache:
    """Solve-or-load for full-map MDP policies.

    Args:
        root: cache directory (default :func:`default_cache_dir`).
    """

    def __init__(self, root: Path | None = None) -> None:
        self.root = Path(root) if root is not None else default_cache_dir()
        self._memory: dict[str, tuple[FullMapMDP, Solution]] = {}
        self._traffic: dict[str, AlphaVectorPolicy] = {}
        #: Called with a line of text before and after a long solve (the CLI prints it).
        self.announce: Callable[[str], None] | None = None

    @staticmethod
    def key(
        knowledge: FullMapKnowledge,
        grab_probs: tuple[float, float],
        *,
        reward_fallthrough: float,
        solver: str,
        gamma: float,
        epsilon: float,
        max_iterations: int,
    ) -> str:
        facts = {k: v for k, v in asdict(knowledge).items() if not k.startswith("_")}
        # init_pos does not change the MDP; keep it out so every start cell shares a policy.
        facts.pop("init_pos", None)
        spec = {
            "model": _MODEL_VERSION,
            "knowledge": facts,
            "grab_probs": list(grab_probs),
            "reward_fallthrough": reward_fallthrough,
            "solver": solver,
            "gamma": gamma,
            "epsilon": epsilon,
            "max_iterations": max_iterations,
        }
        blob = json.dumps(spec, sort_keys=True, separators=(",", ":")).encode()
        return hashlib.sha256(blob).hexdigest()[:32]

    def solve(
        self,
        knowledge: FullMapKnowledge,
        grab_probs: tuple[float, float],
        *,
        reward_fallthrough: float = 0.0,
        solver: str = "value-iteration",
        gamma: float = 0.9,
        epsilon: float = 1.0,
        max_iterations: int = 10000,
    ) -> tuple[FullMapMDP, Solution]:
        """The MDP and its solution, from memory, disk, or solved now (and stored)."""
        key = self.key(
            knowledge,
            grab_probs,
            reward_fallthrough=reward_fallthrough,
            solver=solver,
            gamma=gamma,
            epsilon=epsilon,
            max_iterations=max_iterations,
        )
        hit = self._memory.get(key)
        if hit is not None:
            return hit
        mdp = FullMapMDP(knowledge, grab_probs, reward_fallthrough=reward_fallthrough)
        path = self.root / "policies" / f"{key}.npz"
        solution = self._load(path, mdp.num_states)
        if solution is None:
            if solver == "value-iteration":
                solution = value_iteration(mdp, gamma=gamma, epsilon=epsilon, max_iterations=max_iterations)
            elif solver == "policy-iteration":
                solution = policy_iteration(mdp, gamma=gamma, max_iterations=max_iterations)
            else:
                raise ValueError(f"unknown solver {solver!r}")
            self._store(path, solution)
        self._memory[key] = (mdp, solution)
        return mdp, solution

    def traffic_policy(
        self,
        transition: str,
        observation: str,
        *,
        c_max: int,
        discount: float,
        boundary: str = "saturate",
        t4: str = "corrected",
        with_light: bool = False,
        solve_observations: str = "normalised",
        beliefs: int = 1000,
        solver_seed: int = 0,
        tolerance: float = 1e-6,
    ) -> tuple[POMDP, AlphaVectorPolicy]:
        """A traffic decision-maker's POMDP and its Perseus policy, from memory, disk or solved now.

        The belief set is half from random walks from the start state and half from the uniform
        belief (the policy must serve both the point start and well-mixed beliefs).
        """
        spec = {
            "model": _TRAFFIC_VERSION, "transition": transition, "observation": observation, "c_max": c_max,
            "discount": discount, "boundary": boundary, "t4": t4, "with_light": with_light,
            "solve_observations": solve_observations, "solver": "perseus", "beliefs": beliefs,
            "solver_seed": solver_seed, "tolerance": tolerance,
        }  # fmt: skip
        key = hashlib.sha256(json.dumps(spec, sort_keys=True, separators=(",", ":")).encode()).hexdigest()[:32]
        model = traffic_pomdp(
            transition, observation, c_max=c_max, with_light=with_light, boundary=boundary,  # type: ignore[arg-type]
            t4=t4, observations=solve_observations, discount=discount,  # type: ignore[arg-type]
        )  # fmt: skip
        hit = self._traffic.get(key)
        if hit is not None:
            return model, hit
        path = self.root / "policies" / f"traffic-{key}.npz"
        policy = None
        try:
            with np.load(path, allow_pickle=False) as f:
                policy = AlphaVectorPolicy(f["vectors"], f["actions"])
            if policy.n_states != model.n_states:
                policy = None
        except (OSError, KeyError, ValueError):
            policy = None
        if policy is None:
            rng = np.random.default_rng(solver_seed)
            half = max(beliefs // 2, 1)
            points = np.vstack([
                sample_beliefs(model, half, rng, start=model.start_belief()),
                sample_beliefs(model, beliefs - half, rng, start=model.uniform_belief()),
            ])  # fmt: skip
            points = np.unique(np.round(points, 12), axis=0)
            if self.announce is not None:
                self.announce(f"solving the {transition}/{observation} POMDP (c_max {c_max}, Perseus, "
                              f"{len(points)} beliefs); cached for later runs")  # fmt: skip
            solution = solve_perseus(model, beliefs=points, tol=tolerance, seed=solver_seed)
            policy = solution.policy
            if self.announce is not None:
                self.announce(f"  {len(policy)} vectors in {solution.seconds:.1f} s")
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
            try:
                with os.fdopen(fd, "wb") as f:
                    np.savez(f, vectors=policy.vectors, actions=policy.actions)
                os.replace(tmp, path)
            except BaseException:
                Path(tmp).unlink(missing_ok=True)
                raise
        self._traffic[key] = policy
        return model, policy

    @staticmethod
    def _load(path: Path, num_states: int) -> Solution | None:
        try:
            with np.load(path, allow_pickle=False) as f:
                sol = Solution(pi=f["pi"], V=f["V"], Q=f["Q"], iterations=int(f["iterations"]))
        except (OSError, KeyError, ValueError):
            return None
        if sol.pi.shape != (num_states,) or sol.Q.shape[0] != num_states:
            return None
        return sol

    @staticmethod
    def _store(path: Path, sol: Solution) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as f:
                np.savez(f, pi=sol.pi, V=sol.V, Q=sol.Q, iterations=np.int64(sol.iterations))
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
