"""Policies over beliefs as sets of α-vectors (piecewise-linear convex value functions).

V(b) = max_k α_k · b; the action of a belief is the action of its best α-vector (lowest index on
ties, numpy's argmax). Solvers (:mod:`policies.pomdp.exact`, :mod:`policies.pomdp.perseus`) produce
them; :mod:`record.importers.pomdp_file` reads and writes them in pomdp-solve's ``.alpha`` layout.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ModelError

__all__ = ["AlphaVectorPolicy"]


@dataclass(frozen=True)
class AlphaVectorPolicy:
    """α-vectors of shape (K, S) and the action of each, shape (K,)."""

    vectors: np.ndarray
    actions: np.ndarray

    def __post_init__(self) -> None:
        v = np.ascontiguousarray(self.vectors, dtype=float)
        a = np.asarray(self.actions, dtype=np.int64)
        if v.ndim != 2 or a.shape != (v.shape[0],) or v.shape[0] == 0:
            raise ModelError(f"α-vectors must have shape (K ≥ 1, S) with K actions, got {v.shape} and {a.shape}")
        if not np.isfinite(v).all():
            raise ModelError("α-vectors hold values that are not finite")
        v.setflags(write=False)
        a.setflags(write=False)
        object.__setattr__(self, "vectors", v)
        object.__setattr__(self, "actions", a)

    def __len__(self) -> int:
        return self.vectors.shape[0]

    @property
    def n_states(self) -> int:
        return self.vectors.shape[1]

    def values(self, b: np.ndarray) -> np.ndarray:
        """α_k · b for every vector (b may be a batch of beliefs, shape (n, S) → (n, K))."""
        return np.asarray(b) @ self.vectors.T

    def value(self, b: np.ndarray) -> float:
        return float(np.max(self.vectors @ b))

    def best(self, b: np.ndarray) -> int:
        """Index of the best α-vector at ``b``."""
        return int(np.argmax(self.vectors @ b))

    def action(self, b: np.ndarray) -> int:
        return int(self.actions[self.best(b)])
