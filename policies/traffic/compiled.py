"""The arithmetic of the POMDP traffic controllers, compiled and in one fixed order.

A POMDP controller (one model) and a multi-model controller (k models) do the same three things
each step, and both do them here, on one :class:`Deciders` record of stacked arrays:

* **vote** (:func:`best_actions`) — each model's best α-vector at its own belief, α · b summed
  state by state in state order, in single precision (the vote is most of a step's cost, and
  single precision halves it; values agree with double precision to about 1e-6
  relative, so only actions whose values tie at that level, where either is as good as the
  other, can be decided differently); the first of equal values wins (NumPy's ``argmax`` rule).
  A state the belief gives probability 0 adds exactly ``±0`` and is skipped.
* **belief update** (:func:`update_beliefs`, eq. 3.11) — b'(s') ∝ O(o | s', a) Σ_s b(s) T(s' | s, a),
  sums in state order; the normaliser is the model's likelihood P(o | b, a); a model for which the
  observation is impossible keeps its belief.
* **BUM and tally** (:func:`bum_update`, :func:`tally`, shared with the multi-model MDP robot in
  :mod:`policies.tally`) — b'(ξ) ∝ b(ξ) · P(o | b_ξ, a; ξ) in model
  order, unchanged when every product is 0 (as :func:`policies.bum.bum_update`, bit for bit); plain
  (``mv``) or BUM-weighted (``wmv``) votes per action, the lowest action index on ties.

Summing in a fixed order makes a trial the same bytes on every machine; NumPy's products (which
Groundhog 0.1 used, and :mod:`.control` keeps as its ``reference`` arithmetic) sum in the order of
whatever BLAS kernel the machine has, so their last bits — and the BUM weights an episode prints —
could differ from one CPU to another.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ..jit import njit
from ..pomdp.alpha_vectors import AlphaVectorPolicy
from ..pomdp.model import POMDP
from ..tally import bum_update, tally

__all__ = [
    "Deciders",
    "best_actions",
    "bum_update",
    "deciders",
    "queue_counts",
    "queue_means",
    "tally",
    "update_beliefs",
]


class Deciders(NamedTuple):
    """k POMDP decision-makers stacked: ``T[j, a, s, s']``, ``O[j, a, o, s']`` (observation
    first, so one observation's row is contiguous), ``V[j, s, v]`` (α-vectors transposed, in
    single precision, padded with zeros past ``n[j]``), ``actions[j, v]`` and ``n[j]`` the
    number of vectors of model j."""

    T: np.ndarray
    O: np.ndarray
    V: np.ndarray
    actions: np.ndarray
    n: np.ndarray


def deciders(models: Sequence[POMDP], policies: Sequence[AlphaVectorPolicy]) -> Deciders:
    """The stacked arrays of ``models`` and their ``policies``."""
    k, S = len(models), models[0].n_states
    n_max = max(len(p) for p in policies)
    V = np.zeros((k, S, n_max), dtype=np.float32)
    actions = np.zeros((k, n_max), dtype=np.int64)
    for j, p in enumerate(policies):
        V[j, :, : len(p)] = p.vectors.T
        actions[j, : len(p)] = p.actions
    T = np.ascontiguousarray(np.stack([m.T for m in models]), dtype=float)
    O = np.ascontiguousarray(np.stack([np.moveaxis(m.O, 2, 1) for m in models]), dtype=float)
    n = np.array([len(p) for p in policies], dtype=np.int64)
    return Deciders(T, O, np.ascontiguousarray(V), actions, n)


def queue_counts(n_states: int, c_max: int) -> np.ndarray:
    """``counts[s]`` = (m, n), the queue lengths of traffic state s (with or without the light)."""
    side = c_max + 1
    idx = np.arange(n_states) % (side * side)
    return np.stack([idx // side, idx % side], axis=1).astype(float)


@njit
def fixed_time_light(light: int, t: int, period: int, actuated: bool, last: int) -> int:
    """The fixed-time controller's light at step ``t``: switched every ``period`` steps, or — when
    ``actuated`` — when the closed direction's sensor read high and the open one's none at the last
    step (``last``: its joint observation 3 · o_NS + o_EW, −1 before the first)."""
    if actuated:
        if last >= 0:
            ns, ew = last // 3, last % 3
            open_, closed = (ns, ew) if light == 0 else (ew, ns)
            if closed == 2 and open_ == 0:
                return 1 - light
        return light
    if t > 0 and t % period == 0:
        return 1 - light
    return light


@njit
def best_actions(d: Deciders, B: np.ndarray, votes: np.ndarray, acc: np.ndarray) -> None:
    """``votes[j]``: the action of model j's best α-vector at its belief ``B[j]`` (``acc``: scratch of
    at least max(n) single-precision values)."""
    V = d.V
    for j in range(B.shape[0]):
        nv = d.n[j]
        for v in range(nv):
            acc[v] = np.float32(0.0)
        for s in range(B.shape[1]):
            b = np.float32(B[j, s])
            if b != 0.0:
                row = V[j, s]
                for v in range(nv):
                    acc[v] += row[v] * b
        best = 0
        for v in range(1, nv):
            if acc[v] > acc[best]:
                best = v
        votes[j] = d.actions[j, best]


@njit
def update_beliefs(d: Deciders, B: np.ndarray, action: int, observation: int, likelihoods: np.ndarray) -> None:
    """Every model's belief after ``action`` and ``observation`` (eq. 3.11), in place;
    ``likelihoods[j]`` = P(o | b_j, a) (0: impossible, belief kept)."""
    S = B.shape[1]
    pred = np.empty(S)
    for j in range(B.shape[0]):
        T = d.T[j, action]
        for s2 in range(S):
            pred[s2] = 0.0
        for s in range(S):
            b = B[j, s]
            if b != 0.0:
                row = T[s]
                for s2 in range(S):
                    pred[s2] += b * row[s2]
        o = d.O[j, action, observation]
        total = 0.0
        for s2 in range(S):
            pred[s2] *= o[s2]
            total += pred[s2]
        likelihoods[j] = total
        if total > 0.0:
            for s2 in range(S):
                B[j, s2] = pred[s2] / total


@njit
def queue_means(counts: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:
    """``out[j]`` = (E[m], E[n]) under belief ``B[j]`` (``counts``: :func:`queue_counts`), summed in
    state order."""
    for j in range(B.shape[0]):
        em = 0.0
        en = 0.0
        for s in range(B.shape[1]):
            em += B[j, s] * counts[s, 0]
            en += B[j, s] * counts[s, 1]
        out[j, 0] = em
        out[j, 1] = en
