"""Study and scenario configuration: typed, validated, decoded from TOML and never executed.

* :mod:`.scenario` — what one trial runs (a world, a map, the hidden ambiguity, a decision-maker,
  its parameters), as frozen typed records;
* :mod:`.study` — a study file: groups × columns of scenarios and the comparisons to report;
* :mod:`.streams` — arms that draw another arm's random streams, and further Groundhog Day
  training sets;
* :mod:`.maps` — text maps; :mod:`.resources` — where the bundled maps and studies are.
"""

from .arms import Arm, Comparison, Study, StudyFile
from .maps import GridMap, load_map, parse_map
from .resources import data_dir, resolve_map, resolve_study
from .scenario import (
    SCENARIO_TYPES,
    AgentGroup,
    ExternalPolicy,
    FixedTimePolicy,
    FSMPolicy,
    FullMapScenario,
    GymnasiumScenario,
    MCTSPolicy,
    MDPPolicy,
    MultiModelMDPPolicy,
    MultiModelPOMDPPolicy,
    PolicySpec,
    RandomPolicy,
    Scenario,
    SinglePOMDPPolicy,
    SwarmScenario,
    TrafficPolicySpec,
    TrafficScenario,
    scenario_sha256,
    scenario_toml,
)
from .study import arm_with, load_study

__all__ = [
    "SCENARIO_TYPES",
    "AgentGroup",
    "Arm",
    "Comparison",
    "ExternalPolicy",
    "FSMPolicy",
    "GymnasiumScenario",
    "RandomPolicy",
    "FixedTimePolicy",
    "FullMapScenario",
    "GridMap",
    "MCTSPolicy",
    "MDPPolicy",
    "MultiModelMDPPolicy",
    "MultiModelPOMDPPolicy",
    "PolicySpec",
    "Scenario",
    "SinglePOMDPPolicy",
    "Study",
    "StudyFile",
    "SwarmScenario",
    "TrafficPolicySpec",
    "TrafficScenario",
    "data_dir",
    "load_map",
    "arm_with",
    "load_study",
    "parse_map",
    "resolve_map",
    "resolve_study",
    "scenario_sha256",
    "scenario_toml",
]
