"""Import a local Minari dataset (Farama's offline-RL format) as Groundhog episodes of the generic
``gymnasium`` world, one per Minari episode.

The dataset is read through Minari's public API from its local store (``MINARI_DATASETS_PATH``) or
a folder — never downloaded — and treated as received data: its sizes are bounded before anything
is read, its spaces must be ones the format describes (Box, Discrete, MultiDiscrete, MultiBinary,
Dict/Tuple of them), every observation and action is checked against them, every episode's arrays
must have the lengths Minari promises (N + 1 observations for N actions, N rewards, N ends), and
nothing it names — dataset id, environment id, algorithm — chooses a path or is imported: the
study and arm names come from the options (or a safe spelling of the dataset's name).

Each episode records the observation each step began from, the action, the reward and the two
ends (``/gym/step``); Minari's final observation (after the last action) has no step to go with
and is counted, not kept. An episode whose last step ends neither way (a collection stopped
mid-episode) is marked truncated there, and counted.
"""

from __future__ import annotations

import os
import re
import stat
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgspec
import numpy as np

from policies.errors import one_line

from ..config.scenario import ExternalPolicy, GymnasiumScenario, policy_name, scenario_sha256, scenario_toml
from ..episode.gym_spaces import SpaceError, check_value, describe, encode
from ..episode.layout import file_sha256
from ..episode.schema import EPISODE_FORMAT, EpisodeInfo, GymStep
from ..episode.summary import summary_of_return
from ..errors import ImportSourceError
from ..version import CODE_VERSION
from ..worlds.gym_env import gym_note_for
from .common import ImportReport, new_episode_path, write_imported_episode

__all__ = ["MAX_DATASET_STEPS", "MinariImportOptions", "import_minari"]

#: The most steps a dataset (and one episode) may declare; beyond, it is refused before reading.
MAX_DATASET_STEPS = 20_000_000
MAX_EPISODE_STEPS = 1_000_000
_SAFE = re.compile(r"[^A-Za-z0-9_.-]+")
_ENV_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9_./-]{0,127}")


@dataclass(frozen=True)
class MinariImportOptions:
    """Where the episodes go: ``OUT/<study>/episodes/<arm>/trial-NNNNNN.mcap`` from ``first_trial``
    (study default: the dataset's name, spelled safely; arm default ``imported``)."""

    study: str = ""
    arm: str = "imported"
    first_trial: int = 0


#: The most files a dataset folder may hold (Minari writes a few per episode).
MAX_FILES = 4_000_000
_ID = re.compile(r"[-_A-Za-z0-9][-_A-Za-z0-9/]*[-_A-Za-z0-9]/[-_A-Za-z0-9]+-v\d+|[-_A-Za-z0-9]+-v\d+")


def _folder_of(source: str | Path) -> Path:
    """The dataset's folder: the path given, or the id's folder in Minari's local store."""
    path = Path(source)
    if path.is_dir():
        return path
    if not _ID.fullmatch(str(source)):
        raise ImportSourceError(path, "is neither a folder nor a Minari dataset id (NAMESPACE/NAME-vN)")
    store = Path(os.environ.get("MINARI_DATASETS_PATH") or Path.home() / ".minari" / "datasets")
    return store / str(source)


def _check_files(folder: Path) -> None:
    """Every entry of the dataset's folder is a folder or a regular file (no link, FIFO or device:
    Minari would follow or block on them), and there are not unboundedly many."""
    count = 0
    for root, dirs, files in os.walk(folder, followlinks=False):
        for name in dirs + files:
            count += 1
            entry = Path(root) / name
            mode = entry.lstat().st_mode
            if count > MAX_FILES or not (stat.S_ISDIR(mode) or stat.S_ISREG(mode)):
                what = "more files than any Minari dataset" if count > MAX_FILES else "not a regular file or folder"
                raise ImportSourceError(folder, f"{entry.relative_to(folder)}: {what}")


def _open(source: str | Path) -> tuple[Any, Path]:
    from minari import MinariDataset, load_dataset  # type: ignore[import-untyped]

    path = Path(source)
    folder = _folder_of(source)
    if folder.is_dir():
        _check_files(folder)
    try:
        if path.is_dir():
            data = path / "data" if (path / "data").is_dir() else path
            return MinariDataset(data), data
        dataset = load_dataset(str(source), download=False)
    except (ValueError, FileNotFoundError, KeyError, OSError) as exc:
        raise ImportSourceError(path, f"not a local Minari dataset: {one_line(str(exc))}") from None
    return dataset, Path(dataset.storage.data_path)


