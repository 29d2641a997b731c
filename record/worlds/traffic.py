"""The traffic-signal world of dissertation Appendix A (the true dynamics a controller faces).

State: the light (0 = north–south open, 1 = east–west open) and the queues m (north–south) and n
(east–west), 0 … c_max, starting at light 0 with empty queues. Each step the controller sets
the light (L' = a); the reward is −(m + n) of the state before the step; the queues move by the
true model's joint table P(Δm, Δn) of the action (saturated at 0 and c_max, or renormalised —
the scenario's ``boundary``); then both sensors read the new queues through the true observation
table (rows normalised: the printed rows do not sum to 1). Tables and every resolution of the
printed ones: :mod:`policies.traffic.models`.

Random draws, in order per step: one uniform for the (Δm, Δn) cell, one per sensor.

:func:`world_step` is the step, compiled, over the :class:`TrafficTables` and the step's uniforms:
a compiled trial (:mod:`record.run.loops.traffic`) calls it with the trial's uniforms drawn
beforehand, :class:`TrafficWorld` (the Gymnasium environment, an external controller) with three
fresh ones per step — the same numbers either way.
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import numpy as np

from policies import njit
from policies.traffic import category, observation_table, transition_table

__all__ = ["TrafficTables", "TrafficWorld", "world_step"]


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
        probs = np.stack([transition_table(transition, a, t4=t4).reshape(9) for a in (0, 1)])
        self._tables = TrafficTables(
            np.cumsum(probs, axis=1),
            probs,
            np.cumsum(observation_table(observation), axis=1),
            np.array([int(category(k)) for k in range(c_max + 1)], dtype=np.int64),
            np.array([c_max, int(boundary == "renormalise")], dtype=np.int64),
        )
        self._state = np.zeros(3, dtype=np.int64)  # light, m, n

    @property
    def light(self) -> int:
        return int(self._state[0])

    @property
    def m(self) -> int:
        return int(self._state[1])

    @property
    def n(self) -> int:
        return int(self._state[2])

    def tables(self) -> TrafficTables:
        """The world's tables as arrays, for :func:`world_step`."""
        return self._tables

    def step(self, action: int) -> tuple[int, tuple[int, int]]:
        """Set the light; returns the reward −(m + n) and the sensors' readings of the new queues."""
        if action not in (0, 1):
            raise ValueError(f"action must be 0 or 1, got {action}")
        reward, o_ns, o_ew = world_step(self._tables, self._state, action, self.rng.random(3), 0)
        return int(reward), (int(o_ns), int(o_ew))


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
    """One step on ``state`` = [light, m, n] (updated in place) with the uniforms ``u[3t … 3t + 2]``:
    the move drawn from the action's (Δm, Δn) table, then each sensor's reading; returns the reward
    and the two readings."""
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
