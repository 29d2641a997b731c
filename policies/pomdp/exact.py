"""Exact POMDP value iteration over α-vectors with incremental pruning (dissertation §3.4).

One epoch (a dynamic-programming backup of the set Γ) builds, for every action a and
observation o, the projected vectors::

    g^{a,o}_k(s) = R(s, a) / |Ω| + γ Σ_{s'} T(s' | s, a) O(o | s', a) α_k(s')

then Γ^a = prune(… prune(prune(G^{a,o_1} ⊕ G^{a,o_2}) ⊕ G^{a,o_3}) …) (⊕ the cross sum) and
Γ' = prune(∪_a Γ^a) — Zhang & Liu's incremental pruning, the exact method the dissertation ran
through SolvePOMDP. ``prune`` keeps exactly the vectors that are strictly best somewhere on the
belief simplex: duplicates and pointwise-dominated vectors go first, then Lark's filter proves
each remaining candidate useful with a witness belief found by a linear program (scipy's HiGHS),
or drops it.

:func:`solve_exact` runs epochs from Γ_0 = {0} — after h epochs Γ is the exact horizon-h value
function — until a fixed horizon, or until two successive sets match vector for vector within
``tol`` (then |V_h − V_{h−1}| ≤ tol everywhere on the simplex). With two states the useful
vectors are found exactly without linear programs (the upper envelope of lines), so Tiger
converges in seconds; with more states every candidate costs an LP, which limits this solver to
small models (the traffic model's c_max = 1 is already slow in Python); larger models need
:mod:`policies.pomdp.perseus`. A vector counts as useful when it beats all others by more than
``prune_tol`` (1e-6, in value units) somewhere: with this margin the pruned set sizes equal
pomdp-solve's on Tiger (59 vectors at horizon 20).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import ModelError
from .alpha_vectors import AlphaVectorPolicy
from .model import POMDP

__all__ = ["ExactSolution", "dp_backup", "prune", "solve_exact"]


@dataclass(frozen=True)
class ExactSolution:
    """The value function reached, the epochs run, whether it converged, and |Γ| per epoch."""

    policy: AlphaVectorPolicy
    epochs: int
    converged: bool
    counts: list[int]


def _dedupe(vectors: np.ndarray, actions: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    # Lexicographic order makes the kept representative independent of the input order.
    order = np.lexsort(vectors.T[::-1])
    vectors, actions = vectors[order], actions[order]
    keep = np.ones(len(vectors), dtype=bool)
    if len(vectors) > 1:
        same = np.all(np.abs(np.diff(vectors, axis=0)) <= tol, axis=1)
        keep[1:] = ~same
    return vectors[keep], actions[keep]


#: Elements of one block of a pairwise comparison (the n × n × S array is never made whole).
_BLOCK = 1 << 22


def _rows_per_block(n: int, width: int) -> int:
    return max(1, _BLOCK // max(1, n * width))


def _pointwise(vectors: np.ndarray, actions: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Drop every vector that another one dominates componentwise (compared a block of rows at a
    time, so memory stays bounded however many vectors a backup makes)."""
    n, S = vectors.shape
    if n < 2:
        return vectors, actions
    dominated = np.zeros(n, dtype=bool)
    step = _rows_per_block(n, S)
    for start in range(0, n, step):
        rows = np.arange(start, min(n, start + step))
        ge = np.all(vectors[rows, None, :] >= vectors[None, :, :] - tol, axis=2)  # ge[k, j]: rows[k] ≥ j everywhere
        ge[np.arange(len(rows)), rows] = False
        dominated |= ge.any(axis=0)
    return vectors[~dominated], actions[~dominated]


class _OutOfTime(Exception):
    """The time limit passed in the middle of an epoch."""


def _check(deadline: float | None) -> None:
    if deadline is not None and time.perf_counter() >= deadline:
        raise _OutOfTime


def _witness(alpha: np.ndarray, others: np.ndarray) -> tuple[float, np.ndarray]:
    """max_b min_w (α − w)·b over the simplex: the margin by which α beats ``others`` somewhere."""
    from scipy.optimize import linprog

    S = alpha.shape[0]
    c = np.zeros(S + 1)
    c[-1] = -1.0
    a_ub = np.hstack([others - alpha, np.ones((len(others), 1))])
    a_eq = np.zeros((1, S + 1))
    a_eq[0, :S] = 1.0
    bounds = [(0.0, None)] * S + [(None, None)]
    res = linprog(c, A_ub=a_ub, b_ub=np.zeros(len(others)), A_eq=a_eq, b_eq=[1.0], bounds=bounds, method="highs")
    if res.status != 0:  # pragma: no cover - the LP is always feasible and bounded
        raise RuntimeError(f"witness LP failed: {res.message}")
    return float(-res.fun), res.x[:S]


