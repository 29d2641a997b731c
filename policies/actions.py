"""Actions and compass directions shared by every foraging policy and world.

Numbering follows the dissertation's code (docs/models.md, “Full-map foraging world”): directions are numbered
counter-clockwise in 45° steps starting at East, with North = +y, and move action *k* moves in
direction *k*. The compiled geometry of moves (``move_toward``, ``chebyshev``) is in
:mod:`policies.geometry`.
"""

from __future__ import annotations

from collections.abc import Iterable
from enum import IntEnum, unique

import numpy as np

__all__ = ["DELTAS", "DX", "DY", "MOVE_ACTIONS", "Action", "Direction", "HomeArea"]


@unique
class Direction(IntEnum):
    """Compass direction; also the value of a heading (0 = unset)."""

    NONE = 0
    E = 1
    NE = 2
    N = 3
    NW = 4
    W = 5
    SW = 6
    S = 7
    SE = 8


@unique
class Action(IntEnum):
    """The 11 actions of the foraging worlds."""

    STAY = 0
    MOVE_E = 1
    MOVE_NE = 2
    MOVE_N = 3
    MOVE_NW = 4
    MOVE_W = 5
    MOVE_SW = 6
    MOVE_S = 7
    MOVE_SE = 8
    GRAB = 9
    DROP = 10


#: (dx, dy) of each direction code 0..8.
DELTAS: tuple[tuple[int, int], ...] = (
    (0, 0),
    (1, 0),
    (1, 1),
    (0, 1),
    (-1, 1),
    (-1, 0),
    (-1, -1),
    (0, -1),
    (1, -1),
)

MOVE_ACTIONS: tuple[Action, ...] = tuple(Action(k) for k in range(1, 9))

#: DELTAS as arrays, for compiled rules: ``DX[k], DY[k]`` of direction k.
DX = np.array([d[0] for d in DELTAS], dtype=np.int64)
DY = np.array([d[1] for d in DELTAS], dtype=np.int64)


_FEW = 8  # allowed values up to which comparing with each beats building a table


def _members(values: np.ndarray, allowed: frozenset[int]) -> np.ndarray:
    """Whether each integer of ``values`` is in ``allowed`` (compared with each allowed value when
    they are few, as a home's are, else a lookup table: ``np.isin`` costs more than the summary it
    serves on arrays this small)."""
    if values.size == 0 or not allowed:
        return np.zeros(values.shape, dtype=bool)
    if len(allowed) <= _FEW:
        return (values[..., None] == np.fromiter(allowed, dtype=np.int64, count=len(allowed))).any(axis=-1)
    low = min(int(values.min()), min(allowed))
    table = np.zeros(max(int(values.max()), max(allowed)) - low + 1, dtype=bool)
    table[[a - low for a in allowed]] = True
    return table[values - low]


class HomeArea:
    """The home region and the original's "at home" test (docs/models.md, “Full-map foraging world”).

    A cell is home when its x is among the home cells' xs and its y among their ys — membership
    per coordinate, which equals cell membership for the rectangular and single-cell homes of
    every map used. Every world, policy, importer and summary asks this one test.
    """

    __slots__ = ("cells", "xs", "ys")

    def __init__(self, cells: Iterable[tuple[int, int]]) -> None:
        self.cells = tuple(cells)
        self.xs = frozenset(c[0] for c in self.cells)
        self.ys = frozenset(c[1] for c in self.cells)

    def contains(self, x: int, y: int) -> bool:
        """Whether (x, y) is home."""
        return x in self.xs and y in self.ys

    def contains_all(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """:meth:`contains` of every cell (xs[k], ys[k]), as a boolean array."""
        return _members(np.asarray(xs), self.xs) & _members(np.asarray(ys), self.ys)

    def __repr__(self) -> str:
        return f"HomeArea({list(self.cells)!r})"
