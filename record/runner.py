"""The Monte Carlo runner: record every trial of a study as an episode file, resumably.

Trials run in a local process pool (default: one worker per core). A trial is a pure function of
(arm, trial index), so the run is idempotent: episodes already present and valid are skipped,
unfinished ``.partial`` files are redone, and an interrupted run is resumed by running it again.
Workers write a batch of trials, make them durable with one ``sync`` and only then rename them to
their final names; on Ctrl-C the runner lets the running batches finish and commit, so every
finished episode is intact.
"""

from __future__ import annotations

import dataclasses
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import msgspec

from ._gc import paused_gc
from .agents import prepare_policy, traffic_controller
from .errors import EpisodeError, RecordError
from .policy_cache import PolicyCache
from .reader import read_episode
from .scenario import FullMapScenario, SwarmScenario, TrafficScenario, scenario_sha256, scenario_toml
from .study import Arm, Study
from .trial import TrialContext, episode_id, episode_path, run_trial
from .worlds.fullmap import fullmap_knowledge
from .writer import PARTIAL_SUFFIX, commit_episodes

__all__ = ["RecordReport", "parse_shard", "record_study", "select_arms", "study_dir"]


@dataclass
class RecordReport:
    """What a ``record`` run did.

    Attributes:
        study: study name; ``out`` the study's output directory.
        planned: trials selected (arms × trials, after sharding).
        recorded: trials simulated and written in this run.
        skipped: valid episodes that were already present.
        redone: broken or unfinished files that were recorded again.
        training: Groundhog Day training episodes recorded in this run.
        seconds: wall time of the run.
        interrupted: the run was stopped by Ctrl-C (re-run to resume).
    """

    study: str
    out: Path
    planned: int = 0
    recorded: int = 0
    skipped: int = 0
    redone: int = 0
    training: int = 0
    seconds: float = 0.0
    interrupted: bool = False
    arms: list[str] = field(default_factory=list)


def study_dir(out: Path, study: Study) -> Path:
    """``OUT/<study name>`` — where everything of a study goes."""
    return Path(out) / study.name


def parse_shard(text: str) -> tuple[int, int]:
    """Parse ``i/N`` (0 ≤ i < N)."""
    try:
        i_text, n_text = text.split("/")
        i, n = int(i_text), int(n_text)
    except ValueError:
        raise RecordError(f"--shard expects i/N such as 0/4, got {text!r}") from None
    if n <= 0 or not 0 <= i < n:
        raise RecordError(f"--shard expects 0 <= i < N, got {text!r}")
    return i, n


def select_arms(study: Study, names: Sequence[str] | None) -> list[Arm]:
    """The arms named (an arm name, or a group or column name selecting all of its arms)."""
    if not names:
        return list(study.arms)
    chosen: list[Arm] = []
    for name in names:
        matches = [a for a in study.arms if name in (a.name, a.group, a.column)]
        if not matches:
            known = ", ".join(a.name for a in study.arms)
            raise RecordError(f"study {study.name} has no arm, group or column {name!r}; arms: {known}")
        chosen.extend(a for a in matches if a not in chosen)
    return sorted(chosen, key=lambda a: a.index)


def _existing_status(path: Path, ctx: TrialContext, trial: int) -> str:
    """``valid``, ``broken`` or ``foreign`` (a valid episode of another scenario or seed)."""
    try:
        ep = read_episode(path)
    except EpisodeError:
        return "broken"
    info = ep.info
    if ep.summary is None or ep.summary.salvaged or ep.summary.steps_run != ctx.arm.scenario.steps:
        return "broken"  # a salvaged or short episode is recorded again in full
    if (
        info.episode_id != episode_id(ctx.study, ctx.arm.name, trial)
        or info.seed_entropy != ctx.root_seed
        or info.scenario_sha256 != ctx.arm.scenario_sha256
    ):
        return "foreign"
    return "valid"


# -- worker side ---------------------------------------------------------------------------------

_WORKER: dict[str, object] = {}


