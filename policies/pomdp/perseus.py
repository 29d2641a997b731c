"""Point-based POMDP value iteration: Perseus (Spaan & Vlassis 2005) over a sampled belief set.

The value function is a set of α-vectors that is a *lower bound* of V* throughout: it starts
from the single vector min R / (1 − γ) — not from R, which is a lower bound only when rewards are
non-negative (the pitfall that stopped one public solver after two stages on the traffic model).
Each iteration backs up every belief of the set against the previous vectors (one vectorised
point-based backup per belief), then, as Perseus does, picks beliefs at random among those not
yet improved and adds the backed-up vector of each (or keeps the old best one where the backup is
no better), until every belief's value has not decreased. Iterations stop when no belief's value
rises by more than ``tol``.

:func:`grow_perseus` solves on a belief set that doubles each time it converges, starting each
set from the vectors of the one before (which are lower bounds on it too): an anytime solve, stopped
by a time limit or a target as SARSOP is, with no belief-set size to choose beforehand.

Beliefs (:func:`sample_beliefs`) come from random walks with uniformly random actions from the
start belief, observations drawn from the model; the corners of the simplex and the start and
uniform beliefs are always included.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Any, Literal

import numpy as np

from ..errors import ModelError
from .alpha_vectors import AlphaVectorPolicy
from .model import POMDP, belief_update

__all__ = [
    "PerseusSolution",
    "blind_policies",
    "check_perseus_policy",
    "grow_perseus",
    "point_backup",
    "sample_beliefs",
    "solve_perseus",
]


@dataclass(frozen=True)
class PerseusSolution:
    """The policy, iterations run, whether ``tol`` was reached, and the start belief's value per iteration."""

    policy: AlphaVectorPolicy
    iterations: int
    converged: bool
    history: list[float]
    beliefs: int
    seconds: float
    #: The largest gain a full backup of every belief point would still bring (the Bellman
    #: residual on the belief set) in the last iteration: at most ``tol`` when ``converged``.
    residual: float = float("nan")
    #: Whether the start belief's value reached the ``target`` the solve was given (and stopped there).
    reached: bool = False
    #: A growing solve's rounds (:func:`grow_perseus`), one per belief set: its size, the stages run
    #: on it, V(b0) after them, the seconds since the solve began, and whether that set converged.
    rounds: tuple[tuple[int, int, float, float, bool], ...] = ()


def sample_beliefs(
    model: POMDP, n: int, rng: np.random.Generator, *, start: np.ndarray | None = None, walk: int = 30
) -> np.ndarray:
    """``n`` beliefs reached by random walks (restarted every ``walk`` steps), plus corners, start, uniform."""
    S, A = model.n_states, model.n_actions
    b0 = model.start_belief() if start is None else np.asarray(start, dtype=float)
    out = [*np.eye(S), b0, model.uniform_belief()]  # rows of one identity (a fresh one per row held S² each)
    T, O = model.T, model.O
    b = b0
    s = draw(rng, b)
    k = 0
    while len(out) < n + S + 2:
        if k == walk:
            b, k = b0, 0
            s = draw(rng, b)
        a = int(rng.integers(A))
        s = draw(rng, T[a, s])
        o = draw(rng, O[a, s])
        b, _ = belief_update(model, b, a, o)
        out.append(b)
        k += 1
    beliefs = np.unique(np.round(np.array(out), 12), axis=0)
    return beliefs


def draw(rng: np.random.Generator, p: np.ndarray) -> int:
    """An index drawn with probabilities ``p`` (a valid distribution): the draw of
    ``rng.choice(len(p), p=p)`` — NumPy's algorithm (the cumulative sums, scaled by the last, and one
    uniform searched from the right), the same number and the same state after, without ``choice``'s
    checks of ``p``, which cost most of its time."""
    cdf = p.cumsum()
    cdf /= cdf[-1]
    return int(cdf.searchsorted(rng.random(), side="right"))


