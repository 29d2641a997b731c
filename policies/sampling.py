"""Seeded weighted sampling shared by the stochastic policies.

Every draw comes from a draw stream (:mod:`policies.draws`) over the ``numpy.random.Generator``
handed to the policy in ``reset``; nothing here creates a generator. Compiled, so compiled search
loops and the Python faces of the policies call the same rule.
"""

from __future__ import annotations

import numpy as np

from .draws import Draws, next_double
from .jit import njit

__all__ = ["NO_POSITIVE_WEIGHT", "weighted_index"]

#: :func:`weighted_index`'s answer when the weights do not have a positive sum.
NO_POSITIVE_WEIGHT = -2


@njit
def weighted_index(draws: Draws, k: int, weights: np.ndarray, n: int) -> int:
    """Index *i* < ``n`` drawn with probability ``weights[i] / sum(weights[:n])`` from one uniform
    draw (``Generator.random()``) of stream ``k``: the first *i* whose running sum exceeds
    ``u · total``, the last positive weight when rounding leaves ``u · total`` past the sum.

    Returns −1 when the stream ran out, :data:`NO_POSITIVE_WEIGHT` (nothing drawn) when the weights
    do not have a positive sum.
    """
    total = 0.0
    for i in range(n):
        total += weights[i]
    if not total > 0.0:
        return NO_POSITIVE_WEIGHT
    u = next_double(draws, k)
    if u < 0.0:
        return -1
    u *= total
    acc = 0.0
    last = 0
    for i in range(n):
        w = weights[i]
        if w > 0.0:
            acc += w
            last = i
            if u < acc:
                return i
    return last
