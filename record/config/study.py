"""Study files: one TOML file per dissertation table or figure (format described in docs/studies.md).

A study crosses **groups** (the decision-makers compared: the table's rows, e.g. FSM baseline and
MDP) with **columns** (the settings that vary: true model, map, agent count, …). Each
(group, column) pair is an **arm**, named ``<group>-<column>``; every trial of an arm runs the
scenario obtained by layering ``[defaults]``, then the column, then the group (later layers win).
**Comparisons** name a baseline group and method groups; analysis reports the percent change of
each method against the baseline in every column.

Decoding is strict: unknown keys, wrong types and bad values are errors naming the file, the key
(as a path such as ``$.columns.T0.steps``) and the expected type. Nothing in a study is executed.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import re
import stat
import tomllib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import msgspec

from ..errors import ConfigError, MapError
from .arms import Arm, Study, StudyFile
from .maps import GridMap, load_map
from .resources import resolve_map, resolve_study, suggestions
from .scenario import (
    SCENARIO_TYPES,
    ExternalPolicy,
    FSMPolicy,
    FullMapScenario,
    GymnasiumScenario,
    Scenario,
    SwarmScenario,
    TrafficScenario,
    patch_type,
    scenario_sha256,
    scenario_toml,
)
from .streams import MAX_TRAINING_SETS, borrow_streams, with_training_sets

__all__ = ["load_study"]

_REPRODUCES = re.compile(r"^(Table|Figure) [A-Z0-9]+(\.[0-9]+)+$")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.]*$")


#: The largest full-map MDP a study may ask to solve (states × 11 actions × a few float64 tables).
MAX_MDP_STATES = 4_000_000


def _fail(path: Path, detail: str) -> ConfigError:
    return ConfigError(path, detail)


def _allowed(typ: Any, field: str, seen: set | None = None) -> list[str]:
    """The literal values a field named ``field`` may take anywhere inside the struct type ``typ``."""
    import msgspec.inspect as mi

    seen = set() if seen is None else seen
    found: list[str] = []

    def walk(t: Any, name: str | None) -> None:
        if isinstance(t, mi.LiteralType):
            if name == field:
                found.extend(str(v) for v in t.values if str(v) not in found)
        elif isinstance(t, mi.UnionType):
            for u in t.types:
                walk(u, name)
        elif isinstance(t, mi.ListType):
            walk(t.item_type, name)
        elif isinstance(t, mi.StructType) and t.cls not in seen:
            seen.add(t.cls)
            for f in t.fields:
                walk(f.type, f.name)

    walk(mi.type_info(typ), None)
    return found


def _kinds(typ: Any) -> list[str]:
    """The ``kind`` tags of the decision-makers a scenario type (or its patch) may name."""
    import msgspec.inspect as mi

    found: list[str] = []

    def walk(t: Any) -> None:
        if isinstance(t, mi.UnionType):
            for u in t.types:
                walk(u)
        elif isinstance(t, mi.StructType):
            if t.tag_field == "kind" and str(t.tag) not in found:
                found.append(str(t.tag))
            elif t.tag_field != "kind":
                for f in t.fields:
                    if f.name == "policy":
                        walk(f.type)

    walk(mi.type_info(typ))
    return found


def _convert(path: Path, data: Any, typ: Any, where: str) -> Any:
    try:
        return msgspec.convert(data, typ)
    except msgspec.ValidationError as exc:
        message = str(exc)
        bad = re.match(r"Invalid enum value (.+?) - at `\$\.(?:.*\.)?([A-Za-z_]+)(?:\[\d+\])?`", message)
        if bad:
            allowed = _allowed(typ, bad.group(2))
            if allowed:
                choices = ", ".join(allowed)
                message = message.replace(
                    f"Invalid enum value {bad.group(1)}", f"Invalid value {bad.group(1)}; expected one of {choices}"
                )
        tag = re.match(r"Invalid value '(.+?)' - at `\$\.(?:.*\.)?kind`", message)
        kinds = _kinds(typ) if tag else []
        if tag and kinds:
            close = suggestions(tag.group(1), kinds)
            hint = f"; did you mean {' or '.join(close)}?" if close else ""
            message = message.replace(
                f"Invalid value '{tag.group(1)}'",
                f"Invalid value '{tag.group(1)}'; expected one of {', '.join(kinds)}{hint}",
            )
        if where:
            message = message.replace("- at `$", f"- at `$.{where}")
            if "- at `$" not in message:
                message = f"{message} - at `$.{where}`"
        raise _fail(path, message) from None


def _load_cached(path: Path, name: str, study_dir: Path, maps: dict[Path, GridMap]) -> GridMap:
    try:
        map_path = resolve_map(name, relative_to=study_dir)
    except ConfigError as exc:
        raise _fail(path, f"map {name!r}: {exc.detail}") from None
    if map_path not in maps:
        try:
            maps[map_path] = load_map(map_path)
        except Exception as exc:
            raise _fail(path, f"map {name!r}: {exc}") from None
    return maps[map_path]


def _scenario_grid(path: Path, scenario: Any, study_dir: Path, maps: dict[Path, GridMap], where: str) -> GridMap:
    grid = _load_cached(path, scenario.map, study_dir, maps)
    layout_name = getattr(scenario, "robots", "")
    if layout_name:
        try:
            grid = grid.with_robots(_load_cached(path, layout_name, study_dir, maps))
        except MapError as exc:
            raise _fail(path, f"{exc} - at `$.{where}`") from None
    if not grid.robots:
        raise _fail(path, f"map {grid.name} has no robot start cell - at `$.{where}`")
    return grid


#: Study files being loaded (a ``[streams]`` table loads the studies it borrows from).
_LOADING: set[Path] = set()


def _lending_study(path: Path) -> Callable[[str], Study]:
    def load(name: str) -> Study:
        beside = path.parent / f"{name}.toml"
        other = (beside if beside.exists() else resolve_study(name)).resolve()
        if other in _LOADING:
            raise ConfigError(other, "the studies borrow each other's streams in a circle")
        return load_study(other)

    return load


def load_study(path: Path, *, training_sets: int | None = None) -> Study:
    """Read, decode and validate a study file.

    Args:
        path: the study file.
        training_sets: evaluate every Groundhog Day arm against this many training sets instead of
            the file's ``training_sets``.

    Raises:
        ConfigError: naming the file, the key and what was expected.
    """
    path = Path(path)
    key = path.resolve()
    _LOADING.add(key)
    try:
        study = _load_study(path)
    finally:
        _LOADING.discard(key)
    sets = study.training_sets if training_sets is None else training_sets
    return with_training_sets(study, sets) if sets != 1 else study


#: The largest study file read.
MAX_STUDY_BYTES = 4 << 20


def _read_top(path: Path) -> tuple[bytes, StudyFile]:
    """The study file's bytes and its top level, decoded and checked (names, counts, comparisons)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
        with os.fdopen(fd, "rb") as f:
            if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
                raise _fail(path, "not a regular file: a study is a TOML text file")
            raw_bytes = f.read(MAX_STUDY_BYTES + 1)
    except OSError as exc:
        raise _fail(path, f"cannot read the study: {exc.strerror}") from None
    if len(raw_bytes) > MAX_STUDY_BYTES:
        raise _fail(path, f"larger than {MAX_STUDY_BYTES >> 20} MB: not a study file (the bundled ones are a few kB)")
    try:
        raw = tomllib.loads(raw_bytes.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise _fail(path, f"not valid TOML: {exc}") from None
    except RecursionError:
        raise _fail(path, "not valid TOML here: arrays or tables nested hundreds deep, beyond any study") from None
    top = _convert(path, raw, StudyFile, "")
    if not _REPRODUCES.match(top.reproduces):
        raise _fail(
            path,
            f"`reproduces` must look like 'Table 4.5.2' or 'Figure 4.14.9', got {top.reproduces!r} - at `$.reproduces`",
        )
    if top.trials <= 0:
        raise _fail(path, f"`trials` must be positive, got {top.trials} - at `$.trials`")
    if top.seed < 0:
        raise _fail(path, f"`seed` must be non-negative, got {top.seed} - at `$.seed`")
    if not top.columns:
        raise _fail(path, "a study needs at least one column - at `$.columns`")
    if not top.groups:
        raise _fail(path, "a study needs at least one group - at `$.groups`")
    for kind, table in (("columns", top.columns), ("groups", top.groups)):
        for name in table:
            if not _NAME.match(name) or "-" in name:
                raise _fail(path, f"name {name!r} must be letters, digits, '_' or '.' - at `$.{kind}`")
    for comp_index, comp in enumerate(top.comparisons):
        for g in (comp.baseline, *comp.methods):
            if g not in top.groups:
                raise _fail(
                    path,
                    f"comparison refers to unknown group {g!r} (groups: {', '.join(top.groups)}) "
                    f"- at `$.comparisons[{comp_index}]`",
                )
    if not 1 <= top.training_sets <= MAX_TRAINING_SETS:
        raise _fail(
            path,
            f"`training_sets` must be between 1 and {MAX_TRAINING_SETS}, got {top.training_sets} "
            "- at `$.training_sets`",
        )
    return raw_bytes, top


def _layers(path: Path, top: StudyFile) -> tuple[dict[str, str], dict[str, str], dict[tuple[str, str], dict[str, Any]]]:
    """Each group's and column's label, and the scenario keys it sets."""
    group_labels: dict[str, str] = {}
    column_labels: dict[str, str] = {}
    layers: dict[tuple[str, str], dict[str, Any]] = {}
    for kind, table, labels in (
        ("columns", top.columns, column_labels),
        ("groups", top.groups, group_labels),
    ):
        for name, body in table.items():
            body = dict(body)
            label = body.pop("label", name)
            if not isinstance(label, str):
                raise _fail(path, f"Expected `str`, got `{type(label).__name__}` - at `$.{kind}.{name}.label`")
            labels[name] = label
            layers[(kind, name)] = body
    return group_labels, column_labels, layers


def _check_mdp_size(path: Path, scenario: FullMapScenario, grid: GridMap, where: str) -> None:
    """Refuse a full-map scenario whose MDP would be too large to solve."""
    if isinstance(scenario.policy, FSMPolicy | ExternalPolicy):
        return
    food = len(grid.food)
    states = grid.width * grid.height * 2 * scenario.battery_size * 2.0**food
    if states > MAX_MDP_STATES:
        maker = type(scenario.policy).__struct_config__.tag
        raise _fail(
            path,
            f"the {maker} decision-maker's MDP would have {states:,.0f} states "
            f"({grid.width}x{grid.height} cells × 2 × battery {scenario.battery_size} × "
            f"2^{food} food masks), beyond the limit of {MAX_MDP_STATES:,} (about "
            f"{MAX_MDP_STATES * 11 * 8 * 6 / 2**30:.0f} GB to solve): use a smaller map, "
            f"fewer food cells or a smaller battery - at `$.{where}`",
        )


def _arm_scenario(
    path: Path,
    top: StudyFile,
    layers: dict[tuple[str, str], dict[str, Any]],
    group: str,
    column: str,
    maps: dict[Path, GridMap],
) -> tuple[Scenario, GridMap | None]:
    """The fully resolved scenario of one arm (defaults, then its column, then its group) and its map."""
    gl, cl = layers[("groups", group)], layers[("columns", column)]
    world = gl.get("world", cl.get("world", top.defaults.get("world")))
    if world not in SCENARIO_TYPES:
        raise _fail(
            path,
            f"unknown world {world!r}; expected one of {', '.join(SCENARIO_TYPES)} - at `$.defaults.world`",
        )
    scenario_type = SCENARIO_TYPES[world]
    patch = patch_type(scenario_type)
    for where, layer in (
        ("defaults", top.defaults),
        (f"columns.{column}", cl),
        (f"groups.{group}", gl),
    ):
        _convert(path, {k: v for k, v in layer.items() if k != "world"}, patch, where)
    merged = {**top.defaults, **cl, **gl, "world": world}
    where = f"groups.{group} + columns.{column}"
    scenario = _convert(path, merged, scenario_type, where)
    if isinstance(scenario, TrafficScenario | GymnasiumScenario):
        return scenario, None
    grid = _scenario_grid(path, scenario, path.parent, maps, where)
    if isinstance(scenario, SwarmScenario):
        try:
            scenario = scenario.with_robots(len(grid.robots))
        except ValueError as exc:
            raise _fail(path, f"{exc} (map {grid.name}) - at `$.{where}.agents`") from None
    else:
        _check_mdp_size(path, scenario, grid, where)
    return scenario, grid


def _load_study(path: Path) -> Study:
    raw_bytes, top = _read_top(path)
    group_labels, column_labels, layers = _layers(path, top)
    arms: list[Arm] = []
    maps: dict[Path, GridMap] = {}
    for group in top.groups:
        for column in top.columns:
            scenario, grid = _arm_scenario(path, top, layers, group, column, maps)
            text = scenario_toml(scenario)
            arms.append(
                Arm(
                    name=f"{group}-{column}",
                    index=len(arms),
                    group=group,
                    column=column,
                    group_label=group_labels[group],
                    column_label=column_labels[column],
                    scenario=scenario,
                    scenario_toml=text,
                    scenario_sha256=scenario_sha256(text),
                    grid=grid,
                )
            )
    if top.streams:
        arms = borrow_streams(path, arms, top.streams, path.stem, _lending_study(path))
    return Study(
        name=path.stem,
        path=path,
        reproduces=top.reproduces,
        title=top.title,
        description=top.description,
        seed=top.seed,
        trials=top.trials,
        group_labels=group_labels,
        column_labels=column_labels,
        comparisons=tuple(top.comparisons),
        arms=tuple(arms),
        sha256=hashlib.sha256(raw_bytes).hexdigest(),
        differences=tuple(top.differences),
        training_sets=top.training_sets,
    )


def arm_with(study: Study, arm: Arm, overrides: Mapping[str, Any], *, source: str = "scenario=") -> Arm:
    """``arm`` of ``study`` with some of its scenario's keys replaced (``overrides``, a study file's
    scenario keys and values), checked as a study file's are: the same arm name and random streams,
    another scenario (its text and hash), a map read again when ``map`` or ``robots`` change.

    Raises:
        ConfigError: a key the arm's world does not have, a value of the wrong type, another
            ``world``, a map that cannot be read — named as ``<source> of arm <arm>``.
    """
    sc = arm.scenario
    scenario_type = type(sc)
    world = scenario_type.__struct_config__.tag
    label = f"{source} of arm {arm.name} ({study.name})"
    if overrides.get("world", world) != world:
        raise ConfigError(label, f"an override cannot change the world ({world}) - at `$.world`")
    changes = {k: v for k, v in overrides.items() if k != "world"}
    if not changes:
        return arm
    _convert(Path(label), changes, patch_type(scenario_type), "")
    merged = {**msgspec.to_builtins(sc), **changes}
    scenario = _convert(Path(label), merged, scenario_type, "")
    grid = arm.grid
    if grid is not None and ({"map", "robots"} & set(changes)):
        grid = _scenario_grid(Path(label), scenario, study.path.parent, {}, "map")
    if isinstance(scenario, SwarmScenario) and grid is not None:
        try:
            scenario = scenario.with_robots(len(grid.robots))
        except ValueError as exc:
            raise ConfigError(label, f"{exc} (map {grid.name}) - at `$.agents`") from None
    elif isinstance(scenario, FullMapScenario) and grid is not None:
        _check_mdp_size(Path(label), scenario, grid, "")
    text = scenario_toml(scenario)
    return dataclasses.replace(
        arm, scenario=scenario, scenario_toml=text, scenario_sha256=scenario_sha256(text), grid=grid
    )
