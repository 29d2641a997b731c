"""Seeded weighted sampling shared by the stochastic policies.

Every draw comes from a ``numpy.random.Generator`` handed to the policy in ``reset``; nothing here
creates a generator.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["weighted_index"]


def weighted_index(rng: np.random.Generator, weights: Sequence[float]) -> int:
    """Index *i* drawn with probability ``weights[i] / sum(weights)`` from one uniform draw.

    Raises:
        ValueError: if the weights do not have a positive sum.
    """
    total = 0.0
    for w in weights:
        total += w
    if not total > 0.0:
        raise ValueError(f"weights must have a positive sum, got {list(weights)!r}")
    u = rng.random() * total
    acc = 0.0
    last = 0
    for i, w in enumerate(weights):
        if w > 0.0:
            acc += w
            last = i
            if u < acc:
                return i
    return last
