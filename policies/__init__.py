"""Decision-makers for the Groundhog worlds.

Pure computation: no file I/O, no MCAP, no knowledge of a world's internals. A world hands each
policy its static knowledge at construction and an observation every step; the policy answers a
:class:`~policies.decision.Decision`.
"""

from .actions import DELTAS, Action, Direction, chebyshev, move_toward
from .ate import ATESearch, SwarmTask
from .avoidance import AVOIDANCE_MODES, avoid, blocked_directions
from .decision import Arbitration, Decision, FullMapObservation
from .fsm import ForagingFSM, FSMTask
from .fullmap_mdp import CLUSTER_GRAB_MODELS, FullMapMDP, ModelOutcomes, grab_model, policy_hash
from .knowledge import FullMapKnowledge
from .mdp_agent import MDPAgent
from .sampling import weighted_index
from .swarm_knowledge import ATEOptions, SwarmKnowledge
from .swarm_observation import Entry, EntryKind, Memory, PerceivedRobot, SwarmObservation
from .value_iteration import Solution, policy_iteration, value_iteration
from .voting import ARBITRATIONS, MultiModelMDP, SolvedModel, bum_update

__all__ = [
    # actions and geometry
    "Action",
    "DELTAS",
    "Direction",
    "chebyshev",
    "move_toward",
    # observations and answers
    "Arbitration",
    "Decision",
    "FullMapKnowledge",
    "FullMapObservation",
    # full-map MDP and its solvers
    "CLUSTER_GRAB_MODELS",
    "FullMapMDP",
    "ModelOutcomes",
    "Solution",
    "grab_model",
    "policy_hash",
    "policy_iteration",
    "value_iteration",
    # decision-makers
    "ARBITRATIONS",
    "FSMTask",
    "ForagingFSM",
    "MDPAgent",
    "MultiModelMDP",
    "SolvedModel",
    "bum_update",
    "weighted_index",
    # swarm (AT&E)
    "ATEOptions",
    "ATESearch",
    "AVOIDANCE_MODES",
    "Entry",
    "EntryKind",
    "Memory",
    "PerceivedRobot",
    "SwarmKnowledge",
    "SwarmObservation",
    "SwarmTask",
    "avoid",
    "blocked_directions",
]