def _leaf(tree: Any, t: int) -> Any:
    if isinstance(tree, dict):
        return {k: _leaf(v, t) for k, v in tree.items()}
    if isinstance(tree, tuple | list):
        return tuple(_leaf(v, t) for v in tree)
    return tree[t]


def _length(tree: Any) -> int:
    if isinstance(tree, dict):
        lengths = {_length(v) for v in tree.values()}
    elif isinstance(tree, tuple | list):
        lengths = {_length(v) for v in tree}
    else:
        return len(tree)
    if len(lengths) != 1:
        raise ValueError("the parts of a value hold different numbers of entries")
    return lengths.pop()


def _text(value: Any) -> str | None:
    """A short one-line string of received metadata (None for anything else)."""
    return one_line(value)[:120] if isinstance(value, str) and value else None


def _exported_from(dataset: Any, episode: Any, k: int) -> dict[str, Any]:
    """Where a Groundhog export's episode came from — study, arm, trial, episode id, the version
    that exported it — as the dataset's metadata (key ``groundhog_export``) and the episode's options
    say; empty for any other dataset. Received text: strings cut to one short line, numbers checked,
    never used as a path or a name."""
    origin = dataset.storage.metadata.get("groundhog_export")
    if not isinstance(origin, dict):
        return {}
    found: dict[str, Any] = {"by": _text(origin.get("by")), "study": _text(origin.get("study"))}
    ids = origin.get("episode_ids")
    if isinstance(ids, list) and 0 <= k < len(ids):
        found["episode_id"] = _text(ids[k])
    found["robot"] = _text(origin.get("robot"))
    try:
        meta = next(iter(dataset.storage.get_episode_metadata([episode])))
    except (StopIteration, KeyError, ValueError, TypeError, OSError):
        meta = {}
    options = meta.get("options") if isinstance(meta, dict) else None
    if isinstance(options, dict):
        found["arm"] = _text(options.get("arm"))
        trial = options.get("trial")
        if isinstance(trial, int) and not isinstance(trial, bool) and 0 <= trial < 2**63:
            found["trial"] = trial
    seed = meta.get("seed") if isinstance(meta, dict) else None
    if isinstance(seed, int) and not isinstance(seed, bool) and 0 <= seed < 2**128:
        found["seed"] = seed
    return {key: value for key, value in found.items() if value is not None}


def import_minari(source: str | Path, out: Path, options: MinariImportOptions | None = None) -> ImportReport:
    """Import every episode of a local Minari dataset (an id in the local store, or a folder).

    Raises:
        ImportSourceError: in one line, naming the dataset, the episode and step where it applies.
    """
    options = options or MinariImportOptions()
    where = Path(str(source))
    try:
        return _import(source, where, out, options)
    except (ValueError, KeyError, TypeError, AttributeError, OSError) as exc:  # what Minari raises on bad metadata
        raise ImportSourceError(
            where, f"not a Minari dataset this importer reads: {one_line(str(exc))[:300]}"
        ) from None


