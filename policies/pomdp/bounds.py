"""An upper bound on the optimal value of a POMDP, to report beside a solver's lower bound.

The value of the fully observable MDP underlying a POMDP bounds the POMDP's optimal value from
above at every belief: V*(b) ≤ Σ_s b(s) V_MDP(s) (knowing the state can only help). Point-based
solvers such as Perseus, started below the optimum, give lower bounds (every α-vector is the value
of some policy), so the two together bracket V*(b0) — the interval ``groundhog pomdp solve``
reports. The bound is loose where information matters (Tiger: the MDP never has to listen), tight
where it does not.
"""

from __future__ import annotations

import numpy as np

from .model import POMDP

__all__ = ["mdp_upper_bound"]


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
