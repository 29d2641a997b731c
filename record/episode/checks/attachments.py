"""The attachments of an episode, decoded once and read-only: ``scenario.toml`` (as a table, and
as the strict scenario type it must be), ``map.txt`` and the ``import.json`` note of an import."""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from functools import lru_cache
from pathlib import Path
from types import MappingProxyType
from typing import Any

from policies import HomeArea

from ...config.maps import GridMap, parse_map
from ...errors import EpisodeError

__all__ = ["map_of", "scenario_table"]


def scenario_table(path: Path, attachments: dict[str, bytes]) -> Mapping[str, Any]:
    text = attachments.get("scenario.toml")
    if text is None:
        return {}
    try:
        return _scenario_table(text)
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise EpisodeError(path, f"attachment 'scenario.toml' is not valid TOML: {exc}") from None


@lru_cache(maxsize=64)
def _scenario_table(text: bytes) -> Mapping[str, Any]:
    """A scenario attachment parsed, read-only (the episodes of an arm share one)."""
    return MappingProxyType(tomllib.loads(text.decode("utf-8")))


@lru_cache(maxsize=64)
def map_of(text: bytes) -> tuple[GridMap, HomeArea]:
    """A map attachment decoded (the episodes of a study share a handful of maps)."""
    grid = parse_map(text.decode("utf-8"), name="map.txt")
    return grid, HomeArea(grid.home)
