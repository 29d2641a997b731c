"""Decision-makers of the full-map foraging world (the single-robot studies, dissertation §4.4–4.7).

The robot knows the map: its :class:`FullMapKnowledge` (grid, home, food cells and clusters) and,
each step, its true state and the food bitmask. Here are the MDP model of that world
(:class:`FullMapMDP`, one per grab-probability model T0–T4), value and policy iteration, the FSM
baseline, the single MDP robot, the multi-model MDP robot with its arbitration rules, and UCT
(MCTS) as an extra baseline.
"""

from .fsm import ForagingFSM, FSMTask
from .knowledge import FullMapKnowledge
from .mcts import MCTS, MCTSAgent, MCTSSettings, SearchNode, TabularModel
from .mdp_agent import MDPAgent
from .model import CLUSTER_GRAB_MODELS, FullMapMDP, ModelOutcomes, grab_model, policy_hash
from .value_iteration import Solution, check_solution, policy_iteration, value_iteration
from .voting import ARBITRATIONS, MultiModelMDP, SolvedModel

__all__ = [
    "ARBITRATIONS",
    "CLUSTER_GRAB_MODELS",
    "FSMTask",
    "ForagingFSM",
    "FullMapKnowledge",
    "FullMapMDP",
    "MCTS",
    "MCTSAgent",
    "MCTSSettings",
    "MDPAgent",
    "ModelOutcomes",
    "MultiModelMDP",
    "Solution",
    "check_solution",
    "SearchNode",
    "SolvedModel",
    "TabularModel",
    "grab_model",
    "policy_hash",
    "policy_iteration",
    "value_iteration",
]
