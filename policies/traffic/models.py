"""The traffic-signal POMDP of dissertation Appendix A: its tables, and the POMDP built from them.

A light at a four-way intersection; state (L, m, n): the light (l0 = north–south open, l1 =
east–west open) and the cars waiting north–south (m) and east–west (n), each 0 … c_max. Action a0
sets l0, a1 sets l1 (L' = a). The queues move by the joint table P(Δm, Δn) of the action taken
(Tables A.3.1–A.3.5), saturated at 0 and c_max per coordinate (probabilities landing on the same
cell add up). Two sensors, one per direction, each read none / low / high with the table of
A.3.6 (O0) or A.3.7 (O1) given the category of the posterior count — none = 0 cars, low = 1–4,
high = ≥ 5 — independently; the joint observation is o = 3 · o_NS + o_EW. R(s) = −(m + n) of the
state before the transition. γ = 0.95.

Where the printed tables are defective, each resolution is a named option (the default first):

* ``t4 = "corrected"`` reads the T4 east–west-open entry (Δm = +1, Δn = −1) as 0.40, which makes
  the table sum to 1 and T4 the m↔n mirror of T2, as the text describes; ``"as-printed"`` keeps
  0.04, and building it is refused (the table sums to 0.64);
* ``observations = "normalised"`` divides every printed observation row by its sum (no printed
  row sums to 1); ``"as-printed"`` keeps the raw rows for one experiment only — it is not a valid
  POMDP (the model is built with ``allow_unnormalized``) and cannot drive a simulation;
* ``boundary = "saturate"`` (above) or ``"renormalise"`` (drop out-of-range moves, renormalise);
* ``with_light = False`` drops L from the state: L' = a and L affects nothing else, so the
  reduced model (|S| = (c_max + 1)²) is exactly equivalent and four times cheaper to solve.

c_max is a parameter (default 5, the smallest value at which every sensor category can occur).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from ..errors import ModelError
from ..pomdp.model import POMDP

__all__ = [
    "OBSERVATION_MODELS",
    "TRANSITION_MODELS",
    "category",
    "observation_table",
    "traffic_pomdp",
    "transition_table",
]

# Rows Δm = −1, 0, +1; columns Δn = −1, 0, +1. (NS open = a0, EW open = a1.)
_PRINTED_T: dict[str, tuple[list[list[float]], list[list[float]]]] = {
    "T0": ([[0, 0.73, 0.20], [0, 0.05, 0.01], [0, 0.01, 0]], [[0, 0, 0], [0.73, 0.05, 0.01], [0.20, 0.01, 0]]),
    "T1": ([[0, 0.50, 0.40], [0, 0.05, 0.04], [0, 0.01, 0]], [[0, 0, 0], [0.50, 0.05, 0.01], [0.40, 0.04, 0]]),
    "T2": ([[0, 0.50, 0.40], [0, 0.05, 0.04], [0, 0.01, 0]], [[0, 0, 0], [0.73, 0.05, 0.01], [0.20, 0.01, 0]]),
    "T3": ([[0, 0.90, 0.07], [0, 0.02, 0.01], [0, 0, 0]], [[0, 0, 0], [0.90, 0.02, 0], [0.07, 0.01, 0]]),
    "T4": ([[0, 0.73, 0.20], [0, 0.05, 0.01], [0, 0.01, 0]], [[0, 0, 0], [0.50, 0.05, 0.01], [0.04, 0.04, 0]]),
}
#: Model names and what they stand for (Appendix A).
TRANSITION_MODELS = {
    "T0": "normal traffic",
    "T1": "rush hour",
    "T2": "game day (east–west heavier)",
    "T3": "late night",
    "T4": "unknown traffic (road work; north–south heavier)",
}
# Rows: true category none (0 cars), low (1–4), high (≥ 5); columns: symbol none, low, high.
_PRINTED_O = {
    "O0": [[0.95, 0.20, 0.01], [0.20, 0.75, 0.15], [0.10, 0.25, 0.75]],
    "O1": [[0.75, 0.25, 0.05], [0.25, 0.50, 0.20], [0.20, 0.35, 0.60]],
}
OBSERVATION_MODELS = {"O0": "low sensor uncertainty", "O1": "high sensor uncertainty"}


def transition_table(model: str, action: int, *, t4: Literal["corrected", "as-printed"] = "corrected") -> np.ndarray:
    """P(Δm, Δn) of ``model`` under ``action`` (3 × 3, rows Δm = −1, 0, +1).

    Raises:
        ModelError: unknown model, or a table that does not sum to 1 (the printed T4).
    """
    if model not in _PRINTED_T:
        raise ModelError(f"unknown transition model {model!r}; expected one of {sorted(_PRINTED_T)}")
    table = np.array(_PRINTED_T[model][action], dtype=float)
    if model == "T4" and action == 1 and t4 == "corrected":
        table[2, 0] = 0.40
    total = table.sum()
    if abs(total - 1.0) > 1e-9:
        which = "north–south open" if action == 0 else "east–west open"
        raise ModelError(f"transition table {model} / {which} sums to {total:.4g}, not 1 (t4 = {t4!r})")
    return table


def observation_table(model: str, *, observations: Literal["normalised", "as-printed"] = "normalised") -> np.ndarray:
    """P(symbol | category) of one sensor (3 × 3, rows none/low/high cars, columns none/low/high)."""
    if model not in _PRINTED_O:
        raise ModelError(f"unknown observation model {model!r}; expected one of {sorted(_PRINTED_O)}")
    table = np.array(_PRINTED_O[model], dtype=float)
    return table / table.sum(axis=1, keepdims=True) if observations == "normalised" else table


def category(count: int | np.ndarray) -> int | np.ndarray:
    """Sensor category of a queue length: 0 none, 1 low (1–4), 2 high (≥ 5)."""
    return np.where(np.asarray(count) == 0, 0, np.where(np.asarray(count) < 5, 1, 2))


def traffic_pomdp(
    transition: str = "T0",
    observation: str = "O0",
    *,
    c_max: int = 5,
    with_light: bool = False,
    boundary: Literal["saturate", "renormalise"] = "saturate",
    t4: Literal["corrected", "as-printed"] = "corrected",
    observations: Literal["normalised", "as-printed"] = "normalised",
    discount: float = 0.95,
    start: Literal["point", "uniform"] = "point",
) -> POMDP:
    """The traffic POMDP of one (transition, observation) model pair.

    States are ``m · (c_max + 1) + n`` (plus ``L · (c_max + 1)²`` ``with_light``); the start belief is
    a point mass on L = l0, m = n = 0, or uniform.
    """
    if c_max < 1:
        raise ModelError(f"c_max must be at least 1, got {c_max}")
    side = c_max + 1
    Q = side * side
    Tq = np.zeros((2, Q, Q))
    for a in range(2):
        table = transition_table(transition, a, t4=t4)
        for m in range(side):
            for n in range(side):
                row = np.zeros(Q)
                for i, dm in enumerate((-1, 0, 1)):
                    for j, dn in enumerate((-1, 0, 1)):
                        p = table[i, j]
                        if p == 0:
                            continue
                        m2, n2 = m + dm, n + dn
                        if boundary == "renormalise" and not (0 <= m2 <= c_max and 0 <= n2 <= c_max):
                            continue
                        m2, n2 = min(max(m2, 0), c_max), min(max(n2, 0), c_max)
                        row[m2 * side + n2] += p
                Tq[a, m * side + n] = row / row.sum() if boundary == "renormalise" else row
    sensor = observation_table(observation, observations=observations)
    cats = category(np.arange(side))
    Oq = np.einsum("mi,nj->mnij", sensor[cats], sensor[cats]).reshape(Q, 9)  # o = 3·o_NS + o_EW
    mn = np.add.outer(np.arange(side), np.arange(side)).reshape(Q)
    Rq = -mn.astype(float)
    names = [f"m{m}n{n}" for m in range(side) for n in range(side)]
    obs_names = [f"{x}-{y}" for x in ("none", "low", "high") for y in ("none", "low", "high")]
    unnormalized = observations == "as-printed"
    if with_light:
        S = 2 * Q
        T = np.zeros((2, S, S))
        for a in range(2):
            for light in range(2):
                T[a, light * Q : (light + 1) * Q, a * Q : (a + 1) * Q] = Tq[a]
        O = np.repeat(np.tile(Oq, (2, 1))[None], 2, axis=0)
        R = np.tile(np.tile(Rq, 2)[None], (2, 1))
        names = [f"l{light}{x}" for light in range(2) for x in names]
        b0 = np.zeros(S)
        b0[0] = 1.0
    else:
        T, O, R = Tq, np.repeat(Oq[None], 2, axis=0), np.tile(Rq[None], (2, 1))
        b0 = np.zeros(Q)
        b0[0] = 1.0
    if start == "uniform":
        b0 = np.full(len(b0), 1.0 / len(b0))
    return POMDP.from_arrays(
        T,
        O,
        R,
        discount,
        states=names,
        actions=("ns-open", "ew-open"),
        observations=obs_names,
        start=b0,
        allow_unnormalized=unnormalized,
    )
