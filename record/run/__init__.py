"""Running trials: the trial function, the Monte Carlo runner, solved policies and live recording.

* :mod:`.trial` — one trial, a pure function (arm, trial index) → episode file;
* :mod:`.runner` — every trial of a study, resumably, in local processes, shards or on Ray;
* :mod:`.decision_makers` — the decision-makers a scenario asks for;
* :mod:`.policy_cache` — solved MDP and POMDP policies, cached on disk;
* :mod:`.seeding` — the per-trial and per-agent random streams;
* :mod:`.live` — recording a real robot's trial as it happens.
"""

from .decision_makers import (
    build_policy,
    policy_name,
    prepare_arm,
    prepare_policy,
    swarm_policies,
    traffic_controller,
)
from .live import LiveDecision, LiveTrial, SimulatedHardware, run_live_trial
from .policy_cache import PolicyCache, default_cache_dir
from .resources import Resources
from .runner import RecordReport, parse_shard, record_study, select_arms
from .seeding import trial_generators, trial_spawn_key
from .trial import TrialContext, run_trial
from .virtual_agents import VirtualAgents, VirtualAgentsLoader, VirtualNeighbour

__all__ = [
    "LiveDecision",
    "LiveTrial",
    "PolicyCache",
    "RecordReport",
    "Resources",
    "SimulatedHardware",
    "TrialContext",
    "VirtualAgents",
    "VirtualAgentsLoader",
    "VirtualNeighbour",
    "build_policy",
    "default_cache_dir",
    "parse_shard",
    "policy_name",
    "prepare_arm",
    "prepare_policy",
    "record_study",
    "run_live_trial",
    "run_trial",
    "select_arms",
    "swarm_policies",
    "trial_generators",
    "trial_spawn_key",
    "traffic_controller",
]
