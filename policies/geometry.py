"""Grid geometry every foraging policy uses: the Chebyshev distance and the move-to-goal direction.

Compiled (:mod:`policies.jit`), so the swarm's compiled rules and the Python decision-makers call
the same functions.
"""

from __future__ import annotations

import numpy as np

from .actions import DELTAS
from .jit import njit

__all__ = ["chebyshev", "move_toward"]

# Direction code for (sign dx + 1, sign dy + 1).
_DIR_OF_SIGN = np.zeros((3, 3), dtype=np.int64)
for _k, (_dx, _dy) in enumerate(DELTAS):
    _DIR_OF_SIGN[_dx + 1, _dy + 1] = _k


@njit
def chebyshev(ax: int, ay: int, bx: int, by: int) -> int:
    """Chebyshev distance max(|dx|, |dy|) between two cells."""
    return max(abs(ax - bx), abs(ay - by))


@njit
def move_toward(x: int, y: int, gx: int, gy: int) -> int:
    """Move-to-goal helper: the action moving by (sign(gx - x), sign(gy - y)); STAY when there."""
    sx = int(gx > x) - int(gx < x)
    sy = int(gy > y) - int(gy < y)
    return int(_DIR_OF_SIGN[sx + 1, sy + 1])
