"""Groundhog episodes as a Minari dataset (Farama's format for offline RL and imitation data).

A selection of single-robot (``foraging-fullmap``), traffic or swarm episodes becomes a Minari
dataset in the ``arrow`` data format, through Minari's public ``create_dataset_from_buffers``. Each
Minari episode carries the seed and ``options`` that replay it exactly: ``recover_environment()``
makes the dataset's Groundhog environment (``groundhog/Forage-v0``, ``groundhog/TrafficSignal-v0``
or ``groundhog/Swarm-v0``, its study), ``reset(seed=episode.seed, options=episode.options)``
starts the same trial of the same arm (``options = {"arm": ..., "trial": ...}``), and stepping the
stored actions gives back every stored observation and reward. Observations keep their integer
dtypes (never images: Minari never JPEG-encodes them, and ``jpeg_encoding`` is off). The dataset's
description names the Groundhog version, the study, the arms and the episodes' ids.

The observations are rebuilt from what the episode records (the state before each step, the
grab events, the final state), in the environment's own spaces and encodings (the same code:
:mod:`record.run.external`).

Minari has no multi-agent format. A swarm episode is exported either **joint** (the default: one
dataset whose observation is every robot's, ``robot_0`` …, whose action is one per robot and whose
reward is the team's — ``groundhog/Swarm-v0``'s spaces, so the dataset replays exactly) or **per
robot** (one dataset per robot, ``NAMESPACE/NAME-robotK-vN``: that robot's observations, actions and
rewards, for offline learning of one robot's policy; the environment they name is the joint one, in
which only all robots' actions together replay a trial). The observations are those the parallel
environment gives — each robot's perception after every robot has acted — made by stepping the
recorded actions through ``groundhog/Swarm-v0``, and every step is checked against the episode (each
robot's cell and reward) so a dataset never holds a trial other than the one recorded. Groundhog Day
episodes (which replay other episodes as virtual agents) are not exported.
"""

from __future__ import annotations

import contextlib
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any
from unittest import mock

import numpy as np

from record.config import parse_map
from record.episode import Episode
from record.episode.schema import GrabEvent
from record.version import CODE_VERSION

from ..errors import AnalyzeError

__all__ = ["DATASET_ID", "SWARM_MODES", "episode_buffers", "to_minari"]

#: Minari's dataset id form, ``NAMESPACE/NAME-vN`` (the namespace at least two characters, may be nested).
DATASET_ID = re.compile(r"[-_A-Za-z0-9][-_A-Za-z0-9/]*[-_A-Za-z0-9]/[-_A-Za-z0-9]+-v\d+")
_ENVS = {
    "foraging-fullmap": "groundhog/Forage-v0",
    "traffic": "groundhog/TrafficSignal-v0",
    "foraging-swarm": "groundhog/Swarm-v0",
}
#: The key of the dataset metadata saying which Groundhog study and episodes an export holds.
EXPORT_KEY = "groundhog_export"
#: How swarm episodes become Minari datasets (see the module).
SWARM_MODES = ("joint", "per-robot")


def _fullmap(ep: Episode) -> tuple[dict[str, np.ndarray], list[int], list[float]]:
    grid = parse_map(ep.map_text(), name=ep.info.arm)
    index = {(x, y): k for k, (x, y, _h) in enumerate(grid.food)}
    steps = ep.decode_all("/step")
    grabbed: dict[int, list[int]] = {}
    for event in ep.decode_all("/events") if "/events" in ep.topics else []:
        if isinstance(event, GrabEvent) and event.success:
            grabbed.setdefault(event.step, []).append(index[(event.x, event.y)])
    n = len(steps)
    food = np.ones((n + 1, len(grid.food)), dtype=np.int8)
    columns = {name: np.zeros(n + 1, dtype=np.int64) for name in ("x", "y", "has_food", "battery")}
    present = np.ones(len(grid.food), dtype=np.int8)
    for t, step in enumerate(steps):
        a = step.agents[0]
        columns["x"][t], columns["y"][t], columns["has_food"][t], columns["battery"][t] = (
            a.x,
            a.y,
            a.has_food,
            a.battery,
        )
        food[t] = present
        for k in grabbed.get(t, []):
            present[k] = 0
    food[n] = present
    final = ep.summary.agents[0] if ep.summary is not None else None
    assert final is not None and final.final_x is not None and final.final_y is not None
    columns["x"][n], columns["y"][n] = final.final_x, final.final_y
    columns["has_food"][n], columns["battery"][n] = int(bool(final.final_has_food)), int(final.final_battery or 0)
    observations: dict[str, np.ndarray] = {**columns, "food": food}
    return observations, [s.agents[0].action for s in steps], [float(s.agents[0].reward) for s in steps]