def _init_worker(contexts: dict[str, TrialContext], episodes: str, cache_dir: str) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides how to stop
    _WORKER["contexts"] = contexts
    _WORKER["episodes"] = Path(episodes)
    _WORKER["cache"] = PolicyCache(Path(cache_dir))


def _run_batch(arm: str, trials: list[int]) -> int:
    contexts: dict[str, TrialContext] = _WORKER["contexts"]  # type: ignore[assignment]
    episodes: Path = _WORKER["episodes"]  # type: ignore[assignment]
    cache: PolicyCache = _WORKER["cache"]  # type: ignore[assignment]
    ctx = contexts[arm]
    with paused_gc():
        partials = [run_trial(ctx, t, episode_path(episodes, arm, t), cache, defer_commit=True) for t in trials]
    commit_episodes(partials)
    return len(partials)


_RAY_CACHES: dict[str, PolicyCache] = {}


def _ray_batch(ctx: TrialContext, arm: str, trials: list[int], episodes: str, cache_dir: str) -> int:
    """One batch of trials in a Ray worker: the same pure trial function, the same commit."""
    cache = _RAY_CACHES.get(cache_dir)
    if cache is None:
        cache = _RAY_CACHES[cache_dir] = PolicyCache(Path(cache_dir))
    with paused_gc():
        partials = [run_trial(ctx, t, episode_path(Path(episodes), arm, t), cache, defer_commit=True) for t in trials]
    commit_episodes(partials)
    return len(partials)


def _run_ray(todo, contexts, episodes, cache, n_workers, bar, report, stop: _StopRequest) -> None:
    """Submit batches of trials to Ray (``RAY_ADDRESS`` joins a cluster; otherwise a local instance).

    Workers write episodes straight to ``episodes``, so a cluster needs it on a shared file system.
    """
    try:
        import ray
    except ImportError:
        raise RecordError("--engine ray needs Ray: pip install 'groundhog[ray]'") from None
    started = not ray.is_initialized()
    if started:
        address = os.environ.get("RAY_ADDRESS")
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
        if address:
            ray.init(address=address, **kwargs)
        else:
            ray.init(num_cpus=n_workers, **kwargs)
    try:
        remote = ray.remote(_ray_batch)
        total = sum(len(v) for v in todo.values())
        batch = max(1, min(50, math.ceil(total / (n_workers * 8))))
        queue = [(arm, trials[k : k + batch]) for arm, trials in todo.items() for k in range(0, len(trials), batch)]
        queue.reverse()
        pending: list[Any] = []
        while pending or (queue and not stop.requested):
            while queue and not stop.requested and len(pending) < n_workers * 2:
                arm, trials = queue.pop()
                pending.append(remote.remote(contexts[arm], arm, trials, str(episodes), str(cache.root)))
            done, pending = ray.wait(pending, num_returns=1, timeout=0.5)
            for ref in done:
                n = ray.get(ref)
                report.recorded += n
                if bar is not None:
                    bar.update(n)
    finally:
        if started:
            ray.shutdown()


# -- parent side ---------------------------------------------------------------------------------


