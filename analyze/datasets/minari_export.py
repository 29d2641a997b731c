"""Groundhog episodes as a Minari dataset (Farama's format for offline RL and imitation data).

A selection of single-robot (``foraging-fullmap``) or traffic episodes becomes one Minari dataset
in the ``arrow`` data format, through Minari's public ``create_dataset_from_buffers``. Each Minari
episode carries the seed and ``options`` that replay it exactly: ``recover_environment()`` makes
the dataset's Groundhog environment (``groundhog/Forage-v0`` or ``groundhog/TrafficSignal-v0``, its
study), ``reset(seed=episode.seed, options=episode.options)`` starts the same trial of the same arm
(``options = {"arm": ..., "trial": ...}``), and stepping the stored actions gives back every
stored observation and reward. Observations keep their integer dtypes (never images: Minari never
JPEG-encodes them, and ``jpeg_encoding`` is off). The dataset's description names the Groundhog
version, the study, the arms and the episodes' ids.

The observations are rebuilt from what the episode records (the state before each step, the
grab events, the final state), in the environment's own spaces and encodings (the same code:
:mod:`record.run.external`).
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

__all__ = ["DATASET_ID", "episode_buffers", "to_minari"]

#: Minari's dataset id form, ``NAMESPACE/NAME-vN`` (the namespace at least two characters, may be nested).
DATASET_ID = re.compile(r"[-_A-Za-z0-9][-_A-Za-z0-9/]*[-_A-Za-z0-9]/[-_A-Za-z0-9]+-v\d+")
_ENVS = {"foraging-fullmap": "groundhog/Forage-v0", "traffic": "groundhog/TrafficSignal-v0"}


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


def episode_buffers(episodes: list[Episode]) -> tuple[str, list[Any]]:
    """The Groundhog environment id of the episodes and one Minari ``EpisodeBuffer`` each."""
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
    world = next(iter(worlds))
    buffers = []
    for k, ep in enumerate(episodes):
        if ep.info.source or ep.info.content != "full":
            raise AnalyzeError(f"{ep.path}: an imported episode has no seed to replay; export recorded ones")
        observations, actions, rewards = _fullmap(ep) if world == "foraging-fullmap" else _traffic(ep)
        n = len(actions)
        buffers.append(
            EpisodeBuffer(
                id=k,
                seed=ep.info.seed_entropy,
                options={"arm": ep.info.arm, "trial": ep.info.trial},
                observations=observations,
                actions=np.asarray(actions, dtype=np.int64),
                rewards=rewards,
                terminations=[False] * n,
                truncations=[False] * (n - 1) + [True],
            )
        )
    return _ENVS[world], buffers


def to_minari(
    episodes: list[Episode],
    dataset_id: str,
    *,
    study: str | Path | None = None,
    description: str = "",
    author_email: str | None = None,
) -> Any:
    """One Minari dataset (arrow format) of ``episodes`` (one study's single-robot or traffic
    episodes), created in Minari's local store (``MINARI_DATASETS_PATH``, default
    ``~/.minari/datasets``); returns the ``MinariDataset``. ``study`` is how the dataset's
    environment names the study (a bundled name or a file path; default: the episodes' study name,
    which only a bundled study resolves).

    Raises:
        AnalyzeError: a bad id, an empty selection, or episodes of several worlds or studies.
    """
    import gymnasium
    import minari  # type: ignore[import-untyped]

    import envs  # noqa: F401 - registers the environments the dataset names

    if not DATASET_ID.fullmatch(dataset_id):
        raise AnalyzeError(
            f"a Minari dataset id is NAMESPACE/NAME-vN (e.g. groundhog/fsm-vs-mdp-v0), got {dataset_id!r}"
        )
    if not episodes:
        raise AnalyzeError("the selection holds no valid episode to export")
    env_id, buffers = episode_buffers(episodes)
    name, arms = episodes[0].info.study, sorted({ep.info.arm for ep in episodes})
    env = gymnasium.make(env_id, study=str(study) if study is not None else name, arm=arms[0])
    text = (
        f"Exported by {CODE_VERSION} from study {name!r}, arms {', '.join(arms)}; {len(episodes)} episodes "
        f"({', '.join(ep.info.episode_id for ep in episodes[:3])}{', ...' if len(episodes) > 3 else ''}). "
        "Each episode's seed and options (arm, trial) replay it through the environment."
    )
    with _sized_once():
        made = minari.create_dataset_from_buffers(
            dataset_id,
            buffers,
            env=env.spec,
            eval_env=env.spec,
            author_email=author_email,
            algorithm_name=", ".join(sorted({ep.info.policy for ep in episodes})),
            author="groundhog",
            description=(description + "\n\n" if description else "") + text,
            data_format="arrow",
            jpeg_encoding=False,
        )
    made.storage.update_metadata({"dataset_size": made.storage.get_size()})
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
