"""Re-simulate an episode from its stored scenario and seed and check that every step matches.

This is the determinism check a user runs on data they received: the scenario comes from the
episode's ``scenario.toml``, the map from ``map.txt``, the random streams from its seed and spawn
key, and (Groundhog Day) the replayed episodes from the dataset it sits in, each checked against
the sha256 the episode recorded. The re-simulated messages and summary are compared with the
recorded ones; the first difference is reported by step, topic, agent and field.
"""

from __future__ import annotations

import tempfile
import tomllib
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import msgspec

from record.config import SCENARIO_TYPES, Arm, ExternalPolicy, Study, parse_map, scenario_sha256
from record.episode import (
    NS_PER_STEP,
    TRAINING_STREAM,
    ArmIdentity,
    EpisodeInfo,
    check_arm,
    dataset_root_of,
    file_sha256,
    is_link,
    is_training_arm,
    read_episode,
    replayed_episode_path,
)
from record.errors import EpisodeError, RecordError
from record.run import Resources, TrialContext, load_virtual_swarm, run_trial
from record.run.external import Factory, code_for
from record.version import NUMPY_TRAFFIC_VERSIONS

from .errors import ReplayError

__all__ = ["StudyArms", "Verification", "verify_episode", "verify_episodes"]


@dataclass(frozen=True)
class Verification:
    """The outcome: ``ok``, the number of steps compared, and the first difference (or None)."""

    path: Path
    ok: bool
    steps: int
    difference: str | None
    #: Why the episode could not be re-simulated at all, or is not of the study given.
    error: str | None = None


@dataclass(frozen=True)
class StudyArms:
    """The arms of the study episodes are checked against (``replay verify --study``): its name and
    each arm's identity (:class:`record.episode.ArmIdentity`)."""

    name: str
    arms: Mapping[str, ArmIdentity]

    @classmethod
    def of(cls, study: Study) -> StudyArms:
        return cls(study.name, {a.name: ArmIdentity.of(a) for a in study.arms})

    def check(self, path: Path, info: EpisodeInfo, attachments: dict[str, bytes]) -> None:
        """``path`` is an episode of one of these arms.

        Raises:
            EpisodeError: it is of another study, of no arm of it, or not of the arm it names.
        """
        if info.study != self.name:
            raise EpisodeError(path, f"an episode of study {info.study!r}, not of {self.name!r}")
        identity = self.arms.get(info.arm)
        if identity is None:
            raise EpisodeError(path, f"study {self.name!r} has no arm {info.arm!r}")
        check_arm(path, info, attachments, info.arm, identity)


def _verify_one(
    job: tuple[Path, str | None, StudyArms | None, Path | None, Mapping[str, str | Factory] | None],
) -> Verification:
    path, cache_dir, study, root, policies = job
    try:
        return verify_episode(path, resources=_process_resources(cache_dir), study=study, root=root, policies=policies)
    except (EpisodeError, ReplayError) as exc:
        return Verification(path, False, 0, None, str(exc))


_RESOURCES: dict[str | None, Resources] = {}


def _process_resources(cache_dir: str | None) -> Resources:
    """One set of resources per process and cache (solved policies and decision-makers are reused)."""
    if cache_dir not in _RESOURCES:
        _RESOURCES[cache_dir] = Resources.at(cache_dir)
    return _RESOURCES[cache_dir]


