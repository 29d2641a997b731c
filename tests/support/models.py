"""Small POMDP models with known answers."""

from __future__ import annotations

import numpy as np

from policies.pomdp import POMDP


def tiger() -> POMDP:
    """Kaelbling, Littman and Cassandra's tiger problem (discount 0.95)."""
    T = np.zeros((3, 2, 2))
    T[0] = np.eye(2)
    T[1] = T[2] = 0.5
    O = np.zeros((3, 2, 2))
    O[0] = [[0.85, 0.15], [0.15, 0.85]]
    O[1] = O[2] = 0.5
    R = np.array([[-1, -1], [-100, 10], [10, -100]], float)
    return POMDP.from_arrays(
        T,
        O,
        R,
        0.95,
        states=("tiger-left", "tiger-right"),
        actions=("listen", "open-left", "open-right"),
        observations=("tiger-left", "tiger-right"),
    )