def _traffic(ep: Episode) -> tuple[np.ndarray, list[int], list[float]]:
    steps = ep.decode_all("/traffic/step")
    readings = np.zeros((len(steps) + 1, 2), dtype=np.int64)  # the reset observation: [0, 0]
    for t, s in enumerate(steps):
        readings[t + 1] = s.observation
    return readings, [s.action for s in steps], [float(s.reward) for s in steps]


def _stack(rows: list[Any]) -> Any:
    """A list of (nested dicts of) observations as one (nested dict of) stacked arrays."""
    if isinstance(rows[0], dict):
        return {k: _stack([r[k] for r in rows]) for k in rows[0]}
    return np.stack([np.asarray(r) for r in rows])


class _SwarmReplay:
    """Swarm episodes stepped again through ``groundhog/Swarm-v0`` (one environment per map and crew)."""

    def __init__(self, study: str) -> None:
        self.study = study
        self._envs: dict[str, Any] = {}

    def __call__(self, ep: Episode) -> tuple[dict[str, Any], np.ndarray, np.ndarray]:
        """Every robot's observations (``steps + 1`` each), actions and rewards (``steps × robots``)."""
        from envs import SwarmJointEnv

        arm = ep.info.arm
        env = self._envs.get(arm)
        if env is None:
            env = self._envs[arm] = SwarmJointEnv(self.study, arm)
        steps = ep.decode_all("/step")
        robots = [[a for a in s.agents if not a.virtual] for s in steps]
        actions = np.array([[a.action for a in row] for row in robots], dtype=np.int64)
        recorded = np.array([[a.reward for a in row] for row in robots], dtype=np.float64)
        obs, _info = env.reset(seed=ep.info.seed_entropy, options={"arm": arm, "trial": ep.info.trial})
        seen, rewards = [obs], []
        for t, row in enumerate(robots):
            cells = [(int(obs[a]["x"]), int(obs[a]["y"])) for a in env.agents]
            if cells != [(a.x, a.y) for a in row]:
                raise AnalyzeError(f"{ep.path}: step {t} does not replay through {_ENVS['foraging-swarm']}")
            obs, _reward, _term, _trunc, info = env.step(actions[t])
            seen.append(obs)
            rewards.append(info["rewards"])
        if not np.array_equal(np.asarray(rewards), recorded):
            raise AnalyzeError(f"{ep.path}: the rewards do not replay through {_ENVS['foraging-swarm']}")
        return _stack(seen), actions, recorded


def episode_buffers(
    episodes: list[Episode], *, study: str | None = None, swarm: str = "joint"
) -> tuple[str, list[list[Any]]]:
    """The Groundhog environment id of the episodes and their Minari ``EpisodeBuffer``s: one list
    (one dataset), or for swarm episodes exported ``per-robot`` one list per robot."""
    from minari.data_collector import EpisodeBuffer  # type: ignore[import-untyped]

    worlds = {ep.info.world for ep in episodes}
    if len(worlds) != 1 or next(iter(worlds)) not in _ENVS:
        raise AnalyzeError(
            f"a Minari dataset holds episodes of one environment: the selection holds the worlds {sorted(worlds)} "
            f"(exported: {', '.join(_ENVS)})"
        )
    studies = {ep.info.study for ep in episodes}
    if len(studies) != 1:
        raise AnalyzeError(f"a Minari dataset holds one study's episodes; the selection holds {sorted(studies)}")
    if swarm not in SWARM_MODES:
        raise AnalyzeError(f"swarm episodes are exported {' or '.join(SWARM_MODES)}, not {swarm!r}")
    world = next(iter(worlds))
    replay = _SwarmReplay(study or next(iter(studies))) if world == "foraging-swarm" else None
    datasets: list[list[Any]] = []
    for k, ep in enumerate(episodes):
        if ep.info.source or ep.info.content != "full":
            raise AnalyzeError(f"{ep.path}: an imported episode has no seed to replay; export recorded ones")
        if ep.info.replayed:
            raise AnalyzeError(f"{ep.path}: a Groundhog Day episode replays other episodes; it is not exported")
        parts: list[tuple[Any, np.ndarray, np.ndarray]]
        if replay is not None:
            observations, actions, rewards = replay(ep)
            robots = list(observations)
            if swarm == "joint":
                parts = [(observations, actions, rewards.sum(axis=1))]
            else:
                parts = [(observations[a], actions[:, j], rewards[:, j]) for j, a in enumerate(robots)]
        else:
            single, taken, earned = _fullmap(ep) if world == "foraging-fullmap" else _traffic(ep)
            parts = [(single, np.asarray(taken, dtype=np.int64), np.asarray(earned, dtype=np.float64))]
        while len(datasets) < len(parts):
            datasets.append([])
        for dataset, (obs, acts, rews) in zip(datasets, parts, strict=True):
            n = len(acts)
            dataset.append(
                EpisodeBuffer(
                    id=k,
                    seed=ep.info.seed_entropy,
                    options={"arm": ep.info.arm, "trial": ep.info.trial},
                    observations=obs,
                    actions=acts,
                    rewards=[float(r) for r in rews],
                    terminations=[False] * n,
                    truncations=[False] * (n - 1) + [True],
                )
            )
    return _ENVS[world], datasets


