"""Recording: the worlds, the episode format, study configuration and the Monte Carlo runner.

Typical use::

    from pathlib import Path
    from record import load_study, record_study, resolve_study

    study = load_study(resolve_study("single-fsm-vs-mdp"))
    record_study(study, out=Path("out"), trials=100)
"""

from .errors import (
    ConfigError,
    EpisodeError,
    IncompleteEpisodeError,
    MapError,
    RecordError,
    UnsupportedFormatError,
)
from .maps import GridMap, load_map, parse_map
from .reader import Episode, RawMessage, Salvage, check_episode, read_episode, salvage_episode
from .resources import data_dir, resolve_map, resolve_study
from .runner import RecordReport, parse_shard, record_study, select_arms
from .salvage import salvage_to_episode
from .scenario import FSMPolicy, FullMapScenario, MDPPolicy, MultiModelMDPPolicy, PolicySpec
from .schema import (
    EPISODE_FORMAT,
    SUMMARY_FORMAT,
    AgentStep,
    AgentSummary,
    ArbitrationMsg,
    BatteryDiedEvent,
    DeliveryEvent,
    EpisodeInfo,
    EpisodeSummary,
    Event,
    GrabEvent,
    Step,
    json_schema,
)
from .study import Arm, Comparison, Study, load_study
from .trial import TrialContext, episode_id, episode_path, run_trial
from .version import CODE_VERSION, __version__
from .writer import EpisodeWriter, commit_episodes

__all__ = [
    # errors
    "ConfigError",
    "EpisodeError",
    "IncompleteEpisodeError",
    "MapError",
    "RecordError",
    "UnsupportedFormatError",
    # the episode format
    "EPISODE_FORMAT",
    "SUMMARY_FORMAT",
    "AgentStep",
    "AgentSummary",
    "ArbitrationMsg",
    "BatteryDiedEvent",
    "DeliveryEvent",
    "Episode",
    "EpisodeInfo",
    "EpisodeSummary",
    "EpisodeWriter",
    "Event",
    "GrabEvent",
    "RawMessage",
    "Salvage",
    "Step",
    "check_episode",
    "commit_episodes",
    "json_schema",
    "read_episode",
    "salvage_episode",
    "salvage_to_episode",
    # maps, scenarios, studies
    "Arm",
    "Comparison",
    "FSMPolicy",
    "FullMapScenario",
    "GridMap",
    "MDPPolicy",
    "MultiModelMDPPolicy",
    "PolicySpec",
    "Study",
    "data_dir",
    "load_map",
    "load_study",
    "parse_map",
    "resolve_map",
    "resolve_study",
    # running trials
    "RecordReport",
    "TrialContext",
    "episode_id",
    "episode_path",
    "parse_shard",
    "record_study",
    "run_trial",
    "select_arms",
    # version
    "CODE_VERSION",
    "__version__",
]
