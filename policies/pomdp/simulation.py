"""Monte Carlo evaluation of an α-vector policy: the average discounted reward (ADR).

The measure the POMDP literature reports for point-based solvers (Pineau et al. 2003; Spaan &
Vlassis 2005): ``runs`` episodes of ``steps`` steps from a state drawn from the start belief; in
every step the policy acts on its belief (the action of its best α-vector), the world draws the
next state from T and an observation from O, and the belief is updated by Bayes' rule; the
discounted sum of rewards R(s, a) is averaged over the runs. All runs advance together, one array
operation per step and action.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .alpha_vectors import AlphaVectorPolicy
from .model import POMDP

__all__ = ["Evaluation", "simulate", "terminal_states"]


@dataclass(frozen=True)
class Evaluation:
    """The average discounted reward over ``runs`` runs and its standard error."""

    adr: float
    standard_error: float
    runs: int
    steps: int


def _draw(probabilities: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One index per row of ``probabilities`` (rows sum to 1), by inverse transform."""
    cumulative = np.cumsum(probabilities, axis=1)
    u = rng.random((len(probabilities), 1)) * cumulative[:, -1:]
    return np.minimum((cumulative <= u).sum(axis=1), probabilities.shape[1] - 1)


def terminal_states(model: POMDP, *, atol: float = 1e-9) -> np.ndarray:
    """The states a run ends in when asked to stop at the goal: those from which every action resets
    to the start belief (Hallway's goal: the files encode "episode over" as a reset), and absorbing
    states whose best reward is 0 — no action leaves them and none earns anything, so the best a
    policy can do there is nothing for ever (Tag's "tagged", where every reward is 0; TagAvoid's,
    where moving still costs 1 and ``Catch`` costs nothing)."""
    T, R = model.T, model.R
    start = model.start_belief()
    resets = np.all(np.abs(T - start[None, None, :]).max(axis=2) <= atol, axis=0)
    stay = np.all(np.abs(np.diagonal(T, axis1=1, axis2=2) - 1.0) <= atol, axis=0)
    absorbing = stay & (np.abs(R.max(axis=0)) <= atol)
    return resets | absorbing


def simulate(
    model: POMDP,
    policy: AlphaVectorPolicy,
    *,
    runs: int,
    steps: int,
    rng: np.random.Generator,
    stop_at_terminal: bool = False,
) -> Evaluation:
    """The policy's average discounted reward on ``model`` over ``runs`` runs of ``steps`` steps;
    with ``stop_at_terminal`` a run ends on entering one of :func:`terminal_states` (how Hallway,
    Tag and similar benchmarks are usually scored)."""
    if runs < 1 or steps < 1:
        raise ValueError(f"runs and steps must be at least 1, got {runs} and {steps}")
    if policy.n_states != model.n_states:
        raise ValueError(f"the policy's vectors are over {policy.n_states} states, the model has {model.n_states}")
    T, O, R = model.T, model.O, model.R
    start = model.start_belief()
    beliefs = np.tile(start, (runs, 1))
    states = _draw(beliefs, rng)
    total = np.zeros(runs)
    weight = 1.0
    alive = np.ones(runs, dtype=bool)
    terminal = terminal_states(model) if stop_at_terminal else np.zeros(model.n_states, dtype=bool)
    alive &= ~terminal[states]
    for _ in range(steps):
        if not alive.any():
            break
        actions = policy.actions[np.argmax(beliefs @ policy.vectors.T, axis=1)]
        total += weight * R[actions, states] * alive
        weight *= model.discount
        states = _draw(T[actions, states], rng)
        alive &= ~terminal[states]
        observations = _draw(O[actions, states], rng)
        for a in np.unique(actions):
            idx = np.flatnonzero(actions == a)
            joint = (beliefs[idx] @ T[a]) * O[a][:, observations[idx]].T
            norm = joint.sum(axis=1, keepdims=True)
            beliefs[idx] = joint / np.where(norm > 0, norm, 1.0)
    spread = float(total.std(ddof=1)) if runs > 1 else math.nan
    return Evaluation(float(total.mean()), spread / math.sqrt(runs), runs, steps)
