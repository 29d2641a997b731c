"""Import the original simulator's ``.npz`` files (docs/episode-format.md, “Imported sources”) as episodes.

Two kinds of file exist, told apart by their arrays; both are read with
``numpy.load(allow_pickle=False)``, so a file holding Python objects is refused, never unpickled.

* **Results** (``results/<config>.npz``; ``num_food_retrieved``, ``num_times_home_visited``,
  ``total_distance_traversed``, ``total_reward``, ``battery_died`` of shape (trials, robots)): one
  ``summary-only`` episode per trial — no ``/step``, a summary with U, food delivered, home
  visits, distance and battery death per robot; failed grabs and final states are null, because
  the file does not hold them (nor the configuration: such episodes carry no scenario or map).
* **Groundhog Day recordings** (``recorded_data/*.npz``; per-step ``x``, ``y``, ``has_food``,
  ``battery`` and the five memory fields of shape (trials, robots, T), plus ``robot_id``,
  ``personality``, ``last_trial_written``): one ``states-only`` episode per recorded trial (trials
  after ``last_trial_written`` were never written and are skipped, counted). ``/step`` holds the
  recorded states with action −1 and reward 0 (not recorded); step t is entry t, so the last step
  holds the final state, exactly what the original's playback served (it overwrote the last
  step's start state). The summary derives what the states determine — food delivered
  (food in hand on home, then not), home visits, distance, battery death, final state — and
  leaves U and failed grabs null. Such episodes replay as virtual agents like any other.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from policies import HomeArea
from policies.errors import parameter

from ..config.maps import load_map
from ..config.resources import resolve_map
from ..config.scenario import AgentGroup, SwarmScenario, scenario_sha256, scenario_toml
from ..episode.layout import file_sha256
from ..episode.schema import (
    EPISODE_FORMAT,
    SUMMARY_FORMAT,
    AgentStep,
    AgentSummary,
    EpisodeInfo,
    EpisodeSummary,
    SharedMemory,
    Step,
)
from ..errors import ImportSourceError
from ..version import CODE_VERSION
from .common import ImportReport, new_episode_path, write_imported_episode

__all__ = ["LegacyImportOptions", "RECORDING_KEYS", "RESULTS_KEYS", "import_npz"]

RESULTS_KEYS = (
    "num_food_retrieved",
    "num_times_home_visited",
    "total_distance_traversed",
    "total_reward",
    "battery_died",
)
_STATE_KEYS = ("x", "y", "has_food", "battery")
_MEMORY_KEYS = (
    "last_successful_food_x",
    "last_successful_food_y",
    "last_failed_food_x",
    "last_failed_food_y",
    "last_approach_dir",
)
_MEMORY_FIELDS = SharedMemory.__struct_fields__
RECORDING_KEYS = (*_STATE_KEYS, *_MEMORY_KEYS, "robot_id", "personality", "last_trial_written")


@dataclass(frozen=True)
class LegacyImportOptions:
    """How a legacy file becomes episodes.

    Attributes:
        study, arm: where the episodes go (``OUT/<study>/episodes/<arm>/``; arm default: the file's stem).
        first_trial: index of the first trial written.
        world: the world the results came from (results files do not say).
        steps: steps per trial of a results file (it does not say; 0 = unknown).
        map: the map a recording was made on (needed to replay it and to find home).
        battery_size, perception_range: the recording's settings, stored in its scenario.
    """

    study: str = "legacy"
    arm: str | None = None
    first_trial: int = 0
    world: Literal["foraging-swarm", "foraging-fullmap", "foraging-real"] = "foraging-swarm"
    steps: int = 0
    map: str | None = None
    battery_size: int = 50
    perception_range: int = 2


def _load(path: Path) -> dict[str, np.ndarray]:
    try:
        with open(path, "rb") as f:
            magic = f.read(4)
    except FileNotFoundError:
        raise ImportSourceError(path, "no such file") from None
    if magic != b"PK\x03\x04":  # numpy would otherwise try to unpickle anything that is not a zip
        raise ImportSourceError(path, "not a readable .npz file (no zip signature)")
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except FileNotFoundError:
        raise ImportSourceError(path, "no such file") from None
    except ValueError as exc:  # object arrays need pickle: refused
        raise ImportSourceError(path, f"refused: {exc} (legacy files are read without pickle)") from None
    except (OSError, EOFError, zipfile.BadZipFile) as exc:
        raise ImportSourceError(path, f"not a readable .npz file (damaged or cut short): {exc}") from None


def _check(path: Path, arrays: dict[str, np.ndarray], key: str, shape: tuple[int, ...], kind: str) -> np.ndarray:
    a = arrays[key]
    if a.shape != shape:
        raise ImportSourceError(path, f"has shape {a.shape}, expected {shape}", topic=key)
    ok = {
        "int": np.issubdtype(a.dtype, np.integer) or a.dtype == np.bool_,
        "bool": a.dtype == np.bool_ or np.issubdtype(a.dtype, np.integer),
        "float": np.issubdtype(a.dtype, np.number) or a.dtype == np.bool_,
    }[kind]
    if not ok:
        raise ImportSourceError(path, f"has dtype {a.dtype}, expected {kind} values", topic=key)
    if kind == "bool" and a.size and not np.isin(a, (0, 1)).all():
        raise ImportSourceError(path, "holds values other than true/false", topic=key)
    if kind == "float" and a.size and not np.isfinite(a.astype(float)).all():
        raise ImportSourceError(path, "holds values that are not finite", topic=key)
    return a


def import_npz(path: Path, out: Path, options: LegacyImportOptions | None = None) -> ImportReport:
    """Import a legacy results file or Groundhog Day recording (told apart by its arrays).

    Raises:
        ImportSourceError: the file is not one of the two kinds, holds objects (pickle), or an
            array has the wrong shape, type or values (naming the array).
    """
    options = options or LegacyImportOptions()
    path = Path(path)
    arrays = _load(path)
    report = ImportReport(path, file_sha256(path))
    keys = set(arrays)
    if keys == set(RESULTS_KEYS):
        _results(path, arrays, out, options, report)
    elif keys == set(RECORDING_KEYS):
        _recording(path, arrays, out, options, report)
    else:
        raise ImportSourceError(
            path,
            f"holds arrays {sorted(keys)}; a results file holds {sorted(RESULTS_KEYS)} and a Groundhog Day "
            f"recording {sorted(RECORDING_KEYS)}",
        )
    return report


def _info(path: Path, report: ImportReport, options: LegacyImportOptions, trial: int, **kw: Any) -> EpisodeInfo:
    arm = options.arm or path.stem
    return EpisodeInfo(
        format=EPISODE_FORMAT,
        episode_id=f"{options.study}/{arm}/{trial:06d}",
        study=options.study,
        arm=arm,
        group=arm,
        column=arm,
        policy="legacy",
        true_model="",
        trial=trial,
        seed_entropy=0,
        spawn_key=[0, trial],
        code_version=CODE_VERSION,
        source=f"legacy-npz:{path.name} sha256:{report.sha256}",
        **kw,
    )


def _results(
    path: Path, arrays: dict[str, np.ndarray], out: Path, options: LegacyImportOptions, report: ImportReport
) -> None:
    shape = arrays["total_reward"].shape
    if len(shape) != 2:
        raise ImportSourceError(path, f"has shape {shape}, expected (trials, robots)", topic="total_reward")
    a = {
        k: _check(path, arrays, k, shape, kind)
        for k, kind in zip(RESULTS_KEYS, ("int", "int", "int", "float", "bool"), strict=True)
    }
    n_trials, n_robots = shape
    arm = options.arm or path.stem
    paths = [new_episode_path(path, out, options.study, arm, options.first_trial + k) for k in range(n_trials)]
    for k, episode in enumerate(paths):
        trial = options.first_trial + k
        agents = [
            AgentSummary(
                id=r,
                U=float(a["total_reward"][k, r]),
                food_delivered=int(a["num_food_retrieved"][k, r]),
                failed_grabs=None,
                battery_died=bool(a["battery_died"][k, r]),
                home_visits=int(a["num_times_home_visited"][k, r]),
                distance=int(a["total_distance_traversed"][k, r]),
                final_x=None,
                final_y=None,
                final_has_food=None,
                final_battery=None,
            )
            for r in range(n_robots)
        ]
        summary = EpisodeSummary(
            format=SUMMARY_FORMAT,
            steps_run=options.steps,
            agents=agents,
            U_total=float(sum(x.U or 0.0 for x in agents)),
            food_delivered_total=sum(x.food_delivered for x in agents),
        )
        info = _info(
            path,
            report,
            options,
            trial,
            world=options.world,
            steps=options.steps,
            agents=n_robots,
            scenario_sha256="",
            content="summary-only",
        )
        note = {"source": info.source, "kind": "results", "trials": n_trials, "robots": n_robots}
        report.episodes.append(write_imported_episode(episode, info, {}, [], summary, note))
    report.counts["trials (summary-only)"] = n_trials


def _recording(
    path: Path, arrays: dict[str, np.ndarray], out: Path, options: LegacyImportOptions, report: ImportReport
) -> None:
    if options.map is None:
        raise ImportSourceError(
            path, f"a Groundhog Day recording needs the map it was recorded on ({parameter('map')})"
        )
    grid = load_map(resolve_map(options.map))
    shape = arrays["x"].shape
    if len(shape) != 3 or shape[2] < 1:
        raise ImportSourceError(path, f"has shape {shape}, expected (trials, robots, steps)", topic="x")
    n_trials, n_robots, T = shape
    a = {k: _check(path, arrays, k, shape, "bool" if k == "has_food" else "int") for k in (*_STATE_KEYS, *_MEMORY_KEYS)}
    robot_id = _check(path, arrays, "robot_id", (n_robots,), "int")
    personality = _check(path, arrays, "personality", (n_robots,), "int")
    last = arrays["last_trial_written"]
    if last.size != 1 or not np.issubdtype(last.dtype, np.integer):
        raise ImportSourceError(
            path, f"expected one integer, found {last.shape} {last.dtype}", topic="last_trial_written"
        )
    written = int(last.reshape(-1)[0]) + 1
    if not -1 < written <= n_trials:
        raise ImportSourceError(
            path, f"{written - 1} is not a trial of the file's {n_trials}", topic="last_trial_written"
        )
    report.counts["trials never written (skipped)"] = n_trials - written
    for r in range(n_robots):
        if not 13 <= int(personality[r]) <= 18:
            raise ImportSourceError(
                path, f"robot {r}: personality {int(personality[r])} is not 13..18", topic="personality"
            )
    for axis in ("x", "y"):
        limit = grid.width if axis == "x" else grid.height
        bad = np.argwhere((a[axis][:written] < 0) | (a[axis][:written] >= limit))
        if bad.size:
            trial, robot, step = (int(v) for v in bad[0])
            raise ImportSourceError(
                path,
                f"trial {trial} robot {robot} step {step}: {int(a[axis][trial, robot, step])} is off the "
                f"{grid.width}x{grid.height} map {grid.name!r}",
                topic=axis,
            )
    groups = [AgentGroup(personality=int(p), count=1) for p in personality]  # type: ignore[arg-type]
    scenario = SwarmScenario(
        map=options.map,
        agents=groups,
        steps=T,
        battery_size=options.battery_size,
        perception_range=options.perception_range,
        true_model="",
    )
    text = scenario_toml(scenario)
    attachments = {
        "scenario.toml": ("application/toml", text.encode()),
        "map.txt": ("text/plain", grid.to_text().encode()),
    }
    home = HomeArea(grid.home)
    arm = options.arm or path.stem
    paths = [new_episode_path(path, out, options.study, arm, options.first_trial + k) for k in range(written)]
    for k, episode in enumerate(paths):
        steps = []
        for t in range(T):
            agents = [
                AgentStep(
                    id=int(robot_id[r]),
                    x=int(a["x"][k, r, t]),
                    y=int(a["y"][k, r, t]),
                    has_food=bool(a["has_food"][k, r, t]),
                    battery=int(a["battery"][k, r, t]),
                    heading=0,
                    task=None,
                    action=-1,
                    reward=0,
                    personality=int(personality[r]),
                    memory=SharedMemory(
                        **{f: int(a[m][k, r, t]) for f, m in zip(_MEMORY_FIELDS, _MEMORY_KEYS, strict=True)}
                    ),
                )
                for r in range(n_robots)
            ]
            steps.append([("/step", Step(step=t, agents=agents))])
        summary = _derived_summary(a, k, robot_id, T, home)
        info = _info(
            path,
            report,
            options,
            options.first_trial + k,
            world="foraging-swarm",
            steps=T,
            agents=n_robots,
            scenario_sha256=scenario_sha256(text),
            content="states-only",
        )
        note = {"source": info.source, "kind": "groundhog-day recording", "recorded_trial": k, "robots": n_robots}
        report.episodes.append(write_imported_episode(episode, info, attachments, steps, summary, note))
    report.counts["trials (states-only)"] = written


def _derived_summary(a: dict[str, np.ndarray], k: int, robot_id: np.ndarray, T: int, home: HomeArea) -> EpisodeSummary:
    agents = []
    for r in range(len(robot_id)):
        xs, ys = a["x"][k, r].astype(int), a["y"][k, r].astype(int)
        food = a["has_food"][k, r].astype(bool)
        cells = list(zip(xs.tolist(), ys.tolist(), strict=True))
        at_home = [home.contains(x, y) for x, y in cells]
        delivered = sum(1 for t in range(T - 1) if food[t] and not food[t + 1] and at_home[t])
        moved = sum(1 for t in range(T - 1) if cells[t] != cells[t + 1])
        visits = sum(1 for t in range(T - 1) if at_home[t + 1] and not at_home[t])
        agents.append(
            AgentSummary(
                id=int(robot_id[r]),
                U=None,
                food_delivered=delivered,
                failed_grabs=None,
                battery_died=bool((a["battery"][k, r] == 0).any()),
                home_visits=visits,
                distance=moved,
                final_x=cells[-1][0],
                final_y=cells[-1][1],
                final_has_food=bool(food[-1]),
                final_battery=int(a["battery"][k, r, -1]),
            )
        )
    return EpisodeSummary(
        format=SUMMARY_FORMAT,
        steps_run=T,
        agents=agents,
        U_total=None,
        food_delivered_total=sum(x.food_delivered for x in agents),
    )