def to_minari(
    episodes: list[Episode],
    dataset_id: str,
    *,
    study: str | Path | None = None,
    description: str = "",
    author_email: str | None = None,
    swarm: str = "joint",
) -> Any:
    """A Minari dataset (arrow format) of ``episodes`` (one study's single-robot, traffic or swarm
    episodes), created in Minari's local store (``MINARI_DATASETS_PATH``, default
    ``~/.minari/datasets``); returns the ``MinariDataset`` — for swarm episodes exported
    ``swarm="per-robot"`` a list of them, one per robot (``NAMESPACE/NAME-robotK-vN``). ``study``
    is how the dataset's environment names the study (a bundled name or a file path; default: the
    episodes' study name, which only a bundled study resolves).

    Raises:
        AnalyzeError: a bad id, an empty selection, episodes of several worlds or studies, a swarm
            episode that does not replay through the environment.
    """
    import gymnasium

    import envs  # noqa: F401 - registers the environments the dataset names

    if not DATASET_ID.fullmatch(dataset_id):
        raise AnalyzeError(
            f"a Minari dataset id is NAMESPACE/NAME-vN (e.g. groundhog/fsm-vs-mdp-v0), got {dataset_id!r}"
        )
    if not episodes:
        raise AnalyzeError("the selection holds no valid episode to export")
    name, arms = episodes[0].info.study, sorted({ep.info.arm for ep in episodes})
    named = str(study) if study is not None else name
    env_id, datasets = episode_buffers(episodes, study=named, swarm=swarm)
    env = gymnasium.make(env_id, study=named, arm=arms[0])
    text = (
        f"Exported by {CODE_VERSION} from study {name!r}, arms {', '.join(arms)}; {len(episodes)} episodes "
        f"({', '.join(ep.info.episode_id for ep in episodes[:3])}{', ...' if len(episodes) > 3 else ''}). "
        "Each episode's seed and options (arm, trial) replay it through the environment."
    )
    text = (description + "\n\n" if description else "") + text
    policies = ", ".join(sorted({ep.info.policy for ep in episodes}))
    origin = {"by": CODE_VERSION, "study": name, "arms": arms, "episode_ids": [ep.info.episode_id for ep in episodes]}
    if len(datasets) == 1 and not (env_id == _ENVS["foraging-swarm"] and swarm == "per-robot"):
        return _create(dataset_id, datasets[0], env, None, None, text, policies, author_email, origin)
    stem, version = dataset_id.rsplit("-v", 1)
    robots: list[str] = list(env.observation_space.spaces)  # type: ignore[attr-defined]
    return [
        _create(
            f"{stem}-{robot.replace('_', '')}-v{version}",
            buffers,
            env,
            env.observation_space[robot],  # type: ignore[index]
            env.action_space[k],  # type: ignore[index]
            f"{text} This dataset is {robot}'s part of each trial; the environment is all robots' "
            "(groundhog/Swarm-v0), whose joint actions replay it.",
            policies,
            author_email,
            origin | {"robot": robot},
        )
        for k, (robot, buffers) in enumerate(zip(robots, datasets, strict=True))
    ]


def _create(
    dataset_id: str,
    buffers: list[Any],
    env: Any,
    observation_space: Any,
    action_space: Any,
    description: str,
    policies: str,
    author_email: str | None,
    origin: dict[str, Any],
) -> Any:
    import minari  # type: ignore[import-untyped]

    with _sized_once():
        made = minari.create_dataset_from_buffers(
            dataset_id,
            buffers,
            env=env.spec,
            eval_env=env.spec,
            observation_space=observation_space,
            action_space=action_space,
            author_email=author_email,
            algorithm_name=policies,
            author="groundhog",
            description=description,
            data_format="arrow",
            jpeg_encoding=False,
        )
    # where the dataset came from, for `datasets import-minari` to note in what it imports (EXPORT_KEY)
    made.storage.update_metadata({"dataset_size": made.storage.get_size(), EXPORT_KEY: origin})
    return made


@contextlib.contextmanager
def _sized_once() -> Iterator[None]:
    """Minari 0.5's arrow storage measures the whole dataset folder (``get_size``) after every
    episode it adds — quadratic in the episodes (BENCHMARKS.md). While the episodes are written the
    size is not asked for; the caller measures it once at the end. Where the storage has no such
    method (another Minari version) nothing is changed."""
    try:
        from minari.dataset._storages.arrow_storage import ArrowStorage  # type: ignore[import-untyped]
    except ImportError:
        yield
        return
    if not callable(getattr(ArrowStorage, "get_size", None)):
        yield
        return
    with mock.patch.object(ArrowStorage, "get_size", lambda self: 0.0):
        yield
