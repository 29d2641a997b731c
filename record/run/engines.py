"""Execution engines: where the trials of a plan run (this process, a local pool, Ray).

Every engine runs the same batch function (:func:`run_batch`): simulate a batch of trials of one
arm as ``.partial`` files, make each durable (``fsync``) and only then rename it to its final name
and fsync the folder — so a file under its final name is always complete. Engines differ only in where
batches run. After Ctrl-C (:class:`StopRequest`) no new batch starts; running ones commit.
"""

from __future__ import annotations

import contextlib
import dataclasses
import gc
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Mapping
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from policies.errors import parameter

from ..collector import paused_gc
from ..episode.layout import StudyLayout
from ..episode.writer import commit_episodes
from ..errors import RecordError
from ..workers import FORK, worker_context
from .resources import Resources
from .trial import TrialContext, run_trial

__all__ = ["ENGINES", "Engine", "StopRequest", "Work", "make_engine", "run_batch"]

ENGINES = ("local", "ray")


class StopRequest:
    """Ctrl-C asks the run to stop after the trials in progress; a second Ctrl-C stops at once."""

    def __init__(self) -> None:
        self.requested = False
        self._previous: Any = None
        self._installed = False

    def __enter__(self) -> StopRequest:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handle)
            self._installed = True
        return self

    def __exit__(self, *exc: object) -> None:
        if self._installed:
            signal.signal(signal.SIGINT, self._previous)

    def is_set(self) -> bool:
        """Whether a stop was requested (the interface run_batch shares with an Event)."""
        return self.requested

    def _handle(self, signum: int, frame: object) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True


@dataclass(frozen=True)
class Work:
    """What an engine runs: the trials to record per arm, their contexts, where they go.

    Attributes:
        todo: arm name → trial indices.
        contexts: arm name → its trial context.
        study_root: ``OUT/<study>`` (episodes go to its ``episodes/<arm>/``).
        cache_dir: the solved-policy cache every worker loads from.
    """

    todo: Mapping[str, list[int]]
    contexts: Mapping[str, TrialContext]
    study_root: Path
    cache_dir: Path

    @property
    def total(self) -> int:
        return sum(len(v) for v in self.todo.values())

    def batches(self, workers: int, *, largest: int = 50) -> list[tuple[str, list[int]]]:
        """The trials cut into batches, about eight per worker, at most ``largest`` trials each."""
        size = max(1, min(largest, math.ceil(self.total / (workers * 8))))
        return [(arm, trials[k : k + size]) for arm, trials in self.todo.items() for k in range(0, len(trials), size)]


#: A finished trial is committed (made durable under its final name) within about this many seconds.
COMMIT_SECONDS = 1.0


class _Stopping(Protocol):
    def is_set(self) -> bool: ...  # a StopRequest, or a multiprocessing Event shared with workers


def run_batch(
    ctx: TrialContext,
    trials: list[int],
    study_root: Path,
    resources: Resources,
    stop: _Stopping | None = None,
) -> int:
    """Record ``trials`` of ``ctx.arm``; return how many were committed.

    Finished trials are committed together — one ``fsync`` each, then the renames — as soon as
    :data:`COMMIT_SECONDS` have passed since the last commit, and at the end, so a kill loses at
    most about a second of finished work. With ``stop`` (a :class:`StopRequest` or an event), the
    batch ends early, committing what it finished, once a stop is requested.
    """
    layout = StudyLayout(study_root)
    partials: list[Path] = []
    committed = 0
    last = time.monotonic()
    try:
        with paused_gc():
            for t in trials:
                partials.append(run_trial(ctx, t, layout.episode(ctx.arm.name, t), resources, defer_commit=True))
                if time.monotonic() - last >= COMMIT_SECONDS:
                    committed += len(commit_episodes(partials))
                    partials, last = [], time.monotonic()
                if stop is not None and stop.is_set():
                    break
    finally:
        committed += len(commit_episodes(partials))
    return committed


class Engine(Protocol):
    """Runs :class:`Work`, calling ``done(n)`` as batches of n trials are committed."""

    def run(self, work: Work, done: Callable[[int], None], stop: StopRequest) -> None: ...


class InlineEngine:
    """Every batch in this process, one after another (sharing this process's resources)."""

    def __init__(self, resources: Resources) -> None:
        self.resources = resources

    def run(self, work: Work, done: Callable[[int], None], stop: StopRequest) -> None:
        for arm, trials in work.batches(1, largest=25):
            done(run_batch(work.contexts[arm], trials, work.study_root, self.resources, stop))
            if stop.requested:
                return


# -- the local process pool -----------------------------------------------------------------------

_WORKER: dict[str, Any] = {}


