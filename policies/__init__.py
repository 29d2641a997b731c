"""Decision-makers for the Groundhog worlds.

Pure computation: no file I/O, no MCAP, no knowledge of a world's internals. A world hands each
policy its static knowledge at construction and an observation every step; the policy answers a
:class:`~policies.decision.Decision` (:mod:`policies.interfaces`; :func:`check_policy` checks one).

The decision-makers live in families: :mod:`policies.fullmap` (the single-robot MDP, FSM,
multi-model and MCTS robots), :mod:`policies.swarm` (AT&E), :mod:`policies.pomdp` (POMDP models
and solvers) and :mod:`policies.traffic` (the signal controllers). This face holds what they share;
the compiled parts (``njit``, the geometry of moves, ``weighted_index``, ``check_policy``) are imported on first use,
so reading or analysing episodes never loads the compiler.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from .actions import DELTAS, DX, DY, MOVE_ACTIONS, Action, Direction, HomeArea
from .bum import bum_update
from .decision import Arbitration, Decision, FullMapObservation
from .errors import GroundhogError, ModelError, PolicyCheckError, PolicyError
from .interfaces import ForagingPolicy, TrafficController

if TYPE_CHECKING:
    from .checks import check_policy
    from .geometry import chebyshev, move_toward
    from .jit import njit
    from .sampling import weighted_index

_LAZY = {
    "check_policy": "checks",
    "chebyshev": "geometry",
    "move_toward": "geometry",
    "njit": "jit",
    "weighted_index": "sampling",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'policies' has no attribute {name!r}")
    return getattr(importlib.import_module(f".{module}", __name__), name)


__all__ = [
    # errors
    "GroundhogError",
    "ModelError",
    "PolicyCheckError",
    "PolicyError",
    # actions and geometry
    "Action",
    "DELTAS",
    "DX",
    "DY",
    "Direction",
    "HomeArea",
    "MOVE_ACTIONS",
    "chebyshev",
    "move_toward",
    # the interfaces and their check
    "Arbitration",
    "Decision",
    "ForagingPolicy",
    "FullMapObservation",
    "TrafficController",
    "check_policy",
    # shared by several decision-makers
    "bum_update",
    "weighted_index",
    # compiling rules
    "njit",
]