def _import(source: str | Path, where: Path, out: Path, options: MinariImportOptions) -> ImportReport:
    dataset, data_path = _open(source)
    metadata = data_path / "metadata.json"
    digest = file_sha256(metadata) if metadata.is_file() else "0" * 64
    report = ImportReport(where, digest)
    if not 0 <= dataset.total_steps <= MAX_DATASET_STEPS or dataset.total_episodes < 0:
        raise ImportSourceError(
            where, f"declares {dataset.total_steps:,} steps, beyond the limit of {MAX_DATASET_STEPS:,}"
        )
    try:
        obs_desc, act_desc = describe(dataset.observation_space), describe(dataset.action_space)
    except SpaceError as exc:
        raise ImportSourceError(where, str(exc)) from None
    dataset_id = one_line(str(dataset.id))[:200]
    spec = dataset.env_spec
    env_id = spec.id if spec is not None and isinstance(spec.id, str) and _ENV_ID.fullmatch(spec.id) else "unknown-v0"
    kwargs: dict[str, bool | int | float | str] = {}
    for key, value in spec.kwargs.items() if spec is not None else ():
        if (
            isinstance(key, str)
            and key.isidentifier()
            and isinstance(value, bool | int | float | str)
            and len(kwargs) < 32
        ):
            kwargs[key] = value
        else:
            report.counts["environment arguments not carried over (not scalars)"] += 1
    label = _SAFE.sub("-", str(getattr(dataset.spec, "dataset_name", "") or "minari")).strip("-.")[:64] or "minari"
    study = options.study or label
    longest = max(
        (len(ep.actions) if hasattr(ep.actions, "__len__") else 0 for ep in dataset.iterate_episodes()), default=1
    )
    scenario = GymnasiumScenario(
        env_id=env_id,
        kwargs=kwargs,
        steps=max(1, min(longest, MAX_EPISODE_STEPS)),
        policy=ExternalPolicy(name="minari"),
    )
    text = scenario_toml(scenario)
    attachments = {
        "scenario.toml": ("application/toml", text.encode()),
        "gym.json": ("application/json", gym_note_for(scenario, dataset.observation_space, dataset.action_space, None)),
    }
    obs_space, act_space = dataset.observation_space, dataset.action_space
    for k, ep in enumerate(dataset.iterate_episodes()):
        trial = options.first_trial + k
        at = f"episode {ep.id}"
        try:
            n = _length(ep.actions)
            if n > MAX_EPISODE_STEPS or n == 0:
                raise ValueError(f"{n:,} steps (an episode holds 1 to {MAX_EPISODE_STEPS:,})")
            if _length(ep.observations) != n + 1:
                raise ValueError(f"{_length(ep.observations)} observations for {n} actions (Minari stores N + 1)")
            rewards = np.asarray(ep.rewards, dtype=np.float64)
            ends = np.asarray(ep.terminations, dtype=bool), np.asarray(ep.truncations, dtype=bool)
            if rewards.shape != (n,) or ends[0].shape != (n,) or ends[1].shape != (n,):
                raise ValueError("rewards, terminations and truncations must hold one entry per action")
            if not np.isfinite(rewards).all():
                raise ValueError(f"reward {int(np.flatnonzero(~np.isfinite(rewards))[0])} is not a finite number")
        except (ValueError, TypeError) as exc:
            raise ImportSourceError(where, f"{at}: {exc}") from None
        steps = []
        for t in range(n):
            obs, action = encode(obs_space, _leaf(ep.observations, t)), encode(act_space, _leaf(ep.actions, t))
            obs, action = (
                msgspec.json.decode(msgspec.json.encode(obs)),
                msgspec.json.decode(msgspec.json.encode(action)),
            )
            try:
                check_value(obs_desc, obs, "observation")
                check_value(act_desc, action, "action")
            except SpaceError as exc:
                raise ImportSourceError(where, f"{at}, step {t}: {exc}") from None
            terminated, truncated = bool(ends[0][t]), bool(ends[1][t])
            if (terminated or truncated) and t != n - 1:
                raise ImportSourceError(where, f"{at}, step {t}: the episode ends here, yet {n - 1 - t} steps follow")
            if t == n - 1 and not (terminated or truncated):
                truncated = True
                report.counts["episodes stopped mid-way (marked truncated at their last step)"] += 1
            message = GymStep(
                step=t,
                observation=obs,
                action=action,
                reward=float(rewards[t]),
                terminated=terminated,
                truncated=truncated,
            )
            steps.append([("/gym/step", message)])
        report.counts["final observations not kept (no step follows them)"] += 1
        info = EpisodeInfo(
            format=EPISODE_FORMAT,
            episode_id=f"{study}/{options.arm}/{trial:06d}",
            study=study,
            arm=options.arm,
            group=options.arm,
            column=options.arm,
            world="gymnasium",
            policy=policy_name(scenario),
            true_model="",
            trial=trial,
            seed_entropy=0,
            spawn_key=[0, trial],
            steps=scenario.steps,
            agents=1,
            code_version=CODE_VERSION,
            scenario_sha256=scenario_sha256(text),
            content="full",
            source=f"minari:{_SAFE.sub('-', dataset_id)[:120]} sha256:{digest}",
        )
        path = new_episode_path(where, out, study, options.arm, trial)
        note = {"source": info.source, "kind": "minari episode", "dataset_id": dataset_id, "minari_episode": int(ep.id)}
        exported = _exported_from(dataset, ep.id, k)
        if exported:
            note["exported_from"] = exported
        total = float(sum(rewards.tolist()))
        report.episodes.append(
            write_imported_episode(path, info, attachments, steps, summary_of_return(n, total), note)
        )
    report.counts["episodes"] = len(report.episodes)
    return report
