"""Obstacle avoidance of the swarm FSMs (spec ``foraging.md`` §3.1).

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

STAY is never replaced.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Literal, get_args

import numpy as np

from ..actions import move_toward
from .observation import Entry, EntryKind

__all__ = ["AVOIDANCE_MODES", "AvoidanceMode", "avoid", "blocked_directions", "random_move"]

AvoidanceMode = Literal["original", "clean", "bug", "bug-fixed"]
AVOIDANCE_MODES: tuple[AvoidanceMode, ...] = get_args(AvoidanceMode)


def blocked_directions(entries: Iterable[Entry]) -> list[int]:
    """Directions (1..8) of OBSTACLE and ROBOT entries next to the robot, in submap order."""
    out = []
    for e in entries:
        if (e.kind is EntryKind.OBSTACLE or e.kind is EntryKind.ROBOT) and max(abs(e.dx), abs(e.dy)) == 1:
            out.append(move_toward(0, 0, e.dx, e.dy))
    return out


def _draw(rng: np.random.Generator, p: list[float]) -> int:
    total = 0.0
    for v in p:
        total += v
    u = rng.random() * total
    acc = 0.0
    for i, v in enumerate(p):
        acc += v
        if u < acc and v > 0.0:
            return i + 1
    return max(i for i, v in enumerate(p) if v > 0.0) + 1


def _leaky(blocked: list[int]) -> list[float]:
    p = [1.0 / 8.0] * 8
    for b in blocked:
        m = p[b - 1]
        p[b - 1] = 0.0
        add = m / 8.0
        for j in range(8):
            p[j] += add
    return p


def random_move(blocked: list[int], rng: np.random.Generator) -> int:
    """A random move drawn from the ``original`` avoidance distribution of ``blocked``.

    (The original applied that construction to a module-level array it mutated across calls; the
    branch that uses it — approaching with no visible food — is practically unreachable.)
    """
    return _draw(rng, _leaky(blocked))


def avoid(action: int, blocked: list[int], rng: np.random.Generator, *, mode: str = "original") -> int:
    """The move to make instead of ``action`` given the ``blocked`` directions (see the module)."""
    if not 1 <= action <= 8 or action not in blocked:
        return action
    if mode == "original":
        return _draw(rng, _leaky(blocked))
    if mode == "clean":
        free = [d for d in range(1, 9) if d not in blocked]
        if not free:
            return 0
        return free[int(rng.integers(len(free)))]
    if mode == "bug":
        if all(d in blocked for d in range(1, 9)):
            return int(rng.integers(1, 9))
        return action
    if mode == "bug-fixed":
        d = action
        for _ in range(8):
            d = 8 if d == 1 else d - 1
            if d not in blocked:
                return d
        return 0
    raise ValueError(f"avoidance mode must be one of {AVOIDANCE_MODES}, got {mode!r}")
