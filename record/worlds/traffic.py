"""The traffic-signal world of dissertation Appendix A (the true dynamics a controller faces).

State: the light (0 = north–south open, 1 = east–west open) and the queues m (north–south) and n
(east–west), 0 … c_max, starting at light 0 with empty queues. Each step the controller sets
the light (L' = a); the reward is −(m + n) of the state before the step; the queues move by the
true model's joint table P(Δm, Δn) of the action (saturated at 0 and c_max, or renormalised —
the scenario's ``boundary``); then both sensors read the new queues through the true observation
table (rows normalised: the printed rows do not sum to 1). Tables and every resolution of the
printed ones: :mod:`policies.traffic.models`.

Random draws, in order per step: one uniform for the (Δm, Δn) cell, one per sensor.
"""

from __future__ import annotations

from bisect import bisect_right
from typing import Literal

import numpy as np

from policies.traffic import category, observation_table, transition_table

__all__ = ["TrafficWorld"]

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
