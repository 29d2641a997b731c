"""Obstacle avoidance of the swarm FSMs (docs/models.md, “AT&E search FSM”).

The blocked directions come from the perception submap: every OBSTACLE or ROBOT entry at
Chebyshev distance exactly 1 adds its direction, in submap order (a real robot therefore counts
twice — its ROBOT and its OBSTACLE entry — a virtual one once). When the intended move is blocked:

* ``original`` (default, the simulator at HEAD): draw a random move from a distribution that
  starts uniform and, for each blocked entry in order, moves the entry's mass m away and then
  adds m/8 back to *every* direction — so a blocked direction keeps some mass, duplicates count
  twice, and the draw can still pick a blocked move (which then fails but costs battery);
* ``clean``: draw uniformly among the unblocked moves (STAY if all eight are blocked);
* ``bug``: the real robot's routine as written — it returns the blocked move itself whenever
  any other direction is free, and a uniformly random move when all eight are blocked;
* ``bug-fixed``: what that routine meant — turn clockwise from the blocked move to the first free one.

STAY is never replaced. The rules are compiled (:mod:`policies.jit`); the draws come from a
stream of :mod:`policies.draws` and a rule returns ``-1`` if its stream ran out.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from ..draws import Draws, Streams, next_double, next_index, next_integer
from ..geometry import move_toward
from ..jit import njit
from .knowledge import AVOIDANCE_MODES, AvoidanceMode
from .observation import E_DX, E_DY, E_KIND, K_OBSTACLE, K_ROBOT, Entry, entry_rows

__all__ = ["AVOIDANCE_MODES", "AvoidanceMode", "avoid", "blocked_directions", "random_move"]

#: Mode codes of the compiled rules, in the order of :data:`AVOIDANCE_MODES`.
ORIGINAL, CLEAN, BUG, BUG_FIXED = 0, 1, 2, 3


@njit
def blocked_of_entries(entries: np.ndarray, n: int, out: np.ndarray, count: int) -> int:
    """Append the directions of the OBSTACLE and ROBOT entries next to the robot, in submap order."""
    for k in range(n):
        kind = entries[k, E_KIND]
        if kind == K_OBSTACLE or kind == K_ROBOT:
            dx, dy = entries[k, E_DX], entries[k, E_DY]
            if max(abs(dx), abs(dy)) == 1:
                out[count] = move_toward(0, 0, dx, dy)
                count += 1
    return count


@njit
def blocked_of_block(tx: int, ty: int, r: int, out: np.ndarray, count: int) -> int:
    """Append the directions of an obstacle block of radius ``r`` around the offset (tx, ty), cells
    scanned x then y (how a robot with a footprint avoids its own target)."""
    for i in range(-r, r + 1):
        for j in range(-r, r + 1):
            dx, dy = tx + i, ty + j
            if max(abs(dx), abs(dy)) == 1:
                out[count] = move_toward(0, 0, dx, dy)
                count += 1
    return count


@njit
def leaky(blocked: np.ndarray, count: int) -> np.ndarray:
    """The ``original`` avoidance distribution over directions 1..8 (index 0 = direction 1)."""
    p = np.full(8, 1.0 / 8.0)
    for k in range(count):
        b = blocked[k]
        m = p[b - 1]
        p[b - 1] = 0.0
        add = m / 8.0
        for j in range(8):
            p[j] += add
    return p


@njit
def draw_direction(p: np.ndarray, draws: Draws, stream: int) -> int:
    """A direction 1..8 drawn from the weights ``p`` with one uniform draw."""
    total = 0.0
    for v in p:
        total += v
    u = next_double(draws, stream)
    if u < 0.0:
        return -1
    u *= total
    acc = 0.0
    last = 0
    for i in range(8):
        acc += p[i]
        if p[i] > 0.0:
            last = i
            if u < acc:
                return i + 1
    return last + 1


@njit
def _is_blocked(blocked: np.ndarray, count: int, d: int) -> bool:
    for k in range(count):
        if blocked[k] == d:
            return True
    return False


@njit
def avoid_move(action: int, blocked: np.ndarray, count: int, mode: int, draws: Draws, stream: int) -> int:
    """The move to make instead of ``action`` given the ``count`` blocked directions (see the module)."""
    if not 1 <= action <= 8 or not _is_blocked(blocked, count, action):
        return action
    if mode == ORIGINAL:
        return draw_direction(leaky(blocked, count), draws, stream)
    if mode == CLEAN:
        free = np.zeros(8, dtype=np.int64)
        n_free = 0
        for d in range(1, 9):
            if not _is_blocked(blocked, count, d):
                free[n_free] = d
                n_free += 1
        if n_free == 0:
            return 0
        k = next_index(draws, stream, n_free)
        return -1 if k < 0 else free[k]
    if mode == BUG:
        for d in range(1, 9):
            if not _is_blocked(blocked, count, d):
                return action
        return next_integer(draws, stream, 1, 9)
    d = action  # BUG_FIXED: clockwise to the first free direction
    for _ in range(8):
        d = 8 if d == 1 else d - 1
        if not _is_blocked(blocked, count, d):
            return d
    return 0


# -- the same rules for Python callers ---------------------------------------------------------------


def blocked_directions(entries: Iterable[Entry]) -> list[int]:
    """Directions (1..8) of OBSTACLE and ROBOT entries next to the robot, in submap order."""
    rows, n = entry_rows(entries)
    out = np.zeros(max(n, 1), dtype=np.int64)
    return out[: blocked_of_entries(rows, n, out, 0)].tolist()


def _leaky(blocked: list[int]) -> list[float]:
    arr = np.array(blocked or [0], dtype=np.int64)
    result: list[float] = leaky(arr, len(blocked)).tolist()
    return result


def avoid(action: int, blocked: list[int], rng: np.random.Generator, *, mode: AvoidanceMode = "original") -> int:
    """The move to make instead of ``action`` given the ``blocked`` directions, drawing from ``rng``
    (through a :class:`~policies.draws.Streams`, which reads ahead from it)."""
    if mode not in AVOIDANCE_MODES:
        raise ValueError(f"avoidance mode must be one of {AVOIDANCE_MODES}, got {mode!r}")
    streams = Streams([rng], words=64)
    arr = np.array(blocked or [0], dtype=np.int64)
    return int(avoid_move(action, arr, len(blocked), AVOIDANCE_MODES.index(mode), streams.draws, 0))


def random_move(blocked: list[int], rng: np.random.Generator) -> int:
    """A random move drawn from the ``original`` avoidance distribution of ``blocked``."""
    streams = Streams([rng], words=64)
    arr = np.array(blocked or [0], dtype=np.int64)
    return int(draw_direction(leaky(arr, len(blocked)), streams.draws, 0))
