"""The BUM update and the vote tally of every multi-model decision-maker, compiled.

The multi-model traffic controller (:mod:`policies.traffic`) and the multi-model MDP robot
(:mod:`policies.fullmap`) update their belief of the uncertainty model and count their models'
votes with these two functions, in their compiled trials and wherever they run step by step on
arrays. Both follow :func:`policies.bum.bum_update` and the tally of
:class:`policies.fullmap.MultiModelMDP` operation for operation — products and sums in model order,
the lowest action index on ties — so a compiled trial prints the same weights, bit for bit.
"""

from __future__ import annotations

import numpy as np

from .jit import njit

__all__ = ["bum_update", "tally"]


@njit
def bum_update(weights: np.ndarray, likelihoods: np.ndarray) -> None:
    """``b'_k = b_k l_k / Σ_j b_j l_j`` in place, summed in model order; unchanged if every
    product is zero."""
    total = 0.0
    for j in range(weights.shape[0]):
        total += weights[j] * likelihoods[j]
    if total <= 0.0:
        return
    for j in range(weights.shape[0]):
        weights[j] = weights[j] * likelihoods[j] / total


@njit
def tally(votes: np.ndarray, weights: np.ndarray, weighted: bool, scores: np.ndarray) -> int:
    """``scores[a]``: the votes for action a (each weighted by its model's BUM weight when
    ``weighted``); returns the action with the highest score, the lowest index on ties."""
    for a in range(scores.shape[0]):
        scores[a] = 0.0
    for j in range(votes.shape[0]):
        scores[votes[j]] += weights[j] if weighted else 1.0
    best = 0
    for a in range(1, scores.shape[0]):
        if scores[a] > scores[best]:
            best = a
    return best
