"""Does an episode's content hold together? The semantic half of ``groundhog datasets validate``.

A file can be structurally perfect — every CRC right, every message of its declared type — and
still lie: a summary with a forged U, a ``trial`` that is not the one in its id or file name, a
``scenario.toml`` that is not the one whose hash the episode records, a queue longer than the
scenario allows. What a file's own content implies is checked here, against what it says:

* **identity** — the episode id is ``<study>/<arm>/<trial>`` of its own fields, the arm of
  an episode a study recorded is its group and column (``<group>-<column>``, ``.set<r>`` for a
  further Groundhog Day training set, ``.training`` for a training stage; live and imported arms
  are named freely); inside a dataset
  (``…/episodes/<arm>/trial-NNNNNN.mcap`` or ``…/training/…``) the folder is the arm and the name
  the trial; a simulated episode's spawn key ends with its trial; the stored ``scenario.toml``
  hashes to ``scenario_sha256``;
* **the summary** — recomputed from the steps and events by the very function that wrote it
  (:func:`record.episode.summary.summarize_arrays`) and compared field by field, for every episode
  Groundhog simulated or recorded live (an imported episode's summary is its source's own count,
  which may rest on events the source never kept);
* **the rules every trial obeys** — cells on the map, batteries below the scenario's size, at most
  one cell of movement per step (simulated worlds: a tracked real robot may jump), every grab and
  delivery event backed by the GRAB or DROP action of that agent in that step and a delivery by an
  agent carrying food — and, in simulated worlds, exactly one grab event per GRAB of an agent not
  carrying food and one delivery per DROP at home of an agent carrying food; for the traffic
  world, one controller, the light each step is the previous action, queues within ``0 … c_max``
  moving by at most one car, and the reward ``−(m + n)``.

Value ranges that need no context (action codes, headings, sensor readings) are declared on the
message types themselves (:mod:`record.episode.schema`) and enforced by the strict decoder. What
cannot be checked without re-simulating — whether the draws were the seed's, whether the actions
were the policy's — is ``groundhog replay verify``'s job.
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from policies import HomeArea

from ..config.maps import GridMap, parse_map
from ..config.scenario import scenario_sha256
from ..config.streams import SET_SUFFIX
from ..errors import EpisodeError, MapError
from .layout import TRAINING_SUFFIX, episode_id
from .schema import NS_PER_STEP, BatteryDiedEvent, DeliveryEvent, EpisodeInfo, EpisodeSummary, GrabEvent
from .summary import summarize_arrays

__all__ = ["StepArrays", "check_content", "check_foraging", "check_identity", "check_traffic"]

#: What may follow ``<group>-<column>`` in an arm's name: a further training set, a training stage.
_ARM_SUFFIXES = f"({re.escape(SET_SUFFIX)}[1-9][0-9]*)?({re.escape(TRAINING_SUFFIX)})?"
_TRIAL_FILE = re.compile(r"trial-(\d+)\.mcap(?:\.partial)?")
_GRAB, _DROP = 9, 10
#: Worlds whose every step Groundhog simulates (a robot moves one cell per step at most).
_SIMULATED = ("foraging-fullmap", "foraging-swarm")


@dataclass(frozen=True)
class StepArrays:
    """The real agents' per-step state, ``(steps, agents)`` arrays, in id order ``ids``."""

    ids: list[int]
    x: np.ndarray
    y: np.ndarray
    has_food: np.ndarray
    battery: np.ndarray
    action: np.ndarray
    reward: np.ndarray


def _scenario(path: Path, attachments: dict[str, bytes]) -> Mapping[str, Any]:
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


