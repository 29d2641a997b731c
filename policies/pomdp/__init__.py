"""POMDPs and their solvers (docs/models.md, “POMDPs”).

A :class:`POMDP` holds dense transition, observation and reward arrays; a solved policy is a set of
α-vectors (:class:`AlphaVectorPolicy`). Solvers: exact value iteration with incremental pruning
(:func:`solve_exact`) and point-based Perseus (:func:`solve_perseus`; on a growing belief set, :func:`grow_perseus`).
"""

from .alpha_vectors import AlphaVectorPolicy
from .bounds import INFORMED_BOUND_WORK, informed_upper_bound, mdp_upper_bound
from .exact import ExactSolution, dp_backup, prune, solve_exact
from .model import POMDP, ObservationModel, RewardModel, TransitionModel, belief_update
from .perseus import (
    PerseusSolution,
    blind_policies,
    check_perseus_policy,
    grow_perseus,
    point_backup,
    sample_beliefs,
    solve_perseus,
)
from .simulation import Evaluation, simulate

__all__ = [
    "POMDP",
    "AlphaVectorPolicy",
    "Evaluation",
    "ExactSolution",
    "ObservationModel",
    "PerseusSolution",
    "RewardModel",
    "TransitionModel",
    "belief_update",
    "check_perseus_policy",
    "grow_perseus",
    "mdp_upper_bound",
    "informed_upper_bound",
    "INFORMED_BOUND_WORK",
    "dp_backup",
    "point_backup",
    "prune",
    "sample_beliefs",
    "solve_exact",
    "simulate",
    "solve_perseus",
    "blind_policies",
]