def record_study(
    study: Study,
    *,
    out: Path,
    trials: int | None = None,
    arms: Sequence[str] | None = None,
    seed: int | None = None,
    workers: int | None = None,
    shard: tuple[int, int] | None = None,
    progress: bool = True,
    cache_dir: Path | None = None,
    force: bool = False,
    foxglove: bool = False,
    virtual_swarm: Callable[..., Any] | None = None,
    engine: str = "local",
) -> RecordReport:
    """Record the trials of ``study`` under ``OUT/<study>/episodes/<arm>/trial-NNNNNN.mcap``.

    Args:
        study: the decoded study.
        out: output root.
        trials: trials per arm (default: the study's ``trials``).
        arms: arm, group or column names to run (default: all arms).
        seed: root seed (default: the study's ``seed``).
        workers: processes (default: one per core); 1 runs in this process.
        shard: ``(i, N)`` — run only the trials with ``trial % N == i``.
        progress: show a progress bar on stderr.
        cache_dir: solved-policy cache (default ``$GROUNDHOG_CACHE`` or ``~/.cache/groundhog``).
        force: overwrite valid episodes recorded with another seed or scenario.
        foxglove: also write the ``/foxglove/grid`` and ``/foxglove/scene`` topics (episodes already
            present are kept as they are).
        virtual_swarm: the loader of prior episodes as virtual agents, needed by Groundhog Day arms
            (``replay.virtual_swarm.load_virtual_swarm``; ``record`` cannot import ``replay``).

    Raises:
        RecordError: bad arguments, or existing episodes of another seed/scenario without ``force``.
    """
    started = time.perf_counter()
    n_trials = study.trials if trials is None else trials
    if n_trials <= 0:
        raise RecordError(f"--trials must be positive, got {n_trials}")
    root_seed = study.seed if seed is None else seed
    if root_seed < 0:
        raise RecordError(f"--seed must be non-negative, got {root_seed}")
    selected = select_arms(study, arms)
    sdir = study_dir(out, study)
    episodes = sdir / "episodes"
    report = RecordReport(study=study.name, out=sdir, arms=[a.name for a in selected])
    cache = PolicyCache(cache_dir)
    contexts = {a.name: TrialContext(study.name, a, root_seed, foxglove) for a in selected}
    # Groundhog Day arms: record (or find) their training episodes first, then replay them.
    for arm in selected:
        if isinstance(arm.scenario, SwarmScenario) and arm.scenario.replay_mode != "none":
            if virtual_swarm is None:
                raise RecordError(
                    f"arm {arm.name} replays prior episodes (Groundhog Day); record it with `groundhog record` "
                    "or replay.record_study, which provide the virtual-swarm loader"
                )
            paths = _training(study, arm, sdir, root_seed, cache, virtual_swarm, report, force)
            contexts[arm.name] = TrialContext(study.name, arm, root_seed, foxglove, tuple(paths), virtual_swarm)

    todo: dict[str, list[int]] = {}
    foreign: list[Path] = []
    for arm in selected:
        ctx = contexts[arm.name]
        arm_dir = episodes / arm.name
        if arm_dir.is_dir():
            for stale in arm_dir.glob(f"*{PARTIAL_SUFFIX}"):
                stale.unlink()
        for t in range(n_trials):
            if shard is not None and t % shard[1] != shard[0]:
                continue
            report.planned += 1
            path = episode_path(episodes, arm.name, t)
            if path.exists():
                status = _existing_status(path, ctx, t)
                if status == "valid":
                    report.skipped += 1
                    continue
                if status == "foreign" and not force:
                    foreign.append(path)
                    continue
                report.redone += 1
            todo.setdefault(arm.name, []).append(t)
    if foreign:
        raise RecordError(
            f"{len(foreign)} existing episode(s) were recorded with another seed or scenario "
            f"(first: {foreign[0]}); use another --out, or --force to overwrite them"
        )

    # Solve what the arms need once, here, so the workers only load from the cache.
    for arm in selected:
        if arm.name in todo and isinstance(arm.scenario, FullMapScenario):
            sc = arm.scenario
            world_knowledge = fullmap_knowledge(arm.grid, battery_size=sc.battery_size, robot=0)
            prepare_policy(sc.policy, world_knowledge, cache, reward_fallthrough=sc.reward_fallthrough)
        elif arm.name in todo and isinstance(arm.scenario, TrafficScenario):
            if progress:
                cache.announce = lambda line: print(line, file=sys.stderr, flush=True)
            traffic_controller(arm.scenario, cache)
            cache.announce = None

    total = sum(len(v) for v in todo.values())
    n_workers = max(1, workers if workers is not None else (os.cpu_count() or 1))
    bar = _progress(total, study.name, progress)
    stop = _StopRequest()
    try:
        with stop:
            if total:
                if engine == "ray":
                    _run_ray(todo, contexts, episodes, cache, n_workers, bar, report, stop)
                elif n_workers == 1 or total <= 8:
                    _run_inline(todo, contexts, episodes, cache, bar, report, stop)
                else:
                    _run_pool(todo, contexts, episodes, cache, n_workers, bar, report, stop)
    except KeyboardInterrupt:
        stop.requested = True
    finally:
        if bar is not None:
            bar.close()
    report.interrupted = stop.requested
    report.seconds = time.perf_counter() - started
    return report


