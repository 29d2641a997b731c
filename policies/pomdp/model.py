"""Partially observable MDPs over finite spaces, and the Bayesian belief update (dissertation §3.4).

A :class:`POMDP` holds three separate objects — :class:`TransitionModel` T(s' | s, a),
:class:`ObservationModel` O(o | s', a) (indexed by the *posterior* state, as in Cassandra's
format) and :class:`RewardModel` R(s, a) — plus the discount and optional names. Every table is
checked on construction: each row of T and O must sum to 1 within ``atol`` (1e-9 by default; the
:mod:`record.importers.pomdp_file` reader accepts Cassandra's 1e-5), unless ``allow_unnormalized`` is set
to mimic solvers that check nothing. Rows accepted within the tolerance but off 1 by more than
1e-12, and a start belief off by up to 1e-5, are rescaled to sum to 1 here, once, so that every
solver and sampler downstream sees distributions.

The belief update (eq. 3.11)::

    b'(s') = η · O(o | s', a) · Σ_s T(s' | s, a) b(s),    1/η = P(o | b, a)

:func:`belief_update` returns b' together with P(o | b, a), the normaliser — which is also the
likelihood the multi-model belief (BUM, eq. 4.5) multiplies by.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import ModelError

__all__ = ["POMDP", "ObservationModel", "RewardModel", "TransitionModel", "belief_update"]


def _check_rows(name: str, table: np.ndarray, axis_names: tuple[str, str], atol: float) -> None:
    if not np.isfinite(table).all():
        raise ModelError(f"{name} holds values that are not finite")
    if (table < 0).any():
        a, s, *_ = np.argwhere(table < 0)[0]
        raise ModelError(f"{name} has a negative probability at {axis_names[0]} {a}, {axis_names[1]} {s}")
    sums = table.sum(axis=-1)
    bad = np.argwhere(np.abs(sums - 1.0) > atol)
    if bad.size:
        a, s = bad[0]
        raise ModelError(
            f"{name} row {axis_names[0]} {a}, {axis_names[1]} {s} sums to {sums[a, s]:.6g}, not 1 "
            f"({len(bad)} row(s) off)"
        )


#: Rows (and start beliefs) that sum to 1 only within a model's tolerance are divided by their sum;
#: rows within this of 1 — every table this package builds itself — are kept bit for bit.
EXACT = 1e-12


def _normalised(table: np.ndarray) -> np.ndarray:
    """``table`` with every last-axis row whose sum is off 1 by more than :data:`EXACT` rescaled to sum
    to 1 (a file's ``0.333333 0.333333 0.333334`` is accepted within 1e-5; sampling needs 1)."""
    sums = table.sum(axis=-1, keepdims=True)
    off = np.abs(sums - 1.0) > EXACT
    if not off.any():
        return table
    return np.where(off, table / np.where(sums > 0, sums, 1.0), table)


@dataclass(frozen=True)
class TransitionModel:
    """T(s' | s, a) as an array of shape (actions, states, states); each row sums to 1."""

    probs: np.ndarray
    atol: float = 1e-9
    allow_unnormalized: bool = False

    def __post_init__(self) -> None:
        p = np.asarray(self.probs, dtype=float)
        if p.ndim != 3 or p.shape[1] != p.shape[2]:
            raise ModelError(f"transition table must have shape (A, S, S), got {p.shape}")
        if not self.allow_unnormalized:
            _check_rows("transition table", p, ("action", "state"), self.atol)
            p = _normalised(p)
        p.setflags(write=False)
        object.__setattr__(self, "probs", p)


@dataclass(frozen=True)
class ObservationModel:
    """O(o | s', a) as an array of shape (actions, states, observations); each row sums to 1."""

    probs: np.ndarray
    atol: float = 1e-9
    allow_unnormalized: bool = False

    def __post_init__(self) -> None:
        p = np.asarray(self.probs, dtype=float)
        if p.ndim != 3:
            raise ModelError(f"observation table must have shape (A, S, Z), got {p.shape}")
        if not self.allow_unnormalized:
            _check_rows("observation table", p, ("action", "next state"), self.atol)
            p = _normalised(p)
        p.setflags(write=False)
        object.__setattr__(self, "probs", p)


@dataclass(frozen=True)
class RewardModel:
    """The expected immediate reward R(s, a) as an array of shape (actions, states)."""

    values: np.ndarray

    def __post_init__(self) -> None:
        r = np.asarray(self.values, dtype=float)
        if r.ndim != 2:
            raise ModelError(f"reward table must have shape (A, S), got {r.shape}")
        if not np.isfinite(r).all():
            raise ModelError("reward table holds values that are not finite")
        r.setflags(write=False)
        object.__setattr__(self, "values", r)


@dataclass(frozen=True)
class POMDP:
    """⟨S, A, T, R, Ω, O⟩ with discount γ, optional names and an optional start belief."""

    transition: TransitionModel
    observation: ObservationModel
    reward: RewardModel
    discount: float
    states: tuple[str, ...] = ()
    actions: tuple[str, ...] = ()
    observations: tuple[str, ...] = ()
    start: np.ndarray | None = field(default=None)

    def __post_init__(self) -> None:
        A, S, _ = self.transition.probs.shape
        if self.observation.probs.shape[:2] != (A, S):
            raise ModelError(f"observation table has shape {self.observation.probs.shape}, expected ({A}, {S}, Z)")
        if self.reward.values.shape != (A, S):
            raise ModelError(f"reward table has shape {self.reward.values.shape}, expected ({A}, {S})")
        if not 0 <= self.discount <= 1:
            raise ModelError(f"discount must lie in [0, 1], got {self.discount}")
        Z = self.observation.probs.shape[2]
        for name, names, n in (
            ("states", self.states, S),
            ("actions", self.actions, A),
            ("observations", self.observations, Z),
        ):
            if names and len(names) != n:
                raise ModelError(f"{len(names)} {name} names for {n} {name}")
        if self.start is not None:
            b = np.asarray(self.start, dtype=float)
            if b.shape != (S,) or (b < 0).any() or abs(b.sum() - 1) > 1e-5:
                raise ModelError(f"start belief must be a distribution over the {S} states (summing to 1 within 1e-5)")
            b = _normalised(b)
            b.setflags(write=False)
            object.__setattr__(self, "start", b)
        if not self.states:
            object.__setattr__(self, "states", tuple(f"s{i}" for i in range(S)))
        if not self.actions:
            object.__setattr__(self, "actions", tuple(f"a{i}" for i in range(A)))
        if not self.observations:
            object.__setattr__(self, "observations", tuple(f"o{i}" for i in range(Z)))

    @property
    def n_states(self) -> int:
        return self.transition.probs.shape[1]

    @property
    def n_actions(self) -> int:
        return self.transition.probs.shape[0]

    @property
    def n_observations(self) -> int:
        return self.observation.probs.shape[2]

    @property
    def T(self) -> np.ndarray:
        return self.transition.probs

    @property
    def O(self) -> np.ndarray:  # noqa: E743 - the standard name
        return self.observation.probs

    @property
    def R(self) -> np.ndarray:
        return self.reward.values

    def uniform_belief(self) -> np.ndarray:
        return np.full(self.n_states, 1.0 / self.n_states)

    def start_belief(self) -> np.ndarray:
        return self.start if self.start is not None else self.uniform_belief()

    @classmethod
    def from_arrays(
        cls,
        T: np.ndarray,
        O: np.ndarray,
        R: np.ndarray,
        discount: float,
        *,
        states: Sequence[str] = (),
        actions: Sequence[str] = (),
        observations: Sequence[str] = (),
        start: np.ndarray | None = None,
        atol: float = 1e-9,
        allow_unnormalized: bool = False,
    ) -> POMDP:
        return cls(
            TransitionModel(T, atol, allow_unnormalized),
            ObservationModel(O, atol, allow_unnormalized),
            RewardModel(R),
            discount,
            tuple(states),
            tuple(actions),
            tuple(observations),
            start,
        )


def belief_update(model: POMDP, b: np.ndarray, a: int, o: int) -> tuple[np.ndarray, float]:
    """The posterior belief after action ``a`` and observation ``o``, and P(o | b, a).

    Raises:
        ModelError: P(o | b, a) = 0 (the observation is impossible under the model and belief).
    """
    predicted = b @ model.T[a]
    joint = predicted * model.O[a, :, o]
    p = float(joint.sum())
    if p <= 0.0:
        raise ModelError(f"observation {o} has probability 0 after action {a} from this belief")
    return joint / p, p
