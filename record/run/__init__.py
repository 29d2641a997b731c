"""Running trials: the trial function, the Monte Carlo runner, solved policies and live recording.

* :mod:`.trial` — one trial, a pure function (arm, trial index) → episode file;
* :mod:`.runner` — every trial of a study, resumably, in local processes, shards or on Ray;
* :mod:`.decision_makers` — the decision-makers a scenario asks for;
* :mod:`.policy_cache` — solved MDP and POMDP policies, cached on disk;
* :mod:`.seeding` — the per-trial and per-agent random streams;
* :mod:`.training` and :mod:`.groundhog_day` — Groundhog Day: the training episodes an arm replays,
  and the virtual swarm that serves them to a live trial;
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
from .groundhog_day import (
    VirtualAgents,
    VirtualAgentsLoader,
    VirtualAgentState,
    VirtualNeighbour,
    VirtualSwarm,
    load_virtual_swarm,
)
from .live import LiveDecision, LiveTrial, SimulatedHardware, run_live_trial
from .policy_cache import PolicyCache, default_cache_dir
from .resources import Resources
from .runner import RecordReport, RunOptions, parse_shard, record_study, select_arms
from .seeding import trial_generators, trial_spawn_key
from .trial import TrialContext, run_trial

__all__ = [
    "LiveDecision",
    "LiveTrial",
    "PolicyCache",
    "RecordReport",
    "Resources",
    "RunOptions",
    "SimulatedHardware",
    "TrialContext",
    "VirtualAgentState",
    "VirtualAgents",
    "VirtualAgentsLoader",
    "VirtualNeighbour",
    "VirtualSwarm",
    "build_policy",
    "default_cache_dir",
    "load_virtual_swarm",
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
