"""Decision-makers of the traffic-signal case study (dissertation Appendix A).

* :class:`FixedTimeController` — the baseline a real signal runs: switch the light every ``k``
  steps (k = 4); ``actuated`` switches instead when the closed direction's sensor reads high and
  the open one's reads none.
* :class:`POMDPController` — one POMDP (transition and observation model) with its α-vector
  policy and its own belief over the queues, updated by eq. 3.11 with every action and observation.
* :class:`MultiModelPOMDP` — one such decision-maker per known model pair ξ = (T, O) (T0–T3 ×
  O0–O1 in the study), each with its own belief b_ξ; every step each proposes π_ξ(b_ξ) and
  majority vote (``mv``) or weighted majority vote (``wmv``, weights = the BUM) picks the action
  (lowest action index on ties). After the observation every b_ξ is updated and the BUM by
  b'(ξ) ∝ b(ξ) · P(o | b_ξ, a; ξ) — the normaliser of that model's own belief update (eq. 4.5). A
  model whose likelihood is 0 is locked out for good; if every likelihood is 0 the BUM is kept.

The controllers only see observations: they never read the true queues.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..bum import bum_update
from ..errors import ModelError
from ..pomdp.alpha_vectors import AlphaVectorPolicy
from ..pomdp.model import POMDP
from . import compiled

__all__ = ["FixedTimeController", "MultiModelPOMDP", "POMDPController", "TrafficArbitration", "queue_means"]

TRAFFIC_ARBITRATIONS = ("mv", "wmv")


def queue_means(belief: np.ndarray, c_max: int) -> tuple[float, float]:
    """E[m], E[n] under a belief over the traffic states (with or without the light)."""
    side = c_max + 1
    q = np.asarray(belief).reshape(-1, side, side).sum(axis=0)
    r = np.arange(side)
    return float(q.sum(axis=1) @ r), float(q.sum(axis=0) @ r)


class FixedTimeController:
    """Switch the light every ``k`` steps (from l0), or on sensor readings when ``actuated``."""

    def __init__(self, k: int = 4, *, actuated: bool = False) -> None:
        if k < 1:
            raise ModelError(f"k must be at least 1, got {k}")
        self.k, self.actuated = k, actuated
        self.reset()

    def reset(self) -> None:
        self.t = 0
        self.light = 0
        self.last: int | None = None

    def act(self) -> int:
        last = -1 if self.last is None else self.last
        self.light = compiled.fixed_time_light(self.light, self.t, self.k, self.actuated, last)
        return self.light

    def observe(self, action: int, observation: int) -> None:
        self.light = action
        self.last = observation
        self.t += 1


class POMDPController:
    """One POMDP decision-maker: its belief, updated by eq. 3.11, and its α-vector policy.

    The arithmetic is :mod:`.compiled`'s (fixed summation order); ``reference=True`` keeps
    Groundhog 0.1's NumPy products, to re-simulate episodes recorded with them.
    """

    def __init__(
        self,
        model: POMDP,
        policy: AlphaVectorPolicy,
        *,
        start: np.ndarray | None = None,
        reference: bool = False,
    ) -> None:
        if policy.n_states != model.n_states:
            raise ModelError(f"policy has {policy.n_states} states, the model {model.n_states}")
        self.model, self.policy = model, policy
        self.reference = reference
        self.start = model.start_belief() if start is None else np.asarray(start, dtype=float)
        self.deciders = compiled.deciders([model], [policy])
        self._votes = np.zeros(1, dtype=np.int64)
        self._acc = np.zeros(len(policy), dtype=np.float32)
        self._likelihood = np.zeros(1)
        self.reset()

    def reset(self) -> None:
        self.B = self.start[None, :].copy()

    @property
    def belief(self) -> np.ndarray:
        """The controller's belief over the states."""
        return self.B[0]

    def act(self) -> int:
        if self.reference:
            return self.policy.action(self.B[0])
        compiled.best_actions(self.deciders, self.B, self._votes, self._acc)
        return int(self._votes[0])

    def observe(self, action: int, observation: int) -> float:
        """Update the belief; returns P(o | b, a) (0: the observation is impossible, belief kept)."""
        if not self.reference:
            compiled.update_beliefs(self.deciders, self.B, action, observation, self._likelihood)
            return float(self._likelihood[0])
        joint = (self.B[0] @ self.model.T[action]) * self.model.O[action, :, observation]
        p = float(joint.sum())
        if p > 0.0:
            self.B[0] = joint / p
        return p


@dataclass(frozen=True)
class TrafficArbitration:
    """This step's vote: each model's action, the BUM weights used, the tallies, the action chosen."""

    method: str
    votes: tuple[int, ...]
    weights: tuple[float, ...]
    scores: tuple[float, ...]
    chosen: int