def verify_episodes(
    paths: Iterable[Path],
    *,
    workers: int = 1,
    fresh_policies: bool = False,
    study: Study | None = None,
    root: Path | None = None,
    policies: Mapping[str, str | Factory] | None = None,
) -> Iterator[Verification]:
    """Verify many episodes (in ``workers`` processes), yielding results in the order given.

    An episode that cannot be re-simulated (unreadable, a real or imported trial, replayed
    episodes missing) yields a failed :class:`Verification` whose ``error`` says why.

    Args:
        fresh_policies: solve every MDP and POMDP policy the episodes need again, in a private
            cache that lives as long as this call, instead of loading them from the user's policy
            cache (whose files are used only if sealed with this user's key and checked — manifest,
            sha256, values against the model — so they rest on that key staying private).
        study: the study the episodes were recorded by: each must be an episode of one of its
            arms — that arm's scenario, stream index and map — which is what exposes arms
            relabelled consistently (folders, names and ids swapped), a copy no file alone betrays.
        root: the dataset root the replayed episodes of Groundhog Day episodes are looked up in
            (default: the dataset each episode lies in, ``ROOT/<study>/episodes/<arm>/``).
        policies: the code of external decision-makers (as :func:`record.run.record_study` takes
            it), to re-simulate the episodes of arms that declare one.
    """
    paths = [Path(p) for p in paths]
    with tempfile.TemporaryDirectory(prefix="groundhog-verify-policies-") as private:
        cache_dir = private if fresh_policies else None
        arms = StudyArms.of(study) if study is not None else None
        jobs = [(p, cache_dir, arms, root, policies) for p in paths]
        if workers <= 1 or len(paths) < 2:
            for job in jobs:
                yield _verify_one(job)
            return
        from record.workers import worker_context

        with worker_context().Pool(workers) as pool:
            yield from pool.imap(_verify_one, jobs, chunksize=4)


def _replayed_paths(path: Path, study: str, replayed: list[str], root: Path | None) -> list[Path]:
    """The episodes ``path`` replayed, found in the dataset ``root`` (default: the one it lies in)
    and checked against their recorded sha256."""
    out = []
    if replayed and root is None:
        try:
            root = dataset_root_of(path, study)
        except RecordError as exc:
            raise ReplayError(f"{exc} (--root), to find the {len(replayed)} episodes it replays") from None
    for entry in replayed:
        episode_id, _, digest = entry.partition(" sha256:")
        try:
            candidate = replayed_episode_path(path, episode_id, root)
        except RecordError as exc:
            raise ReplayError(f"{path} replays {episode_id!r}: {exc}") from None
        if is_link(candidate) or not candidate.is_file():
            raise ReplayError(f"{path} replays {episode_id}, which is not a file at {candidate}")
        if file_sha256(candidate) != digest:
            raise ReplayError(f"{path} replays {episode_id}, but {candidate} has another sha256 than recorded")
        out.append(candidate)
    return out


def _first_difference(a: object, b: object, where: str) -> str | None:
    da, db = msgspec.to_builtins(a), msgspec.to_builtins(b)
    if da == db:
        return None
    if isinstance(da, dict) and isinstance(db, dict):
        for key in da:
            if da.get(key) != db.get(key):
                if isinstance(da.get(key), list) and isinstance(db.get(key), list):
                    for i, (x, y) in enumerate(zip(da[key], db[key], strict=False)):
                        if x != y:
                            if isinstance(x, dict) and isinstance(y, dict):
                                field = next(k for k in x if x.get(k) != y.get(k))
                                label = f"agent {x.get('id', i)}" if key == "agents" else f"{key}[{i}]"
                                ours, theirs = x[field], y.get(field)
                                return f"{where}, {label}, field {field}: recorded {ours!r}, re-simulated {theirs!r}"
                            return f"{where}, field {key}[{i}]: recorded {x!r}, re-simulated {y!r}"
                    return f"{where}, field {key}: recorded {len(da[key])} items, re-simulated {len(db[key])}"
                return f"{where}, field {key}: recorded {da.get(key)!r}, re-simulated {db.get(key)!r}"
    return f"{where}: recorded {da!r}, re-simulated {db!r}"


