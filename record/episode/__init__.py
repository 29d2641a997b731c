"""The episode format (``groundhog.episode/1``): one MCAP file per trial, and where files go.

* :mod:`.schema` — every message and metadata record, declared once (the embedded JSON Schemas
  are generated from these types); :mod:`.foxglove` — the optional Foxglove topics;
* :mod:`.writer` — the atomic typed writer; :mod:`.reader` — strict reading and
  salvage; :mod:`.validation` and :mod:`.checks` — the verdict, and the content checks behind it;
  :mod:`.salvage` — rewriting a crashed recording's complete steps;
* :mod:`.summary` — the per-agent metrics computed from an episode's own records;
* :mod:`.layout` — episode ids, file names, the folders of a dataset and the file hash;
  :mod:`.confine` — every write and read kept inside the folder the user named;
* :mod:`.container` — the lean MCAP writer and scanner underneath.
"""

from .checks import ArmIdentity, StepArrays, check_arm, check_content, unverifiable
from .confine import (
    MAX_EPISODE_BYTES,
    NOT_IN_DATASET,
    confined_dir,
    dataset_entries,
    derived_dir,
    is_link,
    regular_file,
)
from .foxglove import BLACK, food_color, robot_color
from .layout import (
    PARTIAL_SUFFIX,
    TRAINING_STREAM,
    StudyLayout,
    catalog_path,
    episode_file_name,
    episode_id,
    file_sha256,
    final_path,
    is_episode_file,
    is_training_arm,
    meta_dir,
    parse_episode_id,
    partial_path,
    replayed_episode_path,
    safe_component,
    split_path,
    training_arm_name,
    trial_of_file,
)
from .metadata import decode_metadata, encode_metadata
from .reader import Episode, RawMessage, Salvage, read_episode, salvage_episode
from .salvage import salvage_to_episode
from .schema import (
    CONTENTS,
    EPISODE_FORMAT,
    NS_PER_STEP,
    SCHEMAS,
    SUMMARY_FORMAT,
    TOPICS,
    AgentStep,
    AgentSummary,
    ApproachMPM,
    ApproachSampled,
    ArbitrationMsg,
    ATERecord,
    BatteryDiedEvent,
    DeliveryEvent,
    EpisodeInfo,
    EpisodeSummary,
    Event,
    FoodPushedEvent,
    GoalSampled,
    GrabEvent,
    HeadingChangedEvent,
    Interaction,
    RealOutcome,
    RealPose,
    SearchMPM,
    SharedMemory,
    Step,
    TrafficStep,
    field_ranges,
    json_schema,
    schema_name,
)
from .summary import FinalState, summarize, summarize_arrays
from .validation import Verdict, check_episode, checked_episode, mark_duplicates, validate_files, verdict, verdicts
from .writer import EpisodeWriter, commit_episodes

__all__ = [
    "ArmIdentity",
    "check_arm",
    "MAX_EPISODE_BYTES",
    "NOT_IN_DATASET",
    "confined_dir",
    "dataset_entries",
    "derived_dir",
    "is_link",
    "regular_file",
    # the format
    "CONTENTS",
    "EPISODE_FORMAT",
    "NS_PER_STEP",
    "SCHEMAS",
    "SUMMARY_FORMAT",
    "TOPICS",
    "ATERecord",
    "AgentStep",
    "AgentSummary",
    "ApproachMPM",
    "ApproachSampled",
    "ArbitrationMsg",
    "BatteryDiedEvent",
    "DeliveryEvent",
    "EpisodeInfo",
    "EpisodeSummary",
    "Event",
    "FoodPushedEvent",
    "GoalSampled",
    "GrabEvent",
    "HeadingChangedEvent",
    "Interaction",
    "RealOutcome",
    "RealPose",
    "SearchMPM",
    "SharedMemory",
    "Step",
    "TrafficStep",
    "field_ranges",
    "json_schema",
    "schema_name",
    # writing, reading, checking
    "Episode",
    "EpisodeWriter",
    "FinalState",
    "RawMessage",
    "Salvage",
    "check_episode",
    "checked_episode",
    "commit_episodes",
    "decode_metadata",
    "encode_metadata",
    "read_episode",
    "salvage_episode",
    "salvage_to_episode",
    "summarize",
    "summarize_arrays",
    # drawing
    "BLACK",
    "food_color",
    "robot_color",
    # the layout of a dataset
    "PARTIAL_SUFFIX",
    "TRAINING_STREAM",
    "StudyLayout",
    "catalog_path",
    "episode_file_name",
    "episode_id",
    "file_sha256",
    "final_path",
    "is_episode_file",
    "is_training_arm",
    "parse_episode_id",
    "partial_path",
    "replayed_episode_path",
    "safe_component",
    "StepArrays",
    "check_content",
    "unverifiable",
    "Verdict",
    "mark_duplicates",
    "validate_files",
    "verdict",
    "verdicts",
    "meta_dir",
    "split_path",
    "training_arm_name",
    "trial_of_file",
]