class MultiModelPOMDP:
    """A multi-model POMDP (Alg. 4.3 / 4.4) over named (model, policy) decision-makers.

    The decision-makers' beliefs are one (k, S) array and their models and α-vectors are stacked
    (:class:`.compiled.Deciders`); votes, beliefs and the BUM are :mod:`.compiled`'s arithmetic, in
    double precision and a fixed order. ``reference=True`` keeps Groundhog 0.1's NumPy arithmetic
    (the vote in single precision, the products in BLAS order), to re-simulate episodes recorded
    with it.
    """

    def __init__(
        self,
        deciders: Sequence[tuple[str, POMDP, AlphaVectorPolicy]],
        *,
        arbitration: str,
        start: np.ndarray | None = None,
        reference: bool = False,
    ) -> None:
        if arbitration not in TRAFFIC_ARBITRATIONS:
            raise ModelError(f"arbitration must be one of {TRAFFIC_ARBITRATIONS}, got {arbitration!r}")
        if not deciders:
            raise ModelError("a multi-model POMDP needs at least one decision-maker")
        sizes = {m.n_states for _n, m, _p in deciders} | {p.n_states for _n, _m, p in deciders}
        if len(sizes) != 1:
            raise ModelError(f"decision-makers disagree on the number of states: {sorted(sizes)}")
        self.names = tuple(n for n, _m, _p in deciders)
        self.arbitration = arbitration
        self.models = [m for _n, m, _p in deciders]
        self.n_actions = self.models[0].n_actions
        k_max = max(len(p) for _n, _m, p in deciders)
        if reference:  # 0.1's stacked arrays, for its NumPy arithmetic only
            T = np.stack([m.T for m in self.models])  # (k, A, S, S)
            O = np.stack([m.O for m in self.models])  # (k, A, S, Z)
            self._T = [np.ascontiguousarray(T[:, a]) for a in range(T.shape[1])]  # per action (k, S, S)
            self._O = [np.ascontiguousarray(np.moveaxis(O[:, a], 2, 0)) for a in range(O.shape[1])]  # (Z, k, S)
            S = self.models[0].n_states
            # Shorter vector sets are padded with vectors worth -1e30 at every belief (never the best).
            self._V = np.full((len(deciders), k_max, S), -1e30, dtype=np.float32)
            self._A = np.zeros((len(deciders), k_max), dtype=np.int64)
            for j, (_n, _m, p) in enumerate(deciders):
                self._V[j, : len(p)] = p.vectors
                self._A[j, : len(p)] = p.actions
        self.start = self.models[0].start_belief() if start is None else np.asarray(start, dtype=float)
        self._rows = np.arange(len(deciders))
        self._counts: tuple[int, np.ndarray] | None = None
        self.reference = reference
        self.deciders = compiled.deciders(self.models, [p for _n, _m, p in deciders])
        self._votes = np.zeros(len(deciders), dtype=np.int64)
        self._acc = np.zeros(k_max, dtype=np.float32)
        self._likelihoods = np.zeros(len(deciders))
        self._scores = np.zeros(self.n_actions)
        self.reset()

    def reset(self) -> None:
        k = len(self.models)
        self.B = np.repeat(self.start[None, :], k, axis=0)
        self._w = np.full(k, 1.0 / k)
        self.weights: tuple[float, ...] = tuple(self._w.tolist())
        self.last: TrafficArbitration | None = None

    def votes(self) -> tuple[int, ...]:
        """Each decision-maker's action at its own belief."""
        if not self.reference:
            compiled.best_actions(self.deciders, self.B, self._votes, self._acc)
            return tuple(self._votes.tolist())
        values = np.matmul(self._V, self.B.astype(np.float32)[:, :, None])[:, :, 0]
        return tuple(self._A[self._rows, values.argmax(axis=1)].tolist())

    def act(self) -> int:
        votes = self.votes()
        if not self.reference:
            chosen = compiled.tally(self._votes, self._w, self.arbitration == "wmv", self._scores)
            self.last = TrafficArbitration(self.arbitration, votes, self.weights, tuple(self._scores.tolist()), chosen)
            return chosen
        scores = [0.0] * self.n_actions
        for v, w in zip(votes, self.weights, strict=True):
            scores[v] += w if self.arbitration == "wmv" else 1.0
        chosen = int(np.argmax(scores))
        self.last = TrafficArbitration(self.arbitration, votes, self.weights, tuple(scores), chosen)
        return chosen

    def observe(self, action: int, observation: int) -> None:
        if not self.reference:
            compiled.update_beliefs(self.deciders, self.B, action, observation, self._likelihoods)
            compiled.bum_update(self._w, self._likelihoods)
            self.weights = tuple(self._w.tolist())
            return
        predicted = np.matmul(self.B[:, None, :], self._T[action])[:, 0, :]
        joint = predicted * self._O[action][observation]
        likelihoods = joint.sum(axis=1)
        ok = likelihoods > 0.0  # an impossible observation leaves that model's belief as it was
        self.B[ok] = joint[ok] / likelihoods[ok, None]
        self.weights = bum_update(self.weights, likelihoods.tolist())

    def beliefs(self) -> np.ndarray:
        """Every decision-maker's belief, shape (k, S)."""
        return self.B

    def queue_means(self, c_max: int) -> np.ndarray:
        """E[m], E[n] of every decision-maker's belief, shape (k, 2)."""
        if self._counts is None or self._counts[0] != c_max:
            self._counts = (c_max, compiled.queue_counts(self.B.shape[1], c_max))
        if not self.reference:
            out = np.empty((self.B.shape[0], 2))
            compiled.queue_means(self._counts[1], self.B, out)
            return out
        return self.B @ self._counts[1]
