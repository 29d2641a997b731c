"""The decisions of the table robots compiled: the MDP robot (personality 7, :mod:`.mdp_agent`)
and the multi-model MDP robot (personality 10, :mod:`.voting`), for compiled full-map trials.

A table robot's decision needs only arrays: each model's solved policy ``pi[s]``, its Q values and
its outcome tables. :func:`table_robot` takes them from a built decision-maker (no copy where their
dtypes already fit); :func:`decide` plays one step: the BUM updated with the executed transition
(T_k(s_prev, a_prev, s) summed over the outcomes landing in s, as
:meth:`ModelOutcomes.probability <.model.ModelOutcomes.probability>` sums them), then the vote —
MV or WMV by :func:`policies.tally.tally`, HP or WHP by the (weighted) sum of the models' Q rows in
model order. Every product and sum is the Python robot's, in its order, so a compiled trial records
the same ``/arbitration`` weights and scores bit for bit (the golden episodes check it).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple, cast

import numpy as np

from ..actions import Action
from ..jit import njit
from ..tally import bum_update, tally
from .mdp_agent import MDPAgent
from .model import ModelOutcomes
from .voting import MultiModelMDP

__all__ = ["METHODS", "TableRobot", "decide", "table_robot"]

#: Method codes of :func:`decide`: 0 the single MDP robot, then the four arbitrations.
METHODS = ("mdp", "mv", "wmv", "hp", "whp")
_NUM_ACTIONS = len(Action)


class TableRobot(NamedTuple):
    """The arrays a table robot decides from, one entry per model in vote order (numba typed
    lists: one compiled trial serves any number of models, and builds in 8 s where tuples of
    arrays took 13 s)."""

    method: int
    names: tuple[str, ...]
    pi: Sequence[np.ndarray]
    Q: Sequence[np.ndarray]
    next1: Sequence[np.ndarray]
    p1: Sequence[np.ndarray]
    next2: Sequence[np.ndarray]
    p2: Sequence[np.ndarray]

    @property
    def tables(self) -> tuple[Sequence[np.ndarray], ...]:
        """What :func:`decide` takes: ``(pi, Q, next1, p1, next2, p2)``."""
        return (self.pi, self.Q, self.next1, self.p1, self.next2, self.p2)

    @property
    def num_states(self) -> int:
        """The number of states of the models' tables (the same for every model and table)."""
        return int(self.pi[0].shape[0])


def _typed(arrays: Sequence[np.ndarray], dtype: type) -> Sequence[np.ndarray]:
    """``arrays`` as a numba typed list (the arrays themselves, not copies, where the dtype fits)."""
    from numba.typed import List

    out = List()
    for a in arrays:
        out.append(np.ascontiguousarray(a, dtype=dtype))
    return cast("Sequence[np.ndarray]", out)


def table_robot(policy: object) -> TableRobot | None:
    """The arrays of an :class:`MDPAgent` or :class:`MultiModelMDP`; None for any other robot."""
    models: list[tuple[np.ndarray, np.ndarray, ModelOutcomes | None]]
    names: tuple[str, ...]
    if isinstance(policy, MDPAgent):
        models = [(policy.pi, np.zeros((1, 1)), None)]
        method, names = 0, ()
    elif isinstance(policy, MultiModelMDP):
        models = [(m.pi, m.Q, m.mdp.outcomes()) for m in policy.models]
        method, names = METHODS.index(policy.arbitration), tuple(m.name for m in policy.models)
    else:
        return None
    none = np.zeros((1, 1), dtype=np.int64), np.zeros((1, 1))  # the lone MDP robot reads no outcomes
    tables = TableRobot(
        method,
        names,
        _typed([pi for pi, _q, _o in models], np.int64),
        _typed([q for _pi, q, _o in models], np.float64),
        _typed([o.next1 if o else none[0] for _pi, _q, o in models], np.int64),
        _typed([o.p1 if o else none[1] for _pi, _q, o in models], np.float64),
        _typed([o.next2 if o else none[0] for _pi, _q, o in models], np.int64),
        _typed([o.p2 if o else none[1] for _pi, _q, o in models], np.float64),
    )
    for table in (tables.pi, tables.Q, tables.next1, tables.p1, tables.next2, tables.p2):
        for a in table:
            if a.shape[0] not in (1, tables.num_states):  # a compiled read past an array is not checked
                raise ValueError(f"the models' tables disagree on the number of states: {a.shape[0]}")
    return tables


@njit
def decide(
    method: int,
    tables: tuple[Sequence[np.ndarray], ...],
    s_prev: int,
    a_prev: int,
    s: int,
    weights: np.ndarray,
    votes: np.ndarray,
    scores: np.ndarray,
) -> int:
    """The action of a table robot in state ``s``, coming from ``s_prev`` by ``a_prev``.

    The single MDP robot (``method`` 0) plays ``pi[s]``. A multi-model robot first updates its
    BUM ``weights`` in place (with ``s_prev = s`` on the first step), then writes every model's
    vote to ``votes`` and the tally of every action to ``scores``; the highest score wins, the
    lowest action index on ties.
    """
    pi, Q, next1, p1, next2, p2 = tables
    if method == 0:
        return pi[0][s]
    k = len(pi)
    likelihoods = np.empty(k)
    for j in range(k):
        p = p1[j][s_prev, a_prev] if next1[j][s_prev, a_prev] == s else 0.0
        if next2[j][s_prev, a_prev] == s and p2[j][s_prev, a_prev] > 0.0:
            p += p2[j][s_prev, a_prev]
        likelihoods[j] = p
    bum_update(weights, likelihoods)
    for j in range(k):
        votes[j] = pi[j][s]
    if method <= 2:
        return tally(votes, weights, method == 2, scores)
    for a in range(_NUM_ACTIONS):
        scores[a] = 0.0
    for j in range(k):
        scale = 1.0 if method == 3 else weights[j]
        for a in range(_NUM_ACTIONS):
            scores[a] += scale * Q[j][s, a]
    best = 0
    for a in range(1, _NUM_ACTIONS):
        if scores[a] > scores[best]:
            best = a
    return best
