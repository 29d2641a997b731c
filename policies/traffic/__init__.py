"""The traffic-signal case study (dissertation Appendix A): its POMDP models and signal controllers."""

from .control import FixedTimeController, MultiModelPOMDP, POMDPController, TrafficArbitration, queue_means
from .models import OBSERVATION_MODELS, TRANSITION_MODELS, category, observation_table, traffic_pomdp, transition_table

__all__ = [
    "OBSERVATION_MODELS",
    "TRANSITION_MODELS",
    "FixedTimeController",
    "MultiModelPOMDP",
    "POMDPController",
    "TrafficArbitration",
    "category",
    "observation_table",
    "queue_means",
    "traffic_pomdp",
    "transition_table",
]
