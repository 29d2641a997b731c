"""Offline solvers for the full-map MDP: the original's value iteration and policy iteration.

:func:`value_iteration` reproduces the dissertation code's variant exactly (spec ``foraging.md``
§3.3, §9 B13): V starts at 0; each sweep is a Jacobi update (Q from the previous sweep's V), only
admissible actions of non-terminal states are evaluated, ties between actions go to the highest
action index (the ``>=`` comparison), inadmissible and terminal entries of Q stay 0 and terminal
states keep action 0; the loop stops when ``max(1e-6, max |V_new - V|) < epsilon`` with
``epsilon = 1.0`` — a loose threshold, so the policy is not fully converged, which is exactly
what produced the published numbers.

:func:`policy_iteration` is the textbook algorithm (exact evaluation by a sparse linear solve,
full greedy improvement sweep, stop when the policy is stable) — the corrected form of Alg. 3.2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .model import FullMapMDP, ModelOutcomes

__all__ = ["Solution", "policy_iteration", "value_iteration"]


@dataclass(frozen=True)
class Solution:
    """A solved MDP: policy ``pi`` (S,), state values ``V`` (S,), action values ``Q`` (S, A)."""

    pi: np.ndarray
    V: np.ndarray
    Q: np.ndarray
    iterations: int


def _q_values(out: ModelOutcomes, V: np.ndarray, gamma: float) -> np.ndarray:
    # Same operation order as the original: q = 0; q += p1*(r1+γV1); q += p2*(r2+γV2).
    return out.p1 * (out.r1 + gamma * V[out.next1]) + out.p2 * (out.r2 + gamma * V[out.next2])


def _greedy(Q: np.ndarray, admissible: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Best value and the highest-index maximising admissible action of every row."""
    masked = np.where(admissible, Q, -np.inf)
    reversed_best = np.argmax(masked[:, ::-1], axis=1)
    pi = Q.shape[1] - 1 - reversed_best
    best = masked[np.arange(Q.shape[0]), pi]
    return best, pi


def value_iteration(
    mdp: FullMapMDP,
    *,
    gamma: float = 0.9,
    epsilon: float = 1.0,
    max_iterations: int = 10000,
) -> Solution:
    """Solve ``mdp`` with the original's value iteration (see the module docstring)."""
    if not 0.0 < gamma < 1.0:
        raise ValueError(f"gamma must be in (0, 1), got {gamma}")
    if epsilon <= 0.0:
        raise ValueError(f"epsilon must be positive, got {epsilon}")
    out = mdp.outcomes()
    admissible = mdp.admissible()
    live = ~mdp.terminal()
    S, A = admissible.shape
    V = np.zeros(S)
    Q = np.zeros((S, A))
    pi = np.zeros(S, dtype=np.int64)
    iterations = 0
    while iterations < max_iterations:
        iterations += 1
        Q_all = _q_values(out, V, gamma)
        best, greedy_pi = _greedy(Q_all, admissible)
        V_new = np.where(live, best, 0.0)
        Q = np.where(admissible & live[:, None], Q_all, 0.0)
        pi = np.where(live, greedy_pi, 0).astype(np.int64)
        max_diff = max(1e-6, float(np.max(np.abs(V - V_new))))
        V = V_new
        if max_diff < epsilon:
            break
    return Solution(pi=pi, V=V, Q=Q, iterations=iterations)


def policy_iteration(
    mdp: FullMapMDP,
    *,
    gamma: float = 0.9,
    max_iterations: int = 1000,
) -> Solution:
    """Solve ``mdp`` exactly by policy iteration (evaluation by sparse linear solve)."""
    from scipy.sparse import csr_matrix, identity
    from scipy.sparse.linalg import spsolve

    out = mdp.outcomes()
    admissible = mdp.admissible()
    live = ~mdp.terminal()
    S, _A = admissible.shape
    rows = np.arange(S)
    # Start from the first admissible action of every state.
    pi = np.argmax(admissible, axis=1).astype(np.int64)
    pi[~live] = 0
    V = np.zeros(S)
    iterations = 0
    while iterations < max_iterations:
        iterations += 1
        n1, n2 = out.next1[rows, pi], out.next2[rows, pi]
        q1, q2 = out.p1[rows, pi], out.p2[rows, pi]
        live_f = live.astype(float)
        P = csr_matrix(
            (np.concatenate([q1 * live_f, q2 * live_f]), (np.tile(rows, 2), np.concatenate([n1, n2]))),
            shape=(S, S),
        )
        R = (q1 * out.r1[rows, pi] + q2 * out.r2[rows, pi]) * live_f
        V = spsolve((identity(S, format="csr") - gamma * P).tocsc(), R)
        Q_all = _q_values(out, V, gamma)
        best, greedy_pi = _greedy(Q_all, admissible)
        # Keep the current action unless another is strictly better (guarantees termination).
        current = Q_all[rows, pi]
        improve = live & (best > current + 1e-9)
        new_pi = np.where(improve, greedy_pi, pi)
        if np.array_equal(new_pi, pi):
            break
        pi = new_pi
    Q = np.where(admissible & live[:, None], _q_values(out, V, gamma), 0.0)
    return Solution(pi=pi, V=np.where(live, V, 0.0), Q=Q, iterations=iterations)
