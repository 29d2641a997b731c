"""Upper bounds on the optimal value of a POMDP, to report beside a solver's lower bound.

* :func:`mdp_upper_bound` — the value of the fully observable MDP underlying the POMDP bounds its
  optimal value from above at every belief: V*(b) ≤ Σ_s b(s) V_MDP(s) (knowing the state can only
  help). Loose where information matters (Tiger: the MDP never has to listen), tight where it does
  not.
* :func:`informed_upper_bound` — the fast informed bound (Hauskrecht, "Value-function
  approximations for partially observable Markov decision processes", JAIR 2000): one vector per
  action, Q(s, a) = R(a, s) + γ Σ_z max_a' Σ_s' T(a, s, s') O(a, s', z) Q(s', a'), and
  V*(b) ≤ max_a Σ_s b(s) Q(s, a). It lets the decision after each observation depend on that
  observation only, not on the whole belief — an optimism between the MDP's and the truth, never
  above the MDP bound (with observations that reveal the state the two are equal).

Point-based solvers such as Perseus, started below the optimum, give lower bounds (every α-vector
is the value of some policy), so a lower and an upper bound bracket V*(b0) — the interval
``groundhog pomdp solve`` reports.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .model import POMDP

__all__ = ["INFORMED_BOUND_WORK", "informed_upper_bound", "mdp_upper_bound"]

#: The most entries :func:`informed_upper_bound` keeps: nonzero entries of its (A·Z·S, S) table of
#: T(a, s, s') O(a, s', z) — at most nnz(T)·Z — and of its (A·Z·S, A) table of each sweep (8 bytes
#: each). TagAvoid needs 2.8e5 and 6.5e5; a dense model of S states S² of the first.
INFORMED_BOUND_WORK = 20_000_000
#: Up to this many entries (1.6 MB: the small models) that table is kept dense instead of sparse — as fast
#: there, and a small solve then does without scipy.sparse, whose import takes 0.1–0.3 s.
DENSE_INFORMED = 200_000


def mdp_upper_bound(
    model: POMDP, *, tol: float = 1e-9, max_iterations: int = 100_000, horizon: int | None = None
) -> np.ndarray:
    """Per-state values U with V*(b) ≤ b · U for every belief b.

    Value iteration on the underlying MDP (Q(s, a) = R(a, s) + γ Σ_s' T(a, s, s') V(s')), stopped
    when the sup-norm change δ is at most ``tol``; the returned U adds γδ/(1 − γ), so it bounds
    V_MDP (and hence V*) from above even though value iteration has not quite converged. With
    ``horizon`` H the bound is of the H-step value: exactly H sweeps from 0, the H-step value of the
    MDP, which no H-step POMDP policy exceeds (for any discount, 1 included). With γ = 1 and no
    horizon the iteration runs ``max_iterations`` sweeps and its last values are returned.
    """
    gamma = model.discount
    T, R = model.T, model.R
    V = np.zeros(model.n_states)
    if horizon is not None:
        for _ in range(horizon):
            V = (R + gamma * np.einsum("ast,t->as", T, V)).max(axis=0)
        return V
    for _ in range(max_iterations):
        new = (R + gamma * np.einsum("ast,t->as", T, V)).max(axis=0)
        delta = float(np.abs(new - V).max())
        V = new
        if delta <= tol and gamma < 1:
            return V + gamma * delta / (1.0 - gamma)
    return V


def informed_upper_bound(
    model: POMDP, *, tol: float = 1e-9, max_iterations: int = 100_000, horizon: int | None = None
) -> np.ndarray | None:
    """The fast informed bound: ``Q`` of shape (S, A) with V*(b) ≤ max_a (b · Q[:, a]) for every
    belief b, or None for a model whose tables pass :data:`INFORMED_BOUND_WORK` entries (the MDP
    bound is then all there is).

    Iterated from 0 as :func:`mdp_upper_bound` is, stopped when the sup-norm change δ is at most
    ``tol`` and raised by γδ/(1 − γ), so it bounds the fixed point even before convergence; with
    ``horizon`` H, exactly H sweeps: the bound of the H-step optimum (any discount).
    """
    A, S, Z = model.n_actions, model.n_states, model.n_observations
    if int(np.count_nonzero(model.T)) * Z > INFORMED_BOUND_WORK or A * Z * S * A > INFORMED_BOUND_WORK:
        return None
    gamma = model.discount
    # M[(a, z, s), s'] = T(a, s, s') O(a, s', z): where action a from s leads, seen as observation z
    M: Any
    if A * Z * S * S <= DENSE_INFORMED:
        M = (model.T[:, None, :, :] * np.moveaxis(model.O, 2, 1)[:, :, None, :]).reshape(A * Z * S, S)
    else:  # sparse: a state leads to few others in most models (and scipy.sparse takes 0.1-0.3 s to import)
        from scipy import sparse

        blocks = []
        for a in range(A):
            Ta = sparse.csr_matrix(model.T[a])
            blocks += [Ta.multiply(model.O[a][:, z][None, :]) for z in range(Z)]
        M = sparse.vstack(blocks, format="csr")
    reward = model.R.T  # (S, A)

    def sweep(Q: np.ndarray) -> np.ndarray:
        best = np.asarray(M @ Q).reshape(A, Z, S, A).max(axis=3)  # each observation's best next action
        return reward + gamma * best.sum(axis=1).T

    Q = np.zeros((S, A))
    if horizon is not None:
        for _ in range(horizon):
            Q = sweep(Q)
        return Q
    for _ in range(max_iterations):
        new = sweep(Q)
        delta = float(np.abs(new - Q).max())
        Q = new
        if delta <= tol and gamma < 1:
            return Q + gamma * delta / (1.0 - gamma)
    return Q
