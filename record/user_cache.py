"""Where Groundhog keeps what it derives for this user, outside any dataset.

``$GROUNDHOG_CACHE`` if set, else ``$XDG_CACHE_HOME/groundhog`` (``~/.cache/groundhog``): the
solved policies (:mod:`record.run.policy_cache`), the catalogs of read-only dataset roots and the
key that seals derived files (:mod:`analyze.datasets`). A module of its own so that reading and
analysing episodes can find it without importing the recording machinery.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["default_cache_dir"]


def default_cache_dir() -> Path:
    """The user's Groundhog cache folder (not created here)."""
    env = os.environ.get("GROUNDHOG_CACHE")
    if env:
        return Path(env)
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "groundhog"
