"""θ_G: where an AT&E robot searches (dissertation Alg. 4.6–4.7; docs/models.md, “AT&E search FSM”).

The map g starts uniform, 1 / (X · Y). For the robot's own memory, and — while it listens to what
it heard — for each memory heard in the order heard, a remembered success cell divides g by a
factor and a remembered failure cell multiplies it (then g is floored at 10⁻⁶). The factor of a
cell at Chebyshev distance d from the memory cell is ``|d − 1| + 1`` in the code at HEAD (the
peak is the ring around a success, not the success itself) and ``d + 1`` with ``theta_g =
"dissertation"``. A memory cell with a coordinate ≤ 0 counts as unset (the code's ``> 0`` test).

The search weight of a cell is g divided by its distance to the robot (g itself on the robot's
cell), and 0 within the perception range; a goal is drawn from the search weights with one
uniform draw over their running sum (x-major order, as the original flattens its maps).
"""

from __future__ import annotations

import numpy as np

from ..draws import Draws, next_double
from ..jit import njit

__all__ = ["apply_memory", "draw_goal", "search_weight", "theta_g_map", "visible_versus_elsewhere"]


@njit
def _factor(d: float, dissertation: bool) -> float:
    """The θ_G factor of a cell at Chebyshev distance d from a memory cell."""
    return d + 1.0 if dissertation else abs(d - 1.0) + 1.0


@njit
def apply_memory(g: np.ndarray, memory: np.ndarray, dissertation: bool) -> None:
    """Apply one memory to the map ``g``: divide around its success cell, multiply (floored at 10⁻⁶)
    around its failure cell. (Rows are walked as flat runs of y, distances in floating point — exact
    for cell coordinates — so the compiler can use vector instructions; each cell gets the same
    operations.)"""
    width, height = g.shape
    flat = g.reshape(width * height)
    sx, sy, fx, fy = memory[0], memory[1], memory[2], memory[3]
    if sx > 0 and sy > 0:
        for x in range(width):
            ax, row = float(abs(x - sx)), x * height
            for y in range(height):
                flat[row + y] = flat[row + y] / _factor(max(ax, abs(float(y) - sy)), dissertation)
    if fx > 0 and fy > 0:
        for x in range(width):
            ax, row = float(abs(x - fx)), x * height
            for y in range(height):
                flat[row + y] = max(flat[row + y] * _factor(max(ax, abs(float(y) - fy)), dissertation), 1e-6)


@njit
def theta_g_map(
    g: np.ndarray, memory: np.ndarray, heard: np.ndarray, n_heard: int, listening: bool, dissertation: bool
) -> None:
    """Fill ``g`` (x, y) with the θ_G map of the robot's ``memory`` and, if ``listening``, the first
    ``n_heard`` memories of ``heard`` (un-normalised)."""
    width, height = g.shape
    g[:, :] = 1.0 / (width * height)
    apply_memory(g, memory, dissertation)
    if listening:
        for k in range(n_heard):
            apply_memory(g, heard[k], dissertation)


@njit
def search_weight(g: np.ndarray, x: int, y: int, rx: int, ry: int) -> float:
    """g divided by the Chebyshev distance to the robot at (rx, ry) (g itself on its cell)."""
    d = max(abs(x - rx), abs(y - ry))
    return g[x, y] / (1.0 if d == 0 else float(d))


@njit
def visible_versus_elsewhere(
    g: np.ndarray, g_top: float, visible: np.ndarray, n_visible: int, rx: int, ry: int, perception_range: int
) -> bool:
    """The approach decision (B27): the largest g over the cells whose x is a visible food's x and
    whose y is a visible food's y, against the largest search weight outside the perception range
    and that cross; True when the visible side is at least as large.

    A search weight outside the range is g / d with d ≥ r + 1, so it is at most ``g_top / (r + 1)``
    (``g_top``: the largest g; division rounds monotonically): when the visible side reaches that
    bound the answer is True without computing the weights."""
    width, height = g.shape
    col = np.zeros(width, dtype=np.bool_)
    row = np.zeros(height, dtype=np.bool_)
    for k in range(n_visible):
        col[visible[k, 0]] = True
        row[visible[k, 1]] = True
    v_vis = -np.inf
    for x in range(width):
        if col[x]:
            for y in range(height):
                if row[y] and g[x, y] > v_vis:
                    v_vis = g[x, y]
    if v_vis >= g_top / float(perception_range + 1):
        return True
    v_else = -np.inf
    for x in range(width):
        for y in range(height):
            if col[x] and row[y]:
                continue
            if max(abs(x - rx), abs(y - ry)) > perception_range:
                w = search_weight(g, x, y, rx, ry)
                if w > v_else:
                    v_else = w
    if v_else == -np.inf:
        v_else = 0.0
    return v_vis >= v_else


@njit
def draw_goal(g: np.ndarray, rx: int, ry: int, perception_range: int, draws: Draws, stream: int) -> int:
    """A search goal as the x-major cell index ``x · Y + y`` (``-1`` when the stream ran out)."""
    width, height = g.shape
    cdf = np.empty(width * height)
    total = 0.0
    for x in range(width):
        for y in range(height):
            if max(abs(x - rx), abs(y - ry)) > perception_range:
                total += search_weight(g, x, y, rx, ry)
            cdf[x * height + y] = total
    u = next_double(draws, stream)
    if u < 0.0:
        return -1
    u *= total
    lo, hi = 0, cdf.size  # the first index whose running sum exceeds u (NumPy's searchsorted "right")
    while lo < hi:
        mid = (lo + hi) // 2
        if cdf[mid] <= u:
            lo = mid + 1
        else:
            hi = mid
    return min(lo, cdf.size - 1)
