"""Recording: the episode format, study configuration, the worlds and the Monte Carlo runner.

Typical use::

    from pathlib import Path
    from record import load_study, record_study, resolve_study

    study = load_study(resolve_study("single-fsm-vs-mdp"))
    record_study(study, out=Path("out"), trials=100)

The package is in rooms: :mod:`record.episode` (the episode format and a dataset's layout),
:mod:`record.config` (studies, scenarios, maps), :mod:`record.worlds` (the true dynamics),
:mod:`record.run` (trials, the runner, solved policies, live recording) and
:mod:`record.importers` (ROS 2 bags, legacy ``.npz`` files, ``.pomdp`` files). The names below
are imported on first use, so reading one episode does not load the simulator.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from .errors import (
    ConfigError,
    EpisodeError,
    ImportSourceError,
    IncompleteEpisodeError,
    MapError,
    RecordError,
    UnsupportedFormatError,
)
from .version import CODE_VERSION, __version__

if TYPE_CHECKING:
    from .collector import paused_gc
    from .config import (
        Arm,
        Comparison,
        FSMPolicy,
        FullMapScenario,
        GridMap,
        MDPPolicy,
        MultiModelMDPPolicy,
        PolicySpec,
        Study,
        SwarmScenario,
        TrafficScenario,
        data_dir,
        load_map,
        load_study,
        parse_map,
        resolve_map,
        resolve_study,
    )
    from .episode import (
        EPISODE_FORMAT,
        SUMMARY_FORMAT,
        AgentStep,
        AgentSummary,
        ArbitrationMsg,
        BatteryDiedEvent,
        DeliveryEvent,
        Episode,
        EpisodeInfo,
        EpisodeSummary,
        EpisodeWriter,
        Event,
        GrabEvent,
        RawMessage,
        Salvage,
        Step,
        StudyLayout,
        check_episode,
        commit_episodes,
        json_schema,
        read_episode,
        salvage_episode,
        salvage_to_episode,
    )
    from .run import (
        RecordReport,
        Resources,
        RunOptions,
        TrialContext,
        parse_shard,
        record_study,
        run_trial,
        select_arms,
    )

#: The rooms the lazy names come from, searched in this order.
_ROOMS = ("config", "episode", "run", "collector")


def __getattr__(name: str) -> Any:
    if name in __all__:
        for room in _ROOMS:
            module = importlib.import_module(f".{room}", __name__)
            if hasattr(module, name):
                return getattr(module, name)
    raise AttributeError(f"module 'record' has no attribute {name!r}")


__all__ = [
    # errors and the version (imported at once)
    "CODE_VERSION",
    "ConfigError",
    "EpisodeError",
    "ImportSourceError",
    "IncompleteEpisodeError",
    "MapError",
    "RecordError",
    "UnsupportedFormatError",
    "__version__",
    # configuration
    "Arm",
    "Comparison",
    "FSMPolicy",
    "FullMapScenario",
    "GridMap",
    "MDPPolicy",
    "MultiModelMDPPolicy",
    "PolicySpec",
    "Study",
    "SwarmScenario",
    "TrafficScenario",
    "data_dir",
    "load_map",
    "load_study",
    "parse_map",
    "resolve_map",
    "resolve_study",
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
    "StudyLayout",
    "check_episode",
    "commit_episodes",
    "json_schema",
    "read_episode",
    "salvage_episode",
    "salvage_to_episode",
    # running trials
    "RunOptions",
    "RecordReport",
    "Resources",
    "TrialContext",
    "parse_shard",
    "paused_gc",
    "record_study",
    "run_trial",
    "select_arms",
]
