"""The traffic-signal world of dissertation Appendix A (the true dynamics a controller faces).

State: the light (0 = north–south open, 1 = east–west open) and the queues m (north–south) and n
(east–west), 0 … c_max, starting at light 0 with empty queues. Each step the controller sets
the light (L' = a); the reward is −(m + n) of the state before the step; the queues move by the
true model's joint table P(Δm, Δn) of the action (saturated at 0 and c_max, or renormalised —
the scenario's ``boundary``); then both sensors read the new queues through the true observation
table (rows normalised: the printed rows do not sum to 1). Tables and every resolution of the
printed ones: :mod:`policies.traffic.models`.

Random draws, in order per step: one uniform for the (Δm, Δn) cell, one per sensor.

:class:`TrafficWorld` steps the intersection from Python (the Gymnasium environment, an external
controller); :func:`world_step` is the same step compiled, over the :class:`TrafficTables` and the
trial's uniforms drawn beforehand (a compiled trial, :mod:`record.run.loops.traffic`): both draw
the same numbers and do the same arithmetic, so they move the queues alike.
"""

from __future__ import annotations

from bisect import bisect_right
from typing import Literal, NamedTuple

import numpy as np

from policies import njit
from policies.traffic import category, observation_table, transition_table

__all__ = ["TrafficTables", "TrafficWorld", "world_step"]

_DELTAS = [(dm, dn) for dm in (-1, 0, 1) for dn in (-1, 0, 1)]


class TrafficWorld:
    """One intersection under the true models ``transition`` and ``observation``."""

    def __init__(
        self,
        transition: str,
        observation: str,
        *,
        c_max: int,
        rng: np.random.Generator,
        boundary: Literal["saturate", "renormalise"] = "saturate",
        t4: Literal["corrected", "as-printed"] = "corrected",
    ) -> None:
        self.c_max = c_max
        self.rng = rng
        self.boundary = boundary
        # Cumulative tables as Python lists: bisect on a list is ~10× cheaper than numpy on 9 numbers.
        self._cum = [np.cumsum(transition_table(transition, a, t4=t4).reshape(9)).tolist() for a in (0, 1)]
        self._probs = [transition_table(transition, a, t4=t4).reshape(9) for a in (0, 1)]
        self._sensor = np.cumsum(observation_table(observation), axis=1).tolist()
        self._category = [int(category(k)) for k in range(c_max + 1)]
        self.light, self.m, self.n = 0, 0, 0

    def tables(self) -> TrafficTables:
        """The world's tables as arrays, for :func:`world_step`."""
        return TrafficTables(
            np.array(self._cum),
            np.array(self._probs),
            np.array(self._sensor),
            np.array(self._category, dtype=np.int64),
            np.array([self.c_max, int(self.boundary == "renormalise")], dtype=np.int64),
        )

    def _move(self, action: int) -> tuple[int, int]:
        c = self.c_max
        if self.boundary == "saturate":
            cum = self._cum[action]
            k = bisect_right(cum, self.rng.random() * cum[-1])
            dm, dn = _DELTAS[min(k, 8)]
            return min(max(self.m + dm, 0), c), min(max(self.n + dn, 0), c)
        p = self._probs[action].copy()
        for k, (dm, dn) in enumerate(_DELTAS):
            if not (0 <= self.m + dm <= c and 0 <= self.n + dn <= c):
                p[k] = 0.0
        cum = np.cumsum(p)
        k = int(np.searchsorted(cum, self.rng.random() * cum[-1], side="right"))
        dm, dn = _DELTAS[min(k, 8)]
        return self.m + dm, self.n + dn

    def _read(self, count: int) -> int:
        row = self._sensor[self._category[count]]
        return min(bisect_right(row, self.rng.random() * row[-1]), 2)

    def step(self, action: int) -> tuple[int, tuple[int, int]]:
        """Set the light; returns the reward −(m + n) and the sensors' readings of the new queues."""
        if action not in (0, 1):
            raise ValueError(f"action must be 0 or 1, got {action}")
        reward = -(self.m + self.n)
        self.m, self.n = self._move(action)
        self.light = action
        return reward, (self._read(self.m), self._read(self.n))


class TrafficTables(NamedTuple):
    """A world's tables for :func:`world_step`: the cumulative and plain (Δm, Δn) tables per action
    (2, 9), the cumulative sensor rows per category (3, 3), the category of each count, and
    ``rules`` = [c_max, 1 if out-of-range moves are renormalised away else 0]."""

    cum: np.ndarray
    probs: np.ndarray
    sensor: np.ndarray
    category: np.ndarray
    rules: np.ndarray


@njit
def _bisect_right(row: np.ndarray, x: float) -> int:
    k = 0
    while k < row.shape[0] and row[k] <= x:
        k += 1
    return k


@njit
def world_step(w: TrafficTables, state: np.ndarray, action: int, u: np.ndarray, t: int) -> tuple[int, int, int]:
    """:meth:`TrafficWorld.step` on ``state`` = [light, m, n] (updated in place) with the uniforms
    ``u[3t … 3t + 2]``; returns the reward and the two readings."""
    c, m, n = w.rules[0], state[1], state[2]
    reward = -(m + n)
    if w.rules[1] == 0:
        cum = w.cum[action]
        k = min(_bisect_right(cum, u[3 * t] * cum[8]), 8)
        m2, n2 = min(max(m + k // 3 - 1, 0), c), min(max(n + k % 3 - 1, 0), c)
    else:
        p = w.probs[action].copy()
        for k in range(9):
            if not (0 <= m + k // 3 - 1 <= c and 0 <= n + k % 3 - 1 <= c):
                p[k] = 0.0
        cum = np.cumsum(p)
        k = min(_bisect_right(cum, u[3 * t] * cum[8]), 8)
        m2, n2 = m + k // 3 - 1, n + k % 3 - 1
    state[0], state[1], state[2] = action, m2, n2
    row = w.sensor[w.category[m2]]
    o_ns = min(_bisect_right(row, u[3 * t + 1] * row[2]), 2)
    row = w.sensor[w.category[n2]]
    o_ew = min(_bisect_right(row, u[3 * t + 2] * row[2]), 2)
    return reward, o_ns, o_ew