#: Models with at least this many states whose transitions are at most this dense are backed up
#: through sparse matrices (Tag: 870 states, 0.25 % of T non-zero). Smaller or denser models — the
#: traffic POMDPs among them — keep the dense products, whose rounding their recorded policies have.
SPARSE_STATES = 200
SPARSE_DENSITY = 0.05
#: A dense model's per-(action, observation) matrices are kept for the solve up to this many entries
#: in all (32 MB); larger ones are made anew for each stage.
DENSE_PREPARED = 4_000_000


class _Backup:
    """The point-based backup of a model, its per-(action, observation) matrices prepared once.

    For a set of α-vectors V (K, S) and each action a and observation o, the projections are
    g_ao^k(s) = γ Σ_s' T(a, s, s') O(a, s', o) α_k(s'), a (K, S) array. Dense models compute them
    with dense products; large sparse ones with the sparse matrices T(a) ∘ O(a, ·, o), and the
    beliefs — mostly zeros in such models — as a sparse matrix too.
    """

    def __init__(self, model: POMDP, beliefs: np.ndarray) -> None:
        T, O = model.T, model.O
        A, S, Z = O.shape
        self.model, self.beliefs = model, beliefs
        self.sparse = S >= SPARSE_STATES and np.count_nonzero(T) <= SPARSE_DENSITY * T.size
        if self.sparse:
            from scipy import sparse

            rows = [sparse.csr_matrix(T[a]) for a in range(A)]
            self.weights = [[rows[a].multiply(O[a, :, o][None, :]).tocsr() for o in range(Z)] for a in range(A)]
            self.points: Any = sparse.csr_matrix(beliefs)
            # b T(a) ∘ O(a, ·, o) for every belief — the unnormalised successor beliefs — fixed for the solve:
            # b · g_ao^k = γ (b T(a) ∘ O(a, ·, o)) · α_k, one sparse-dense product per (a, o) and stage.
            self.successors = [[(self.points @ self.weights[a][o]).tocsr() for o in range(Z)] for a in range(A)]
        # The dense products' right-hand sides (T(a) ∘ O(a, ·, o))ᵀ, made once where they are small:
        # the same arrays every stage, so the same products as making them anew each time.
        self.dense: list[list[np.ndarray]] | None = None
        if not self.sparse and A * Z * S * S <= DENSE_PREPARED:
            self.dense = [[(T[a] * O[a, :, o][None, :]).T for o in range(Z)] for a in range(A)]

    def projection(self, V: np.ndarray, a: int, o: int) -> np.ndarray:
        gamma = self.model.discount
        if self.sparse:
            return gamma * np.ascontiguousarray((self.weights[a][o] @ V.T).T)
        if self.dense is not None:
            return gamma * (V @ self.dense[a][o])
        T, O = self.model.T, self.model.O
        return gamma * (V @ (T[a] * O[a, :, o][None, :]).T)  # (K, S): γ Σ_s' T O α_k(s')

    def __call__(self, policy: AlphaVectorPolicy) -> tuple[np.ndarray, np.ndarray]:
        if self.sparse:
            return self._sparse(policy)
        model, beliefs = self.model, self.beliefs
        R = model.R
        A, _S, Z = model.O.shape
        V = policy.vectors
        N = len(beliefs)
        best_val = np.full(N, -np.inf)
        best_alpha = np.empty((N, model.n_states))
        best_action = np.zeros(N, dtype=np.int64)
        points = self.points if self.sparse else beliefs
        for a in range(A):
            alpha = np.repeat(R[a][None, :], N, axis=0)
            for o in range(Z):
                G = self.projection(V, a, o)
                k = (points @ G.T).argmax(axis=1)
                alpha += G[k]
            v = np.einsum("ns,ns->n", beliefs, alpha)
            better = v > best_val
            best_val[better] = v[better]
            best_alpha[better] = alpha[better]
            best_action[better] = a
        return best_alpha, best_action

    def _sparse(self, policy: AlphaVectorPolicy) -> tuple[np.ndarray, np.ndarray]:
        """The same backup for large sparse models: an action's value at a belief is
        b·R(a) + Σ_o max_k γ (b T(a) ∘ O(a, ·, o)) · α_k, so the projections g_ao^k are built only for
        the vectors that win at some belief under its best action."""
        model, V, gamma = self.model, policy.vectors, self.model.discount
        A, _S, Z = model.O.shape
        N = len(self.beliefs)
        value = np.asarray(self.points @ model.R.T)  # (N, A): b · R(a)
        best = np.empty((A, Z, N), dtype=np.int64)
        every = np.arange(N)
        for a in range(A):
            for o in range(Z):
                scores = gamma * np.asarray(self.successors[a][o] @ V.T)  # (N, K)
                best[a, o] = scores.argmax(axis=1)
                value[:, a] += scores[every, best[a, o]]
        action = value.argmax(axis=1)
        alpha = np.empty((N, model.n_states))
        for a in np.unique(action):
            rows = np.flatnonzero(action == a)
            alpha[rows] = model.R[a]
            for o in range(Z):
                used, which = np.unique(best[a, o, rows], return_inverse=True)
                alpha[rows] += self.projection(V[used], int(a), o)[which]
        return alpha, action.astype(np.int64)