def check_identity(path: Path, info: EpisodeInfo, attachments: dict[str, bytes]) -> None:
    """The episode's id, trial, folder, spawn key and scenario hash agree with one another."""
    expected = episode_id(info.study, info.arm, info.trial)
    if info.episode_id != expected:
        raise EpisodeError(
            path,
            f"metadata 'episode' field episode_id: {info.episode_id!r}, but its study, arm and trial make {expected!r}",
        )
    if path.parent.parent.name in ("episodes", "training"):
        match = _TRIAL_FILE.fullmatch(path.name)
        if match is None or int(match.group(1)) != info.trial:
            raise EpisodeError(
                path, f"metadata 'episode' field trial: {info.trial}, but the file is named {path.name!r}"
            )
        if path.parent.name != info.arm:
            raise EpisodeError(
                path,
                f"metadata 'episode' field arm: {info.arm!r}, but the file is in the folder "
                f"of arm {path.parent.name!r}",
            )
    # <group>-<column>, a further training set of it (.set<r>), or the training stage of either
    own = re.fullmatch(re.escape(f"{info.group}-{info.column}") + _ARM_SUFFIXES, info.arm)
    if not info.source and info.world != "foraging-real" and own is None:  # live arms are named freely
        raise EpisodeError(
            path,
            f"metadata 'episode' field arm: {info.arm!r} is not the arm of its group "
            f"{info.group!r} and column {info.column!r}",
        )
    if not info.source and list(info.spawn_key[-1:]) != [info.trial]:
        raise EpisodeError(
            path, f"metadata 'episode' field spawn_key: {list(info.spawn_key)} does not end with the trial {info.trial}"
        )
    text = attachments.get("scenario.toml")
    if text is not None:
        try:
            digest = scenario_sha256(text.decode("utf-8"))
        except UnicodeDecodeError:
            raise EpisodeError(path, "attachment 'scenario.toml' is not UTF-8 text") from None
        if digest != info.scenario_sha256:
            raise EpisodeError(
                path,
                "attachment 'scenario.toml' does not match the episode's scenario_sha256 "
                f"(it hashes to {digest[:12]}…, the episode records "
                f"{info.scenario_sha256[:12]}…)",
            )


@lru_cache(maxsize=64)
def _map(text: bytes) -> tuple[GridMap, HomeArea]:
    """A map attachment decoded (the episodes of a study share a handful of maps)."""
    grid = parse_map(text.decode("utf-8"), name="map.txt")
    return grid, HomeArea(grid.home)


def _first(mask: np.ndarray) -> tuple[int, int]:
    t, k = np.argwhere(mask)[0]
    return int(t), int(k)


def _compare_summary(path: Path, stored: EpisodeSummary, computed: EpisodeSummary) -> None:
    for name in ("steps_run", "U_total", "food_delivered_total"):
        have, want = getattr(stored, name), getattr(computed, name)
        if have != want:
            raise EpisodeError(
                path, f"metadata 'summary' field {name}: records {have!r}, the steps and events give {want!r}"
            )
    for k, (have_agent, want_agent) in enumerate(zip(stored.agents, computed.agents, strict=True)):
        for name in have_agent.__struct_fields__:
            have, want = getattr(have_agent, name), getattr(want_agent, name)
            if have != want:
                raise EpisodeError(
                    path,
                    f"metadata 'summary' field agents[{k}].{name}: records {have!r}, the "
                    f"steps and events give {want!r}",
                )