def verify_episode(
    path: Path,
    *,
    resources: Resources | None = None,
    study: StudyArms | None = None,
    root: Path | None = None,
    policies: Mapping[str, str | Factory] | None = None,
) -> Verification:
    """Re-simulate ``path`` and compare it with what it records (with ``study``: after checking it
    is an episode of one of the study's arms, see :func:`verify_episodes`). A Groundhog Day
    episode's replayed episodes are looked up in the dataset ``root`` (default: the dataset the
    episode lies in), never outside it.

    Raises:
        ReplayError: the episode cannot be re-simulated (unknown world, missing replayed episodes).
    """
    path = Path(path)
    recorded = read_episode(path)
    info = recorded.info
    if study is not None:
        try:
            study.check(path, info, recorded.attachments)
        except EpisodeError as exc:
            return Verification(path, False, 0, None, f"not of the study given: {exc.detail}")
    if info.world == "foraging-real":
        raise ReplayError(f"{path}: a real trial cannot be re-simulated (its outcomes came from hardware)")
    if info.source:
        raise ReplayError(f"{path}: an imported episode ({info.source}) cannot be re-simulated: it has no seed")
    try:
        raw = tomllib.loads(recorded.scenario_text())
    except tomllib.TOMLDecodeError as exc:
        raise ReplayError(f"{path}: scenario.toml is not valid TOML: {exc}") from None
    except RecursionError:
        raise ReplayError(f"{path}: scenario.toml nests arrays or tables beyond any scenario") from None
    scenario_type = SCENARIO_TYPES.get(raw.get("world", ""))
    if scenario_type is None:
        raise ReplayError(f"{path}: cannot re-simulate world {raw.get('world')!r}")
    stored = recorded.scenario_text()
    if scenario_sha256(stored) != info.scenario_sha256:
        return Verification(path, False, 0, "scenario.toml does not match the scenario_sha256 of the episode record")
    try:
        scenario = msgspec.convert(raw, scenario_type)
    except msgspec.ValidationError as exc:
        raise ReplayError(f"{path}: scenario.toml is not a valid {raw.get('world')} scenario: {exc}") from None
    # Fields added to the scenario since the file was written take their defaults (the format's
    # evolution rule), so the stored text, not its re-encoding, is what the hash covers.
    text = stored
    grid = None if info.world in ("traffic", "gymnasium") else parse_map(recorded.map_text(), name=info.arm)
    stream = TRAINING_STREAM if is_training_arm(info.arm) else 0
    arm = Arm(
        name=info.arm,
        index=info.spawn_key[0] - stream,
        group=info.group,
        column=info.column,
        group_label=info.group,
        column_label=info.column,
        scenario=scenario,
        scenario_toml=text,
        scenario_sha256=info.scenario_sha256,
        grid=grid,
    )
    replay = tuple(_replayed_paths(path, info.study, info.replayed, root))
    external = None
    if isinstance(getattr(scenario, "policy", None), ExternalPolicy):
        external = code_for(arm, policies or {})
        if external is None:
            raise ReplayError(
                f"{path}: arm {info.arm} has the external decision-maker {scenario.policy.name!r}: name its "
                f"code to re-simulate it (--policy {info.group}=MODULE:FACTORY; API: policies=)"
            )
    ctx = TrialContext(
        info.study,
        arm,
        info.seed_entropy,
        False,
        replay,
        load_virtual_swarm if replay else None,
        stream,
        external,
        reference=info.world == "traffic" and info.code_version in NUMPY_TRAFFIC_VERSIONS,
    )
    with tempfile.TemporaryDirectory(prefix="groundhog-verify-") as tmp:
        again_path = run_trial(ctx, info.trial, Path(tmp) / "again.mcap", resources or Resources())
        again = read_episode(again_path)
        mine = [m for m in recorded.raw if not m.topic.startswith("/foxglove/")]
        theirs = [m for m in again.raw if not m.topic.startswith("/foxglove/")]
        steps = 0
        for a, b in zip(mine, theirs, strict=False):
            if a.topic == "/step":
                steps += 1
            if a.topic != b.topic or a.log_time != b.log_time:
                where = f"step {a.log_time // NS_PER_STEP}"
                return Verification(path, False, steps, f"{where}: recorded {a.topic}, re-simulated {b.topic}")
            if a.data != b.data:  # equal bytes are equal messages; otherwise compare what they mean
                where = f"step {a.log_time // NS_PER_STEP}, topic {a.topic}"
                diff = _first_difference(recorded.decode(a), again.decode(b), where)
                if diff is not None:
                    return Verification(path, False, steps, diff)
        if len(mine) != len(theirs):
            return Verification(path, False, steps, f"recorded {len(mine)} messages, re-simulated {len(theirs)}")
        diff = _first_difference(recorded.summary, again.summary, "summary")
        return Verification(path, diff is None, steps, diff)
