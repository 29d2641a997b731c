"""The Monte Carlo runner: record every trial of a study as an episode file, resumably.

:func:`record_study` plans (:mod:`.plan`: what exists, what remains), records the Groundhog Day
training stages the arms replay (:mod:`.training`), solves the policies the arms need once, here,
so workers only load them (:func:`.decision_makers.prepare_arm`), and hands the trials to an
execution engine (:mod:`.engines`: this process, a local pool, Ray). A trial is a pure function of
(arm, trial index), so the run is idempotent and an interrupted run is resumed by running it again.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import sys
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from policies.errors import parameter

from ..config.arms import Arm, Study
from ..config.scenario import Scenario, SwarmScenario
from ..episode.layout import StudyLayout
from ..errors import FewerWorkersWarning, RecordError
from .decision_makers import prepare_arm, solve_traffic_policies
from .engines import ENGINES, StopRequest, Work, make_engine
from .external import Factory, resolve_policies
from .groundhog_day import load_virtual_swarm
from .plan import plan_trials, remember_recorded
from .policy_cache import PolicyCache
from .resources import Resources
from .training import record_training
from .trial import TrialContext

__all__ = ["RecordReport", "RunOptions", "parse_shard", "record_study", "select_arms"]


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
        recovered: finished trials a killed run had not committed, committed now (in ``skipped``).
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
    recovered: int = 0
    seconds: float = 0.0
    interrupted: bool = False
    arms: list[str] = field(default_factory=list)


def parse_shard(text: str) -> tuple[int, int]:
    """Parse ``i/N`` (0 ≤ i < N)."""
    try:
        i_text, n_text = text.split("/")
        i, n = int(i_text), int(n_text)
    except ValueError:
        raise RecordError(f"{parameter('shard')} expects i/N such as 0/4, got {text!r}") from None
    if n <= 0 or not 0 <= i < n:
        raise RecordError(f"{parameter('shard')} expects 0 <= i < N, got {text!r}")
    return i, n


def select_arms(study: Study, names: Sequence[str] | None) -> list[Arm]:
    """The arms named (an arm name, or a group or column name selecting all of its arms)."""
    if not names:
        return list(study.arms)
    chosen: list[Arm] = []
    for name in names:
        matches = [a for a in study.arms if name in (a.name, a.base, a.group, a.column)]
        if not matches:
            known = ", ".join(a.name for a in study.arms)
            raise RecordError(f"study {study.name} has no arm, group or column {name!r}; arms: {known}")
        chosen.extend(a for a in matches if a not in chosen)
    return sorted(chosen, key=lambda a: a.index)


@dataclass(frozen=True)
class RunOptions:
    """How a run executes — none of it changes a byte of any episode.

    Attributes:
        workers: processes (default: one per core); 1 runs in this process.
        engine: ``local`` (this process or a local pool) or ``ray``.
        shard: ``(i, N)`` — run only the trials with ``trial % N == i`` (Slurm job arrays).
        wait: when another process is recording the same study under ``out``, wait for it instead
            of refusing.
        progress: show a progress bar and what is being solved on stderr.
        cache_dir: solved-policy cache (default ``$GROUNDHOG_CACHE`` or ``~/.cache/groundhog``).
    """

    workers: int | None = None
    engine: str = "local"
    shard: tuple[int, int] | None = None
    wait: bool = False
    progress: bool = True
    cache_dir: Path | None = None

    def __post_init__(self) -> None:
        if self.workers is not None and self.workers < 1:
            raise RecordError(f"{parameter('workers')} must be at least 1, got {self.workers}")
        if self.engine not in ENGINES:
            raise RecordError(f"{parameter('engine')} must be one of {', '.join(ENGINES)}, got {self.engine!r}")
        if self.shard is not None and (self.shard[1] <= 0 or not 0 <= self.shard[0] < self.shard[1]):
            raise RecordError(f"{parameter('shard')} expects 0 <= i < N, got {self.shard[0]}/{self.shard[1]}")


def record_study(
    study: Study,
    *,
    out: Path,
    trials: int | None = None,
    arms: Sequence[str] | None = None,
    seed: int | None = None,
    force: bool = False,
    foxglove: bool = False,
    run: RunOptions | None = None,
    policies: Mapping[str, str | Factory] | None = None,
) -> RecordReport:
    """Record the trials of ``study`` under ``OUT/<study>/episodes/<arm>/trial-NNNNNN.mcap`` — every
    arm, Groundhog Day included: an arm that replays prior episodes first records (or finds) its
    training episodes under ``OUT/<study>/training/``, then replays them as virtual agents.

    Args:
        study: the decoded study.
        out: output root.
        trials: trials per arm (default: the study's ``trials``).
        arms: arm, group or column names to run (default: all arms).
        seed: root seed (default: the study's ``seed``).
        force: overwrite valid episodes recorded with another seed or scenario.
        foxglove: also write the ``/foxglove/grid`` and ``/foxglove/scene`` topics (episodes already
            present are kept as they are).
        run: how the run executes (workers, engine, shard, progress, …; :class:`RunOptions`).
        policies: the code of the arms that declare an external decision-maker, keyed by arm,
            group or declared name: ``"module:factory"`` (imported in every worker by name) or the
            factory itself (:mod:`record.run.external`). Nothing else ever makes Groundhog import code.

    Raises:
        RecordError: bad arguments, or existing episodes of another seed/scenario without ``force``.
    """
    started = time.perf_counter()
    run = run or RunOptions()
    n_trials = study.trials if trials is None else trials
    if n_trials <= 0:
        raise RecordError(f"{parameter('trials')} must be positive, got {n_trials}")
    if n_trials > MAX_TRIALS:
        raise RecordError(
            f"{parameter('trials')} {n_trials:,} is beyond the limit of {MAX_TRIALS:,} trials per arm (each is a "
            f"file of 10–100 KB): record in shards ({parameter('shard')}) into separate outputs"
        )
    root_seed = study.seed if seed is None else seed
    if root_seed < 0:
        raise RecordError(f"{parameter('seed')} must be non-negative, got {root_seed}")
    selected = select_arms(study, arms)
    layout = StudyLayout.of(out, study.name)
    report = RecordReport(study=study.name, out=layout.root, arms=[a.name for a in selected])
    resources = Resources(PolicyCache(run.cache_dir))

    def seed_of(arm: Arm) -> int:
        # An arm drawing another study's streams takes that study's seed while this study runs at its
        # own; at any other root seed every arm takes that seed (both studies share it then too).
        return arm.seed if arm.seed is not None and root_seed == study.seed else root_seed

    code = resolve_policies(study, selected, policies)
    contexts = {a.name: TrialContext(study.name, a, seed_of(a), foxglove, external=code.get(a.name)) for a in selected}
    stop = StopRequest()
    with layout.writing(wait=run.wait):
        # Groundhog Day arms: record (or find) their training episodes first, then replay them.
        for arm in selected:
            if isinstance(arm.scenario, SwarmScenario) and arm.scenario.replay_mode != "none":
                paths, recorded = record_training(
                    study.name, arm, layout, seed_of(arm), resources, load_virtual_swarm, force=force
                )
                report.training += recorded
                contexts[arm.name] = TrialContext(
                    study.name, arm, seed_of(arm), foxglove, tuple(paths), load_virtual_swarm
                )

        plan = plan_trials(layout, selected, contexts, n_trials, shard=run.shard, force=force)
        report.planned, report.skipped, report.redone = plan.planned, plan.skipped, plan.redone
        report.recovered = plan.recovered

        announce = (lambda line: print(line, file=sys.stderr, flush=True)) if run.progress else None
        needing = [arm for arm in selected if arm.name in plan.todo]
        solver_workers = max(1, run.workers if run.workers is not None else (os.cpu_count() or 1))
        solve_traffic_policies(needing, resources.policies, workers=solver_workers, progress=run.progress)
        for arm in needing:
            prepare_arm(arm, resources.policies, announce=announce)

        _check_space(layout, plan.todo, contexts, announce)
        n_workers = max(1, run.workers if run.workers is not None else (os.cpu_count() or 1))
        if run.engine == "local":
            n_workers = _workers_that_fit(n_workers, min(n_workers, sum(map(len, plan.todo.values()))))
        work = Work(plan.todo, contexts, layout.root, resources.policies.root)
        bar = _progress(work.total, study.name, run.progress)

        def done(n: int) -> None:
            report.recorded += n
            if bar is not None:
                bar.update(n)

        begun = time.time_ns()
        try:
            with stop:
                if work.total:
                    make_engine(run.engine, n_workers, work.total, resources).run(work, done, stop)
        except KeyboardInterrupt:
            stop.requested = True
        finally:
            if bar is not None:
                bar.close()
            if stop.requested or sys.exc_info()[0] is not None:
                report.recorded = _committed_since(layout, plan.todo, begun)
            remember_recorded(layout, contexts, plan.todo)
    report.interrupted = stop.requested
    report.seconds = time.perf_counter() - started
    return report


def _episode_bytes(arm_dir: Path, scenario: Scenario) -> float:
    """About how large one episode of this arm is: the mean of those present, else a rule of thumb
    from the world (bytes per agent-step measured on the bundled studies, and the attachments)."""
    present = sorted(arm_dir.glob("*.mcap"))[:20] if arm_dir.is_dir() else []
    if present:
        return sum(p.stat().st_size for p in present) / len(present)
    agents = len(scenario.personalities) if isinstance(scenario, SwarmScenario) else 1
    return 12_000 + scenario.steps * agents * 40


def _size(n: float) -> str:
    """A number of bytes for a message: GB, MB or kB, whichever shows it best."""
    for unit, scale in (("GB", 2**30), ("MB", 2**20)):
        if n >= scale:
            return f"{n / scale:,.1f} {unit}"
    return f"{n / 2**10:,.0f} kB"


def _check_space(
    layout: StudyLayout,
    todo: Mapping[str, list[int]],
    contexts: Mapping[str, TrialContext],
    announce: Callable[[str], None] | None,
) -> None:
    """Refuse a run whose episodes would not fit on the output's device; say how large a big one is."""
    need = sum(
        len(trials) * _episode_bytes(layout.arm_dir(arm), contexts[arm].arm.scenario) for arm, trials in todo.items()
    )
    if need < 1 << 20:
        return
    free = shutil.disk_usage(layout.root).free
    if need > 0.95 * free:
        raise RecordError(
            f"the {sum(map(len, todo.values())):,} episodes to record need about {_size(need)}, but {_size(free)} "
            f"are free under {layout.root}: free some space, choose another {parameter('out')}, or record fewer "
            f"{parameter('trials')} (or in shards, {parameter('shard')})"
        )
    if need > 1 << 30 and announce is not None:
        announce(f"recording about {_size(need)} of episodes ({_size(free)} free)")


#: About the peak memory of one recording worker, counted in full though much of it is shared with the
#: runner it was forked from (BENCHMARKS.md: 90–100 MB RSS for a swarm worker, 212 MB for a multi-model MDP one).
WORKER_BYTES = 200 * 2**20


def available_memory() -> int | None:
    """The memory the kernel can give without swapping (``MemAvailable``), or None where unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _workers_that_fit(asked: int, busy: int) -> int:
    """``asked`` workers, or fewer when ``busy`` of them would not fit in the memory available.

    Episodes do not depend on the number of workers, so fewer only means slower; a
    :class:`~record.errors.FewerWorkersWarning` says so.
    """
    free = available_memory()
    if free is None or busy * WORKER_BYTES <= 0.9 * free:
        return asked
    fit = max(1, int(0.9 * free) // WORKER_BYTES)
    warnings.warn(
        f"{busy} workers need about {_size(busy * WORKER_BYTES)} of memory and {_size(free)} are available: "
        f"recording with {fit} (the episodes are the same; ask for fewer {parameter('workers')} to silence this)",
        FewerWorkersWarning,
        stacklevel=2,
    )
    return fit


#: The most trials per arm one ``record`` run accepts.
MAX_TRIALS = 10_000_000


def _committed_since(layout: StudyLayout, todo: Mapping[str, list[int]], begun_ns: int) -> int:
    """How many trials of ``todo`` have an episode under its final name written since ``begun_ns``
    (the count of an interrupted run, whatever its workers managed to report)."""
    count = 0
    for arm, trials in todo.items():
        for t in trials:
            with contextlib.suppress(FileNotFoundError):
                count += layout.episode(arm, t).stat().st_mtime_ns >= begun_ns
    return count


def _progress(total: int, name: str, enabled: bool):  # -> tqdm | None
    if not enabled or total == 0:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=name, unit="trial", dynamic_ncols=True, smoothing=0.1)