def _die_with_parent() -> None:
    """Ask Linux to kill this worker when its parent dies (a SIGKILLed ``record`` leaves no workers)."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # pragma: no cover - another libc
        return
    if os.getppid() == 1:  # the parent died before the request took effect
        os._exit(1)


def _init_worker(contexts: Mapping[str, TrialContext], study_root: str, resources: Resources | str, stop: Any) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides how to stop
    _die_with_parent()
    _WORKER["contexts"] = contexts
    _WORKER["root"] = Path(study_root)
    # a forked worker shares the parent's resources; a spawned one gets the cache folder
    _WORKER["resources"] = resources if isinstance(resources, Resources) else Resources.at(resources)
    _WORKER["stop"] = stop


def _pool_batch(arm: str, trials: list[int]) -> int:
    return run_batch(_WORKER["contexts"][arm], trials, _WORKER["root"], _WORKER["resources"], _WORKER["stop"])


class PoolEngine:
    """Batches in ``workers`` local processes (forked on Linux).

    On Linux a forked child first records the first trial of every arm (compiling, into numba's
    cache, whatever machine code is not there yet), then the runner records the second itself,
    which loads the arm's compiled trial loop from the cache and builds its decision-makers, and
    only then forks the workers: they inherit the loaded machine code and the built objects instead
    of each loading LLVM and building them again (a forked swarm worker peaks near 100 MB RSS, a
    process that loads the compiled loops itself near 180 MB, one that compiled them 650 MB; see
    BENCHMARKS.md). Elsewhere workers are spawned and load their own.

    After the first Ctrl-C no batch starts; the running ones stop after their current trial and
    commit what they finished. A second Ctrl-C ends the workers at once. A worker that dies
    (killed, out of memory) ends the run with a message naming the trials it had; every episode
    committed before stays, and a new run resumes.
    """

    def __init__(self, workers: int, resources: Resources | None = None) -> None:
        self.workers = workers
        self.resources = resources

    def run(self, work: Work, done: Callable[[int], None], stop: StopRequest) -> None:
        fork = FORK
        shared: Resources | str = str(work.cache_dir)
        if fork:
            resources = self.resources if self.resources is not None else Resources.at(work.cache_dir)
            work = warm_up(work, resources, done, stop)
            if stop.requested or not work.total:
                return
            shared = resources
            gc.collect()
            gc.freeze()  # what the workers inherit stays shared: their collector never writes to it
        try:
            self._run(work, done, stop, worker_context(), shared)
        finally:
            if fork:
                gc.unfreeze()

    def _run(
        self, work: Work, done: Callable[[int], None], stop: StopRequest, context: Any, shared: Resources | str
    ) -> None:
        from concurrent.futures.process import BrokenProcessPool

        halt = context.Event()
        queue = list(reversed(work.batches(self.workers)))
        pending: dict[Future[int], tuple[str, list[int]]] = {}
        executor = ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=context,
            initializer=_init_worker,
            initargs=(dict(work.contexts), str(work.study_root), shared, halt),
        )
        try:
            while pending or (queue and not stop.requested):
                if stop.requested:
                    halt.set()
                    for fut in [f for f in pending if f.cancel()]:
                        del pending[fut]  # queued, not started: nothing to commit
                while queue and not stop.requested and len(pending) < self.workers * 2:
                    arm, trials = queue.pop()
                    pending[executor.submit(_pool_batch, arm, trials)] = (arm, trials)
                finished, _running = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
                for fut in finished:
                    arm, trials = pending.pop(fut)
                    try:
                        done(fut.result())
                    except BrokenProcessPool:
                        lost = sorted({f"{a} trials {t[0]}–{t[-1]}" for a, t in [(arm, trials), *pending.values()]})
                        raise RecordError(
                            "a worker process died (killed, or out of memory) while recording "
                            + "; ".join(lost)
                            + ": every episode committed before is kept; "
                            "run the same command again to resume"
                        ) from None
        except KeyboardInterrupt:  # the second Ctrl-C: stop the workers now
            halt.set()
            for process in list(getattr(executor, "_processes", {}).values()):
                process.kill()
            executor.shutdown(wait=False, cancel_futures=True)
            raise
        finally:
            executor.shutdown(wait=True, cancel_futures=True)


def warm_up(work: Work, resources: Resources, done: Callable[[int], None], stop: StopRequest) -> Work:
    """Record the first trial of every arm in a forked child, then the next one in this process;
    return the work that is left.

    The trials in this process load each arm's compiled loop and build its decision-makers here,
    once, so that workers forked afterwards share them. The child's trials come first
    (:func:`_first_trials_in_child`) so that this process never compiles: where an arm's machine
    code is not in numba's cache yet, the child compiles it, writes it to the cache and exits, and
    this process loads it from there. A process that compiled keeps the compiler's working set for
    its lifetime — measured: 658 MB after compiling the swarm loops, 192 MB after loading them —
    and the workers forked from it would share it.
    """
    work = _first_trials_in_child(work, resources, done, stop)
    todo: dict[str, list[int]] = {}
    for arm, trials in work.todo.items():
        if trials and not stop.requested:
            done(run_batch(work.contexts[arm], trials[:1], work.study_root, resources, stop))
            trials = trials[1:]
        todo[arm] = list(trials)
    return dataclasses.replace(work, todo=todo)


def _child_trials(work: Work, arms: list[str], resources: Resources, stop: StopRequest, report: int) -> int:
    """In the child: the first trial of each of ``arms``, the counts committed written to ``report``;
    the exit code (1: something went wrong, which the parent finds again on its own)."""
    try:
        _die_with_parent()
        counts = []
        for arm in arms:
            if stop.requested:
                break
            counts.append(run_batch(work.contexts[arm], work.todo[arm][:1], work.study_root, resources, stop))
        os.write(report, " ".join(map(str, counts)).encode())
    except BaseException:  # the parent records these trials itself and reports the error as its own
        return 1
    return 0


def _first_trials_in_child(work: Work, resources: Resources, done: Callable[[int], None], stop: StopRequest) -> Work:
    """The first trial of every arm recorded (and committed) by a forked child; the work left.

    Whatever goes wrong in the child — an error, a kill — leaves the work as it was: this process
    then records those trials itself, and reports the error as any trial's (an episode the child
    committed is recorded again, the same bytes)."""
    arms = [arm for arm, trials in work.todo.items() if trials]
    if not arms or stop.requested:
        return work
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: record, report the counts, exit without this process's exit handlers
        os.close(read_end)
        os._exit(_child_trials(work, arms, resources, stop, write_end))
    os.close(write_end)
    try:
        with os.fdopen(read_end, "rb") as pipe:
            report = pipe.read().decode()
        _pid, status = os.waitpid(pid, 0)
    except BaseException:  # a second Ctrl-C: the child goes too
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
        raise
    if os.waitstatus_to_exitcode(status) != 0:
        return work
    counts = dict(zip(arms, map(int, report.split()), strict=False))
    done(sum(counts.values()))
    todo = {arm: list(trials[counts.get(arm, 0) :]) for arm, trials in work.todo.items()}
    return dataclasses.replace(work, todo=todo)


# -- Ray -------------------------------------------------------------------------------------------

_RAY_RESOURCES: dict[str, Resources] = {}


def _ray_batch(ctx: TrialContext, trials: list[int], study_root: str, cache_dir: str) -> int:
    """One batch in a Ray worker: the same batch function, resources kept per worker process."""
    resources = _RAY_RESOURCES.get(cache_dir)
    if resources is None:
        resources = _RAY_RESOURCES[cache_dir] = Resources.at(cache_dir)
    return run_batch(ctx, trials, Path(study_root), resources)


class RayEngine:
    """Batches as Ray tasks (``RAY_ADDRESS`` joins a cluster; otherwise a local Ray instance).

    Workers write episodes straight to the study's folder, so a cluster needs it on a shared
    file system.
    """

    def __init__(self, workers: int) -> None:
        self.workers = workers

    def run(self, work: Work, done: Callable[[int], None], stop: StopRequest) -> None:
        try:
            import ray
        except ImportError:
            raise RecordError(f"{parameter('engine')} ray needs Ray: pip install 'groundhog[ray]'") from None
        started = not ray.is_initialized()
        if started:
            address = os.environ.get("RAY_ADDRESS")
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
            if address:
                ray.init(address=address, **kwargs)
            else:
                ray.init(num_cpus=self.workers, **kwargs)
        try:
            remote = ray.remote(_ray_batch)
            queue = list(reversed(work.batches(self.workers)))
            pending: list[Any] = []
            while pending or (queue and not stop.requested):
                while queue and not stop.requested and len(pending) < self.workers * 2:
                    arm, trials = queue.pop()
                    pending.append(remote.remote(work.contexts[arm], trials, str(work.study_root), str(work.cache_dir)))
                finished, pending = ray.wait(pending, num_returns=1, timeout=0.5)
                for ref in finished:
                    done(ray.get(ref))
        finally:
            if started:
                ray.shutdown()


def make_engine(name: str, workers: int, total: int, resources: Resources) -> Engine:
    """The engine ``name`` (``local`` or ``ray``); a small or one-worker local run stays in this
    process, with its ``resources``."""
    if name == "ray":
        return RayEngine(workers)
    if name != "local":
        raise RecordError(f"unknown engine {name!r}; engines: {', '.join(ENGINES)}")
    if workers == 1 or total <= 8:
        return InlineEngine(resources)
    return PoolEngine(workers, resources)