class _StopRequest:
    """Ctrl-C asks the run to stop after the trials in progress; a second Ctrl-C stops at once."""

    def __init__(self) -> None:
        self.requested = False
        self._previous: object = None
        self._installed = False

    def __enter__(self) -> _StopRequest:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handle)
            self._installed = True
        return self

    def __exit__(self, *exc: object) -> None:
        if self._installed:
            signal.signal(signal.SIGINT, self._previous)  # type: ignore[arg-type]

    def _handle(self, signum: int, frame: object) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True


TRAINING_STREAM = 10_000


def training_arm(arm: Arm) -> Arm:
    """The arm whose trials are the training episodes of a Groundhog Day arm (no replay of its own)."""
    scenario = msgspec.structs.replace(arm.scenario, replay_mode="none")
    text = scenario_toml(scenario)
    return dataclasses.replace(
        arm, name=f"{arm.name}.training", scenario=scenario, scenario_toml=text, scenario_sha256=scenario_sha256(text)
    )


def _training(study, arm, sdir, root_seed, cache, virtual_swarm, report, force) -> list[Path]:
    """Record the missing training episodes of ``arm`` (sequentially; recursive ones depend on
    the earlier ones) and return all their paths, in order."""
    sc = arm.scenario
    train = training_arm(arm)
    directory = sdir / "training"
    paths: list[Path] = []
    for k in range(sc.replay_count):
        prior = tuple(paths) if sc.replay_mode == "recursive" else ()
        ctx = TrialContext(
            study.name, train, root_seed, False, prior, virtual_swarm if prior else None, TRAINING_STREAM
        )
        path = episode_path(directory, train.name, k)
        status = _existing_status(path, ctx, k) if path.exists() else "missing"
        if status == "foreign" and not force:
            raise RecordError(
                f"training episode {path} was recorded with another seed or scenario; use another --out, or --force"
            )
        if status != "valid":
            partial = path.with_name(path.name + PARTIAL_SUFFIX)
            partial.unlink(missing_ok=True)
            run_trial(ctx, k, path, cache)
            report.training += 1
        paths.append(path)
    return paths


def _progress(total: int, name: str, enabled: bool):
    if not enabled or total == 0:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=name, unit="trial", dynamic_ncols=True, smoothing=0.1)


def _run_inline(todo, contexts, episodes, cache, bar, report, stop: _StopRequest) -> None:
    batch = 25
    for arm, trials in todo.items():
        ctx = contexts[arm]
        for k in range(0, len(trials), batch):
            partials: list[Path] = []
            try:
                with paused_gc():
                    for t in trials[k : k + batch]:
                        partials.append(run_trial(ctx, t, episode_path(episodes, arm, t), cache, defer_commit=True))
                        if stop.requested:
                            break
            finally:
                commit_episodes(partials)
                report.recorded += len(partials)
                if bar is not None:
                    bar.update(len(partials))
            if stop.requested:
                return


def _run_pool(todo, contexts, episodes, cache, n_workers, bar, report, stop: _StopRequest) -> None:
    total = sum(len(v) for v in todo.values())
    batch = max(1, min(50, math.ceil(total / (n_workers * 8))))
    jobs = [(arm, trials[k : k + batch]) for arm, trials in todo.items() for k in range(0, len(trials), batch)]
    queue = list(reversed(jobs))
    pending: set[Future[int]] = set()
    with ProcessPoolExecutor(
        max_workers=n_workers,
        mp_context=get_context("fork" if sys.platform.startswith("linux") else "spawn"),
        initializer=_init_worker,
        initargs=(contexts, str(episodes), str(cache.root)),
    ) as executor:
        # After Ctrl-C nothing new starts; the batches already running finish and commit.
        while pending or (queue and not stop.requested):
            while queue and not stop.requested and len(pending) < n_workers * 2:
                arm, trials = queue.pop()
                pending.add(executor.submit(_run_batch, arm, trials))
            done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            for fut in done:
                n = fut.result()
                report.recorded += n
                if bar is not None:
                    bar.update(n)
