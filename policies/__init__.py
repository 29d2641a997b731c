"""Decision-makers for the Groundhog worlds.

Pure computation: no file I/O, no MCAP, no knowledge of a world's internals. A world hands each
policy its static knowledge at construction and an observation every step; the policy answers a
:class:`~policies.decision.Decision` (:mod:`policies.interfaces`; :func:`check_policy` checks one).

The decision-makers live in families: :mod:`policies.fullmap` (the single-robot MDP, FSM,
multi-model and MCTS robots), :mod:`policies.swarm` (AT&E), :mod:`policies.pomdp` (POMDP models
and solvers) and :mod:`policies.traffic` (the signal controllers). This face holds what they share.
"""

from .actions import DELTAS, DX, DY, MOVE_ACTIONS, Action, Direction, HomeArea, chebyshev, move_toward
from .bum import bum_update
from .checks import check_policy
from .decision import Arbitration, Decision, FullMapObservation
from .errors import GroundhogError, ModelError, PolicyCheckError, PolicyError
from .interfaces import ForagingPolicy, TrafficController
from .jit import njit
from .sampling import weighted_index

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