def blind_policies(model: POMDP) -> AlphaVectorPolicy:
    """One α-vector per action: the discounted value of taking it at every step (γ < 1)."""
    T, R, gamma = model.T, model.R, model.discount
    eye = np.eye(model.n_states)
    vectors = np.array([np.linalg.solve(eye - gamma * T[a], R[a]) for a in range(model.n_actions)])
    return AlphaVectorPolicy(vectors, np.arange(model.n_actions, dtype=np.int64))


def point_backup(model: POMDP, policy: AlphaVectorPolicy, beliefs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The point-based backup of every belief: its new α-vector (N, S) and that vector's action (N,)."""
    return _Backup(model, beliefs)(policy)


def solve_perseus(
    model: POMDP,
    *,
    beliefs: np.ndarray | None = None,
    n_beliefs: int = 1000,
    seed: int = 0,
    tol: float = 1e-5,
    max_iterations: int = 5000,
    start: np.ndarray | None = None,
    progress: Callable[[int, int, float], None] | None = None,
    stopping: Literal["residual", "stage"] = "residual",
    time_limit: float | None = None,
    initial: Literal["floor", "blind"] | AlphaVectorPolicy = "floor",
    target: float | None = None,
) -> PerseusSolution:
    """Perseus from a lower bound: min R / (1 − γ), or the blind policies' values.

    Args:
        beliefs: the belief set (N, S); default: :func:`sample_beliefs` with ``n_beliefs`` and ``seed``.
        tol: stop when no belief's value improves by more than this in an iteration.
        start: the belief whose value is tracked in ``history`` (default: the model's start belief).
        progress: called with (iteration, number of vectors, value at the start belief).
        stopping: ``residual`` (sound): stop when the last stage improved no belief by more than
            ``tol`` *and* no belief's own backup would gain more than ``tol``; ``stage``: the first
            condition alone — what this package used before, kept because the traffic study's
            recorded policies were solved with it. It can stop early: with rewards ≥ 0 the floor is
            0, and a first vector worth 0 at every belief ends the solve at V = 0 (``cheese.95``).
        time_limit: seconds after which no new stage starts (the result is then not ``converged``;
            its vectors are still a lower bound of the optimal value).
        initial: the first vector set — ``floor``, the one vector min R / (1 − γ) (what the traffic
            study's policies were solved from), or ``blind``, one vector per action a: the value of
            taking a for ever whatever is observed, α_a = (I − γ T_a)⁻¹ R_a (as SARSOP starts): a
            lower bound as well, and much nearer the optimum where rewards are mostly costs (Tag),
            so the first stages do not crawl up from the floor; or an :class:`AlphaVectorPolicy` to
            go on from — vectors that are already lower bounds, such as an earlier solve's of the
            same model (:func:`grow_perseus` passes each belief set's to the next); any other
            vectors void the guarantee that the result is a lower bound.
        target: stop as soon as the start belief's value reaches it — an upper bound less the gap
            wanted (:func:`~policies.pomdp.bounds.informed_upper_bound`): the policy is then within
            that gap of the optimum at the start belief (``reached``), whether or not it converged.
    """
    if not model.discount < 1:
        raise ModelError(
            f"discount {model.discount:g}: Perseus values an endless run, which needs a discount below 1 "
            "(undiscounted, the value is unbounded and a first stage can look converged); solve a "
            "finite horizon with the exact solver instead (solve_exact(model, horizon=H))"
        )
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    if beliefs is None:
        beliefs = sample_beliefs(model, n_beliefs, rng, start=start)
    b_start = model.start_belief() if start is None else np.asarray(start, dtype=float)
    gamma = model.discount
    if isinstance(initial, AlphaVectorPolicy):
        policy = initial
    elif initial == "blind":
        policy = blind_policies(model)
    elif initial == "floor":
        floor = float(model.R.min()) / (1.0 - gamma) if gamma < 1 else float(model.R.min())
        policy = AlphaVectorPolicy(np.full((1, model.n_states), floor), np.zeros(1, dtype=np.int64))
    else:
        raise ValueError(f"initial must be 'floor' or 'blind', got {initial!r}")
    history: list[float] = []
    values = beliefs @ policy.vectors.T
    old = values.max(axis=1)
    backup = _Backup(model, beliefs)
    for iteration in range(1, max_iterations + 1):
        new_alpha, new_action = backup(policy)
        backed = np.einsum("ns,ns->n", beliefs, new_alpha)
        residual = float((backed - old).max())
        old_best = values.argmax(axis=1)
        todo = np.ones(len(beliefs), dtype=bool)
        current = np.full(len(beliefs), -np.inf)
        vectors, actions = [], []
        while todo.any():
            left = todo.nonzero()[0]
            i = int(left[rng.integers(left.size)])  # rng.choice(left)'s draw, without its checks
            if backed[i] >= old[i]:
                alpha, action = new_alpha[i], int(new_action[i])
            else:
                k = int(old_best[i])
                alpha, action = policy.vectors[k], int(policy.actions[k])
            vectors.append(alpha)
            actions.append(action)
            current = np.maximum(current, beliefs @ alpha)
            todo &= current < old - 1e-12 * (1.0 + np.abs(old))  # (matvec and matmul round differently)
            todo[i] = False
        policy = AlphaVectorPolicy(np.array(vectors), np.array(actions))
        values = beliefs @ policy.vectors.T
        improvement = float((current - old).max())
        old = values.max(axis=1)
        history.append(policy.value(b_start))
        if progress is not None:
            progress(iteration, len(policy), history[-1])
        # Converged only when no belief's own backup would gain more than tol: a stage that improved
        # nothing because one backed-up vector happened to cover every belief is not a fixed point
        # (with rewards ≥ 0 the floor is 0, and a first vector worth 0 everywhere ended the solve).
        if improvement <= tol and (residual <= tol or stopping == "stage"):
            return PerseusSolution(
                policy,
                iteration,
                True,
                history,
                len(beliefs),
                time.perf_counter() - t0,
                residual,
                target is not None and history[-1] >= target,
            )
        if target is not None and history[-1] >= target:
            return PerseusSolution(
                policy, iteration, False, history, len(beliefs), time.perf_counter() - t0, residual, True
            )
        if time_limit is not None and time.perf_counter() - t0 >= time_limit:
            return PerseusSolution(policy, iteration, False, history, len(beliefs), time.perf_counter() - t0, residual)
    return PerseusSolution(policy, max_iterations, False, history, len(beliefs), time.perf_counter() - t0, residual)


def grow_perseus(
    model: POMDP,
    *,
    n_beliefs: int = 1000,
    max_beliefs: int = 100_000,
    seed: int = 0,
    tol: float = 1e-5,
    max_iterations: int = 5000,
    progress: Callable[[int, int, float], None] | None = None,
    time_limit: float | None = None,
    initial: Literal["floor", "blind"] = "floor",
    target: float | None = None,
) -> PerseusSolution:
    """Perseus on a growing belief set: ``n_beliefs`` sampled, solved until it converges, then twice
    as many (the same walks and more: :func:`sample_beliefs` with the same ``seed``) solved from the
    vectors found — and so on up to ``max_beliefs`` (or until the walks reach no new beliefs), until
    ``time_limit`` seconds, ``target`` at the start belief or ``max_iterations`` stages in all.

    Every vector stays a lower bound of the optimal value whichever set it was backed up on, so the
    policy at any stop is a lower bound, and a larger set only adds to it. ``converged`` is whether
    the last set converged; ``rounds`` lists each set's size, stages, V(b0), seconds since the start
    and whether it converged; ``history`` and ``progress`` count stages over all sets.
    """
    if n_beliefs < 1 or max_beliefs < n_beliefs:
        raise ValueError(f"need 1 <= n_beliefs <= max_beliefs, got {n_beliefs} and {max_beliefs}")
    t0 = time.perf_counter()
    policy: Literal["floor", "blind"] | AlphaVectorPolicy = initial
    history: list[float] = []
    rounds: list[tuple[int, int, float, float, bool]] = []
    n, stages = n_beliefs, 0
    solution: PerseusSolution | None = None
    while True:
        left = None if time_limit is None else time_limit - (time.perf_counter() - t0)
        beliefs = sample_beliefs(model, n, np.random.default_rng(seed))
        if solution is not None and len(beliefs) <= solution.beliefs:
            break  # the walks reach no new beliefs (a small model): nothing to grow
        solution = solve_perseus(
            model,
            beliefs=beliefs,
            seed=seed,
            tol=tol,
            max_iterations=max_iterations - stages,
            progress=None if progress is None else partial(_after, progress, stages),
            time_limit=left,
            initial=policy,
            target=target,
        )
        stages += solution.iterations
        history += solution.history
        policy = solution.policy
        rounds.append(
            (solution.beliefs, solution.iterations, solution.history[-1], time.perf_counter() - t0, solution.converged)
        )
        out_of_time = time_limit is not None and time.perf_counter() - t0 >= time_limit
        if n >= max_beliefs or stages >= max_iterations or out_of_time or not solution.converged or solution.reached:
            break
        n = min(2 * n, max_beliefs)
    return PerseusSolution(
        solution.policy,
        stages,
        solution.converged,
        history,
        solution.beliefs,
        time.perf_counter() - t0,
        solution.residual,
        solution.reached,
        tuple(rounds),
    )


def _after(
    progress: Callable[[int, int, float], None], before: int, iteration: int, vectors: int, value: float
) -> None:
    """``progress`` told a stage's number counted over every belief set, not within its own."""
    progress(before + iteration, vectors, value)


def check_perseus_policy(model: POMDP, policy: AlphaVectorPolicy) -> str | None:
    """Why ``policy`` cannot be a Perseus solution of ``model`` — or None if it can be.

    Perseus starts from the constant vector min R / (1 − γ) and every later vector is a backup of
    lower bounds, so every entry of every vector lies in [min R / (1 − γ), max R / (1 − γ)]; every
    action is one of the model's. A stored policy outside these bounds was changed. (The bounds do
    not pin the values down: a change within them is caught only by the cache's own hash.)
    """
    if policy.n_states != model.n_states:
        return f"α-vectors over {policy.n_states} states, but the model has {model.n_states}"
    if np.any((policy.actions < 0) | (policy.actions >= model.n_actions)):
        return f"an action outside 0..{model.n_actions - 1}"
    gamma = model.discount
    if gamma < 1:
        low, high = float(model.R.min()) / (1.0 - gamma), float(model.R.max()) / (1.0 - gamma)
        slack = 1e-9 * (1.0 + max(abs(low), abs(high)))
        if policy.vectors.min() < low - slack or policy.vectors.max() > high + slack:
            return (
                f"α-vector entries in [{policy.vectors.min():.6g}, {policy.vectors.max():.6g}], outside the "
                f"model's bounds [{low:.6g}, {high:.6g}]"
            )
    return None
