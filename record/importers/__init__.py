"""Files made elsewhere, read into Groundhog's formats.

* :mod:`.ros2_bag` — real trials from ROS 2 bags (MCAP, CDR) of the air-hockey robot;
* :mod:`.legacy_npz` — the original simulator's ``.npz`` results and Groundhog Day recordings;
* :mod:`.minari_dataset` — a local Minari dataset as episodes of the generic Gymnasium world;
* :mod:`.pomdp_file` — Cassandra's ``.pomdp`` model files and ``.alpha`` policy files;
* :mod:`.common` — what the episode importers share (the import report, writing an episode).

Every importer counts what it could not carry over and refuses a damaged source with a message
naming the file, and where it can the topic (or array) and time.
"""

from .common import ImportReport, new_episode_path, write_imported_episode
from .legacy_npz import RECORDING_KEYS, RESULTS_KEYS, LegacyImportOptions, import_npz
from .minari_dataset import MinariImportOptions, import_minari
from .pomdp_file import dumps_pomdp, read_alpha, read_pomdp, write_alpha, write_pomdp
from .ros2_bag import Ros2ImportOptions, Ros2Topics, import_ros2_bag

__all__ = [
    "RECORDING_KEYS",
    "RESULTS_KEYS",
    "ImportReport",
    "LegacyImportOptions",
    "MinariImportOptions",
    "Ros2ImportOptions",
    "Ros2Topics",
    "dumps_pomdp",
    "import_minari",
    "import_npz",
    "import_ros2_bag",
    "new_episode_path",
    "read_alpha",
    "read_pomdp",
    "write_alpha",
    "write_imported_episode",
    "write_pomdp",
]
