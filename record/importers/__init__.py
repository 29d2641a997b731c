"""Files made elsewhere, read into Groundhog's formats.

* :mod:`.ros2_bag` — real trials from ROS 2 bags (MCAP, CDR) of the air-hockey robot;
* :mod:`.legacy_npz` — the original simulator's ``.npz`` results and Groundhog Day recordings;
* :mod:`.minari_dataset` — a local Minari dataset as episodes of the generic Gymnasium world;
* :mod:`.pomdp_file` — Cassandra's ``.pomdp`` model files and ``.alpha`` policy files;
* :mod:`.common` — what the episode importers share (the import report, writing an episode).

Every importer counts what it could not carry over and refuses a damaged source with a message
naming the file, and where it can the topic (or array) and time.
"""

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the names, for type checkers; at run time each importer loads when first named
    from .common import ImportReport, new_episode_path, write_imported_episode
    from .legacy_npz import RECORDING_KEYS, RESULTS_KEYS, LegacyImportOptions, import_npz
    from .minari_dataset import MinariImportOptions, import_minari
    from .pomdp_file import dumps_pomdp, read_alpha, read_pomdp, write_alpha, write_pomdp
    from .ros2_bag import Ros2ImportOptions, Ros2Topics, import_ros2_bag

#: Where each name lives: reading a .pomdp file does not load the episode importers (Minari's
#: loads the worlds, and with them the compiler).
_ROOMS = {
    "ImportReport": "common",
    "new_episode_path": "common",
    "write_imported_episode": "common",
    "RECORDING_KEYS": "legacy_npz",
    "RESULTS_KEYS": "legacy_npz",
    "LegacyImportOptions": "legacy_npz",
    "import_npz": "legacy_npz",
    "MinariImportOptions": "minari_dataset",
    "import_minari": "minari_dataset",
    "dumps_pomdp": "pomdp_file",
    "read_alpha": "pomdp_file",
    "read_pomdp": "pomdp_file",
    "write_alpha": "pomdp_file",
    "write_pomdp": "pomdp_file",
    "Ros2ImportOptions": "ros2_bag",
    "Ros2Topics": "ros2_bag",
    "import_ros2_bag": "ros2_bag",
}


def __getattr__(name: str) -> Any:
    room = _ROOMS.get(name)
    if room is None:
        raise AttributeError(f"module 'record.importers' has no attribute {name!r}")
    return getattr(importlib.import_module(f".{room}", __name__), name)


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
