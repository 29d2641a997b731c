"""The attachments of an episode, decoded once and read-only: ``scenario.toml`` (as a table, and
as the strict scenario type it must be), ``map.txt`` and the ``import.json`` note of an import."""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from functools import lru_cache
from pathlib import Path
from types import MappingProxyType
from typing import Any

import msgspec

from policies import HomeArea

from ...config.maps import GridMap, load_map, parse_map
from ...config.resources import data_dir
from ...config.scenario import SCENARIO_TYPES, Scenario
from ...errors import EpisodeError, MapError

__all__ = ["bundled_map_text", "check_named_map", "import_note", "map_of", "scenario_of", "scenario_table"]

#: The largest ``import.json`` note read (an importer writes a few kB).
MAX_NOTE_BYTES = 1 << 20


def scenario_table(path: Path, attachments: dict[str, bytes]) -> Mapping[str, Any]:
    text = attachments.get("scenario.toml")
    if text is None:
        return {}
    try:
        return _scenario_table(text)
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise EpisodeError(path, f"attachment 'scenario.toml' is not valid TOML: {exc}") from None
    except RecursionError:
        raise EpisodeError(path, "attachment 'scenario.toml' nests arrays or tables beyond any scenario") from None


@lru_cache(maxsize=64)
def _scenario_table(text: bytes) -> Mapping[str, Any]:
    """A scenario attachment parsed, read-only (the episodes of an arm share one)."""
    return MappingProxyType(tomllib.loads(text.decode("utf-8")))


@lru_cache(maxsize=64)
def map_of(text: bytes) -> tuple[GridMap, HomeArea]:
    """A map attachment decoded (the episodes of a study share a handful of maps)."""
    grid = parse_map(text.decode("utf-8"), name="map.txt")
    return grid, HomeArea(grid.home)


def _is_bundled_name(name: str) -> bool:
    return not (name.endswith(".txt") or "/" in name or "\\" in name)


@lru_cache(maxsize=64)
def bundled_map_text(name: str, robots: str = "") -> str | None:
    """The ``map.txt`` a scenario naming the bundled map ``name`` (and robot layout ``robots``)
    records — None when it names a map by path (a study's own map, which only the study can tell)
    or a map this Groundhog does not ship.

    Raises:
        MapError: the bundled maps do not combine (a layout that does not fit the map).
    """
    if not (_is_bundled_name(name) and (not robots or _is_bundled_name(robots))):
        return None
    folder = data_dir() / "maps"
    if not (folder / f"{name}.txt").is_file() or (robots and not (folder / f"{robots}.txt").is_file()):
        return None
    grid = load_map(folder / f"{name}.txt")
    if robots:
        grid = grid.with_robots(load_map(folder / f"{robots}.txt"))
    return grid.to_text()


def check_named_map(path: Path, scenario: Scenario | None, attachments: dict[str, bytes]) -> None:
    """``map.txt`` is the map its scenario names, when that is a bundled map: the map is part of
    what an episode claims to be (a forged map — more food, an obstacle moved — would otherwise
    re-simulate consistently).

    Raises:
        EpisodeError: the scenario names a bundled map this Groundhog does not ship, or ``map.txt``
            is not that map.
    """
    name = getattr(scenario, "map", None)
    text = attachments.get("map.txt")
    if not isinstance(name, str) or text is None:
        return
    robots = getattr(scenario, "robots", "") or ""
    try:
        want = bundled_map_text(name, robots)
    except MapError as exc:
        raise EpisodeError(path, f"attachment 'scenario.toml': its maps do not combine: {exc}") from None
    named = f"{name!r}{f' with robots {robots!r}' if robots else ''}"
    if want is None:
        if _is_bundled_name(name) and (not robots or _is_bundled_name(robots)):
            raise EpisodeError(
                path,
                f"attachment 'scenario.toml' names the bundled map {named}, which this Groundhog does not "
                "ship: its map.txt cannot be checked",
            )
        return
    if text != want.encode("utf-8"):
        raise EpisodeError(path, f"attachment 'map.txt' is not the bundled map {named} its scenario names")


def scenario_of(path: Path, attachments: dict[str, bytes]) -> Scenario | None:
    """``scenario.toml`` decoded strictly into its scenario type (None when the episode has none:
    a summary-only import).

    Raises:
        EpisodeError: it is not a scenario of a known world.
    """
    text = attachments.get("scenario.toml")
    if text is None:
        return None
    return _scenario_struct(path, text)


@lru_cache(maxsize=64)
def _scenario_struct(path: Path, text: bytes) -> Scenario:
    table = scenario_table(path, {"scenario.toml": text})
    world = table.get("world")
    typ = SCENARIO_TYPES.get(world) if isinstance(world, str) else None
    if typ is None:
        raise EpisodeError(path, f"attachment 'scenario.toml': world {world!r} is not one of {list(SCENARIO_TYPES)}")
    try:
        scenario: Scenario = msgspec.convert(dict(table), typ)
    except (msgspec.ValidationError, ValueError) as exc:
        raise EpisodeError(path, f"attachment 'scenario.toml' is not a valid {world} scenario: {exc}") from None
    return scenario


def import_note(path: Path, attachments: dict[str, bytes]) -> dict[str, Any] | None:
    """The ``import.json`` note of an imported episode, a JSON object (None when there is none).

    Raises:
        EpisodeError: it is not a JSON object of a bounded size.
    """
    data = attachments.get("import.json")
    if data is None:
        return None
    if len(data) > MAX_NOTE_BYTES:
        raise EpisodeError(path, f"attachment 'import.json' is {len(data):,} bytes, beyond any importer's note")
    try:
        note = msgspec.json.decode(data)
    except (msgspec.DecodeError, RecursionError):
        raise EpisodeError(path, "attachment 'import.json' is not JSON") from None
    if not isinstance(note, dict):
        raise EpisodeError(path, "attachment 'import.json' is not a JSON object")
    return note