def _envelope_margins(lines: np.ndarray, idx: list[int]) -> np.ndarray:
    """For the upper-envelope lines ``idx`` (in order over p ∈ [0, 1]), each one's margin over the rest."""
    a, c = lines[idx, 0], lines[idx, 1] - lines[idx, 0]  # value = a + c·p
    k = len(idx)
    margins = np.empty(k)
    for j in range(k):
        if k == 1:
            margins[j] = np.inf
            continue
        if j == 0:
            q = 0.0
        elif j == k - 1:
            q = 1.0
        else:  # where the two neighbours meet once j is gone
            q = float(np.clip((a[j - 1] - a[j + 1]) / (c[j + 1] - c[j - 1]), 0.0, 1.0))
        others = [i for i in (j - 1, j + 1) if 0 <= i < k]
        margins[j] = a[j] + c[j] * q - max(a[i] + c[i] * q for i in others)
    return margins


def _prune_two_states(vectors: np.ndarray, actions: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact pruning for |S| = 2: the upper envelope of lines over b = (1 − p, p), p ∈ [0, 1].

    Lines whose slopes differ by no more than 1e-12 (relative) are parallel for this purpose — over
    p ∈ [0, 1] they differ by a constant to within 1e-12 — and of each such group only the one with
    the highest intercept can be on the envelope. The group is formed first, and its best line
    chosen, before any is compared with the hull: deciding pair by pair in slope order let a flat
    line with the higher intercept come second and be dropped under rounding noise.
    """
    a = vectors[:, 0]
    c = vectors[:, 1] - vectors[:, 0]
    order = np.argsort(c, kind="stable").tolist()
    lines: list[int] = []
    start = 0
    while start < len(order):
        end = start + 1
        base = c[order[start]]
        while end < len(order) and c[order[end]] - base <= 1e-12 * max(1.0, abs(base)):
            end += 1
        group = order[start:end]
        lines.append(max(group, key=lambda i: (a[i], -i)))  # highest intercept (first index on ties)
        start = end
    hull: list[int] = []
    for i in lines:
        while len(hull) >= 2:
            j, k = hull[-2], hull[-1]
            # k is useless if i overtakes j no later than k does
            if (a[j] - a[i]) * (c[k] - c[j]) <= (a[j] - a[k]) * (c[i] - c[j]):
                hull.pop()
            else:
                break
        hull.append(i)
    # keep the part of the envelope over [0, 1]
    while len(hull) >= 2 and (a[hull[0]] - a[hull[1]]) / (c[hull[1]] - c[hull[0]]) <= 0.0:
        hull.pop(0)
    while len(hull) >= 2 and (a[hull[-2]] - a[hull[-1]]) / (c[hull[-1]] - c[hull[-2]]) >= 1.0:
        hull.pop()
    while True:
        margins = _envelope_margins(vectors, hull)
        worst = int(np.argmin(margins))
        if margins[worst] > tol or len(hull) == 1:
            break
        hull.pop(worst)
    keep = sorted(hull)
    return vectors[keep], actions[keep]


def prune(
    vectors: np.ndarray, actions: np.ndarray, *, tol: float = 1e-6, deadline: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The parsimonious subset: vectors best by more than ``tol`` at some belief (Lark's filter);
    ``deadline`` (``time.perf_counter()``): raise ``_OutOfTime`` once it passes."""
    vectors = np.asarray(vectors, dtype=float)
    actions = np.asarray(actions, dtype=np.int64)
    vectors, actions = _dedupe(vectors, actions, tol)
    n, S = vectors.shape
    if S == 2 and n > 1:
        return _prune_two_states(vectors, actions, tol)
    vectors, actions = _pointwise(vectors, actions, tol)
    n, S = vectors.shape
    if n <= 1:
        return vectors, actions
    todo = list(range(n))
    kept: list[int] = []
    # Cheap witnesses first: the best vector at every corner of the simplex is useful.
    for s in range(S):
        if not todo:
            break
        k = _best(vectors, todo, np.eye(S)[s])
        if k not in kept:
            kept.append(k)
            todo.remove(k)
    while todo:
        _check(deadline)
        i = todo[-1]
        margin, b = _witness(vectors[i], vectors[kept])
        if margin <= tol:
            todo.pop()
            continue
        k = _best(vectors, todo, b)
        kept.append(k)
        todo.remove(k)
    kept.sort()
    return vectors[kept], actions[kept]


def _best(vectors: np.ndarray, candidates: list[int], b: np.ndarray) -> int:
    """The candidate best at ``b``; ties broken lexicographically (so the choice is a real witness)."""
    vals = vectors[candidates] @ b
    top = np.flatnonzero(vals >= vals.max() - 1e-12)
    if len(top) == 1:
        return candidates[int(top[0])]
    tied = [candidates[int(t)] for t in top]
    return max(tied, key=lambda j: tuple(vectors[j]))


def _cross_sum(a: tuple[np.ndarray, np.ndarray], b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    va, aa = a
    return (va[:, None, :] + b[None, :, :]).reshape(-1, va.shape[1]), np.repeat(aa, len(b))


def dp_backup(
    model: POMDP, policy: AlphaVectorPolicy, *, tol: float = 1e-6, deadline: float | None = None
) -> AlphaVectorPolicy:
    """One exact dynamic-programming backup of ``policy`` by incremental pruning (``deadline``: as
    :func:`prune`)."""
    T, O, R, gamma = model.T, model.O, model.R, model.discount
    A, _S, Z = O.shape
    V = policy.vectors
    all_vectors, all_actions = [], []
    for a in range(A):
        acc: tuple[np.ndarray, np.ndarray] | None = None
        for o in range(Z):
            M = T[a] * O[a, :, o][None, :]  # (s, s')
            G = R[a][None, :] / Z + gamma * (V @ M.T)
            _check(deadline)
            G, _ = prune(G, np.full(len(G), a), tol=tol, deadline=deadline)
            acc = (G, np.full(len(G), a)) if acc is None else prune(*_cross_sum(acc, G), tol=tol, deadline=deadline)
        assert acc is not None
        all_vectors.append(acc[0])
        all_actions.append(acc[1])
    vectors, actions = prune(np.vstack(all_vectors), np.concatenate(all_actions), tol=tol, deadline=deadline)
    return AlphaVectorPolicy(vectors, actions)


def _same(a: AlphaVectorPolicy, b: AlphaVectorPolicy, tol: float) -> bool:
    """Every vector of each set within ``tol`` (sup-norm) of one of the other (compared in blocks)."""
    if len(a) != len(b):
        return False
    va, vb = a.vectors, b.vectors
    column_min = np.full(len(vb), np.inf)
    step = _rows_per_block(len(vb), va.shape[1])
    for start in range(0, len(va), step):
        d = np.max(np.abs(va[start : start + step, None, :] - vb[None, :, :]), axis=2)
        if d.min(axis=1).max() > tol:
            return False
        column_min = np.minimum(column_min, d.min(axis=0))
    return bool(column_min.max() <= tol)


def solve_exact(
    model: POMDP,
    *,
    horizon: int | None = None,
    tol: float = 1e-6,
    max_epochs: int = 10_000,
    prune_tol: float = 1e-6,
    progress: Callable[[int, int], None] | None = None,
    time_limit: float | None = None,
) -> ExactSolution:
    """Exact value iteration from Γ_0 = {0}.

    Args:
        horizon: run exactly this many epochs (the finite-horizon value function); None: until
            convergence (``tol``) or ``max_epochs``.
        tol: convergence threshold on the vector sets (sup-norm).
        prune_tol: margin below which a vector counts as not useful.
        progress: called with (epoch, number of vectors) after every epoch.
        time_limit: seconds after which the solve stops — between epochs, or in the middle of one,
            which is then dropped: the result is the last whole epoch's, not ``converged``.
    """
    if horizon is None and not model.discount < 1:
        raise ModelError(
            f"discount {model.discount:g}: value iteration to convergence needs a discount below 1 "
            "(undiscounted, an endless run's value is unbounded); give a finite horizon"
        )
    started = time.perf_counter()
    policy = AlphaVectorPolicy(np.zeros((1, model.n_states)), np.zeros(1, dtype=np.int64))
    counts: list[int] = []
    limit = horizon if horizon is not None else max_epochs
    deadline = started + time_limit if time_limit is not None else None
    for epoch in range(1, limit + 1):
        try:
            new = dp_backup(model, policy, tol=prune_tol, deadline=deadline)
        except _OutOfTime:
            return ExactSolution(policy, epoch - 1, False, counts)
        counts.append(len(new))
        if progress is not None:
            progress(epoch, len(new))
        if horizon is None and _same(new, policy, tol):
            return ExactSolution(new, epoch, True, counts)
        policy = new
        if time_limit is not None and time.perf_counter() - started >= time_limit:
            return ExactSolution(policy, epoch, False, counts)
    return ExactSolution(policy, limit, horizon is not None, counts)