def check_foraging(
    path: Path,
    info: EpisodeInfo,
    summary: EpisodeSummary,
    steps: StepArrays,
    events: Sequence[tuple[int, Any]],
    attachments: dict[str, bytes],
) -> None:
    """A foraging episode's steps obey the world's rules and its summary is what they add up to.

    ``events`` are ``(log time, event)`` pairs of ``/events``.
    """
    x, y = steps.x, steps.y
    n_steps, n = x.shape
    map_text = attachments.get("map.txt")
    if map_text is not None and n_steps:
        try:
            grid, home = _map(map_text)
        except (UnicodeDecodeError, MapError) as exc:
            raise EpisodeError(path, f"attachment 'map.txt' is not a valid map: {exc}") from None
        for name, values, size in (("x", x, grid.width), ("y", y, grid.height)):
            bad = (values < 0) | (values >= size)
            if bad.any():
                t, k = _first(bad)
                raise EpisodeError(
                    path,
                    f"field agents[{k}].{name}: {int(values[t, k])} is off the {grid.width}x{grid.height} map",
                    topic="/step",
                    log_time=t * NS_PER_STEP,
                )
    else:
        home = HomeArea([(0, 0)])
    battery_size = _scenario(path, attachments).get("battery_size")
    if isinstance(battery_size, int) and n_steps:
        bad = steps.battery >= battery_size
        if bad.any():
            t, k = _first(bad)
            raise EpisodeError(
                path,
                f"field agents[{k}].battery: {int(steps.battery[t, k])} is not below the "
                f"scenario's battery_size {battery_size}",
                topic="/step",
                log_time=t * NS_PER_STEP,
            )
    simulated = not info.source and info.world in _SIMULATED
    if simulated and n_steps > 1:  # real robots are tracked, not stepped: their cells may jump
        jump = np.maximum(np.abs(np.diff(x, axis=0)), np.abs(np.diff(y, axis=0))) > 1
        if jump.any():
            t, k = _first(jump)
            raise EpisodeError(
                path,
                f"field agents[{k}].x/y: moved from ({int(x[t, k])}, {int(y[t, k])}) to "
                f"({int(x[t + 1, k])}, {int(y[t + 1, k])}) in one step",
                topic="/step",
                log_time=(t + 1) * NS_PER_STEP,
            )
    column = {agent: k for k, agent in enumerate(steps.ids)}
    has_actions = info.content == "full"
    seen: dict[tuple[str, int, int], int] = {}
    # as nested lists: one event reads a few cells, and a list item costs a tenth of an array item
    xl, yl, actions, food = x.tolist(), y.tolist(), steps.action.tolist(), steps.has_food.tolist()
    for log_time, e in events:
        grab = isinstance(e, GrabEvent)
        if not grab and not isinstance(e, DeliveryEvent):
            if isinstance(e, BatteryDiedEvent) and e.agent not in column:
                raise EpisodeError(
                    path,
                    f"field agent: {e.agent} is not one of the episode's real agents {steps.ids}",
                    topic="/events",
                    log_time=log_time,
                )
            continue
        if e.agent not in column:
            raise EpisodeError(
                path,
                f"field agent: {e.agent} is not one of the episode's real agents {steps.ids}",
                topic="/events",
                log_time=log_time,
            )
        t, k = e.step, column[e.agent]
        key = ("GrabEvent" if grab else "DeliveryEvent", t, k)
        seen[key] = seen.get(key, 0) + 1
        if log_time != t * NS_PER_STEP or not 0 <= t < n_steps:
            raise EpisodeError(
                path, f"field step: {t} is not the step of its log time", topic="/events", log_time=log_time
            )
        if xl[t][k] != e.x or yl[t][k] != e.y:
            raise EpisodeError(
                path,
                f"field x/y: ({e.x}, {e.y}), but agent {e.agent} is at ({xl[t][k]}, {yl[t][k]}) in that step",
                topic="/events",
                log_time=log_time,
            )
        wanted = _GRAB if grab else _DROP
        if has_actions and actions[t][k] != wanted:
            raise EpisodeError(
                path,
                f"field kind: a {'grab' if wanted == _GRAB else 'delivery'} event, but agent "
                f"{e.agent}'s action in that step is {actions[t][k]}",
                topic="/events",
                log_time=log_time,
            )
        if wanted == _DROP and not food[t][k]:
            raise EpisodeError(
                path,
                f"field kind: a delivery by agent {e.agent}, who carries no food in that step",
                topic="/events",
                log_time=log_time,
            )
    if simulated and has_actions and n_steps:
        # In a simulated world every GRAB by an agent not carrying food, and every DROP at home by an
        # agent carrying food, is exactly one event of that step (and no event comes without one).
        for kind, action, mask in (
            ("GrabEvent", _GRAB, ~steps.has_food),
            ("DeliveryEvent", _DROP, steps.has_food & home.contains_all(x, y)),
        ):
            expected = {(kind, t, k) for t, k in np.argwhere((steps.action == action) & mask).tolist()}
            have = {key for key in seen if key[0] == kind}
            odd = sorted((expected ^ have) | {key for key in have if seen[key] > 1})
            if odd:
                _kind, t, k = odd[0]
                name = "grab" if kind == "GrabEvent" else "delivery"
                told = "none" if (kind, t, k) not in have else f"{seen[(kind, t, k)]}"
                raise EpisodeError(
                    path,
                    f"{name} events of agent {steps.ids[k]}: {told} in this step, but its action "
                    f"is {int(steps.action[t, k])} with has_food "
                    f"{bool(steps.has_food[t, k])}",
                    topic="/events",
                    log_time=t * NS_PER_STEP,
                )
    if len(summary.agents) != n or [a.id for a in summary.agents] != steps.ids:
        raise EpisodeError(
            path,
            f"metadata 'summary' field agents: ids {[a.id for a in summary.agents]}, the "
            f"steps' real agents are {steps.ids}",
        )
    if info.source:
        return  # an imported episode's summary is its source's own count (it may have kept no events)
    final: list[tuple[int, int, bool, int]] = []
    for a in summary.agents:
        if a.final_x is None or a.final_y is None or a.final_has_food is None or a.final_battery is None:
            raise EpisodeError(path, "metadata 'summary' field agents[].final_*: null in an episode Groundhog wrote")
        final.append((a.final_x, a.final_y, a.final_has_food, a.final_battery))
    computed = summarize_arrays(
        steps.ids,
        x,
        y,
        steps.reward,
        [e for _t, e in events],
        final,
        home,
        salvaged=summary.salvaged,
    )
    _compare_summary(path, summary, computed)


def check_traffic(
    path: Path, info: EpisodeInfo, summary: EpisodeSummary, steps: Sequence[Any], attachments: dict[str, bytes]
) -> None:
    """A traffic episode follows Appendix A's rules and its summary adds up its rewards.

    ``steps`` are the decoded ``/traffic/step`` messages."""
    if info.agents != 1:
        raise EpisodeError(
            path, f"metadata 'episode' field agents: {info.agents}, but a traffic episode has one controller"
        )
    c_max = _scenario(path, attachments).get("c_max")
    light = 0
    previous: Any = None
    total = 0
    for s in steps:
        where = {"topic": "/traffic/step", "log_time": s.step * NS_PER_STEP}
        if s.light != light:
            raise EpisodeError(
                path, f"field light: {s.light}, but the light set in the step before is {light}", **where
            )
        for name in ("m", "n"):
            value = getattr(s, name)
            if isinstance(c_max, int) and value > c_max:
                raise EpisodeError(path, f"field {name}: {value} cars, more than the scenario's c_max {c_max}", **where)
            if previous is not None and abs(value - getattr(previous, name)) > 1:
                raise EpisodeError(
                    path,
                    f"field {name}: {value} cars after {getattr(previous, name)}: a queue moves "
                    "by one car per step at most",
                    **where,
                )
        if s.reward != -(s.m + s.n):
            raise EpisodeError(path, f"field reward: {s.reward}, but −(m + n) = {-(s.m + s.n)}", **where)
        light, previous = s.action, s
        total += s.reward
    agents = summary.agents
    if summary.steps_run != len(steps):
        raise EpisodeError(
            path, f"metadata 'summary' field steps_run: records {summary.steps_run}, /traffic/step holds {len(steps)}"
        )
    want = float(total)
    first = agents[0].U if agents else None
    if summary.U_total != want or len(agents) != 1 or first != want:
        have = agents[0].U if len(agents) == 1 else [a.U for a in agents]
        raise EpisodeError(
            path,
            f"metadata 'summary' field U_total / agents[0].U: records {summary.U_total!r} / "
            f"{have!r}, the rewards add up to {float(total)!r}",
        )


def check_content(episode: Any, steps: StepArrays | None, events: Sequence[tuple[int, Any]]) -> None:
    """Every check of this module on a read episode (:class:`record.episode.Episode`): CRCs
    present, identity, then the world's rules and the summary. ``steps`` are its real agents' step
    arrays (ignored for the traffic world, whose ``/traffic/step`` is decoded here), ``events`` its
    ``(log time, event)`` pairs of ``/events``.

    Raises:
        EpisodeError: the first claim the content does not bear out.
    """
    path, info, summary = episode.path, episode.info, episode.summary
    if episode.missing_crcs:
        raise EpisodeError(
            path,
            f"{episode.missing_crcs[0]} has no CRC (0: not computed), so its content "
            "cannot be checked; Groundhog always writes CRCs",
        )
    check_identity(path, info, episode.attachments)
    if summary is None or info.content == "summary-only":
        return
    if info.world == "traffic":
        check_traffic(path, info, summary, episode.decode_all("/traffic/step"), episode.attachments)
    elif steps is not None:
        check_foraging(path, info, summary, steps, events, episode.attachments)
