"""A recorder for any agent loop: a Gymnasium wrapper that writes each trial as a Groundhog episode.

Wrap a Groundhog environment and drive it with whatever loop you have — a trained policy, a
planner, a hand-written controller, a vector env: every trial that ``reset`` begins and that runs
its study's whole horizon becomes ``OUT/<study>/episodes/<arm>/trial-NNNNNN.mcap``, with the same
schema, metadata, attachments and summary as ``groundhog record`` writes, committed atomically (a
``.partial`` file renamed once the summary is written). A trial abandoned by a new ``reset`` or by
``close`` is not a trial of the study: its ``.partial`` file is removed. Episode boundaries come from
``reset``, so Gymnasium's next-step autoreset inside a vector env (which calls ``reset`` on the sub-env
instead of stepping it) records no phantom step.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Protocol, SupportsFloat, runtime_checkable

import gymnasium

from record.config import Study
from record.episode.layout import StudyLayout
from record.episode.schema import EpisodeInfo, EpisodeSummary
from record.episode.writer import EpisodeWriter, commit_episodes

from .errors import EnvError
from .foreign import ForeignTrace

__all__ = ["RecordEpisodes", "RecordableEnv"]


@runtime_checkable
class RecordableEnv(Protocol):
    """What a Groundhog environment tells its recorder (every bundled world implements it)."""

    study: Study

    def episode_header(self) -> tuple[str, str, EpisodeInfo, dict[str, tuple[str, bytes]]]:
        """Study, arm, ``episode`` record and attachments of the trial ``reset`` began."""

    def write_last_step(self, writer: EpisodeWriter) -> None:
        """Write the messages of the step just taken."""

    def trial_complete(self) -> bool:
        """Whether the trial has run its whole horizon."""

    def episode_summary(self) -> EpisodeSummary:
        """The summary of the finished trial."""


class RecordEpisodes(gymnasium.Wrapper):
    """Record every whole trial of a Groundhog environment — or every episode of any Gymnasium
    environment — under ``out`` (see the module).

    Args:
        env: a Groundhog environment (``groundhog/Forage-v0`` …), possibly wrapped; or any Gymnasium
            environment, whose episodes are then filed under ``study`` and ``arm``
            (:mod:`envs.foreign`: the generic world, provenance ``gym-loop:<env id>``).
        out: the dataset folder (the study's folder is made inside it).
        overwrite: replace an episode that is already there (default: refuse, so a loop run twice
            never silently replaces a recorded trial).
        trials: which trials to record, drawn one per ``reset`` — for several environments recording
            one study at once (a vector env's sub-envs share one iterator, e.g. ``iter(range(100))``):
            each ``reset`` then starts the next trial of the iterator under the study's own seed
            (the seed a vector env hands each sub-env is not used), and once it is exhausted the
            environment keeps running unrecorded. Without it, the trial is whatever ``reset``'s
            ``seed`` and ``options`` choose.
        study, arm: for a foreign environment, where its episodes are filed (required then).
        max_steps: for a foreign environment, the most steps of an episode (default its time limit).

    Attributes:
        recorded: the episode files committed so far (:meth:`flush` waits for the last ones).

    A finished trial is committed — its file made durable and renamed — by a thread of the
    recorder's own while the loop goes on stepping (``fsync`` costs about as much as a whole
    100-step trial); :meth:`flush` and :meth:`close` wait for it. A process killed before leaves
    the finished trial as ``.partial``, whole: ``groundhog record`` of the study commits it on
    resume, ``datasets validate --salvage`` reads it.
    """

    def __init__(
        self,
        env: gymnasium.Env,
        out: str | Path,
        *,
        overwrite: bool = False,
        trials: Iterator[int] | None = None,
        study: str | None = None,
        arm: str | None = None,
        max_steps: int | None = None,
    ) -> None:
        super().__init__(env)
        base: Any = env.unwrapped
        self._foreign: ForeignTrace | None = None
        if not isinstance(base, RecordableEnv):
            if study is None or arm is None:
                raise EnvError(
                    f"{type(env.unwrapped).__name__} is not a Groundhog environment: name the study and arm its "
                    "episodes belong to (study=, arm=)"
                )
            base = self._foreign = ForeignTrace(env, study, arm, max_steps)
        elif study is not None or arm is not None:
            raise EnvError("a Groundhog environment's episodes belong to its own study arm: leave study= and arm= out")
        self.out = Path(out)
        self.overwrite = overwrite
        self.recorded: list[Path] = []
        self._writer: EpisodeWriter | None = None
        self._base: RecordableEnv = base  # checked once: a Protocol check costs more than a step
        self._trials = trials
        self._committer = _Committer(self.recorded)
        self._submitted: set[Path] = set()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        self._discard()
        foreign = self._foreign
        trial = foreign.trial + 1 if foreign is not None else 0
        if self._trials is not None:
            drawn = next(self._trials, None)
            if drawn is None:  # every trial asked for is taken: run on, unrecorded
                return self.env.reset(seed=seed, options=options)
            trial = drawn
            if foreign is None:
                seed, options = self._base.study.seed, {**(options or {}), "trial": trial}
        obs, info = self.env.reset(seed=seed, options=options)
        if foreign is not None:
            foreign.begin(trial, seed, obs)
        study, arm, header, attachments = self._base.episode_header()
        path = StudyLayout.of(self.out, study).episode(arm, header.trial)
        if (path.exists() or path in self._submitted) and not self.overwrite:
            raise EnvError(f"{path} is already recorded (trial {header.trial} of arm {arm}); pass overwrite=True")
        writer = EpisodeWriter(path, header, attachments=attachments)
        writer.open()
        self._writer = writer
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        writer = self._writer
        if writer is None:
            return obs, reward, terminated, truncated, info
        base = self._base
        if self._foreign is not None:
            self._foreign.record(action, obs, reward, terminated, truncated)
        base.write_last_step(writer)
        if base.trial_complete():
            self._writer = None
            self._submitted.add(writer.path)
            self._committer.submit(writer.finish(base.episode_summary(), defer_commit=True))
        elif terminated or truncated:
            self._discard()  # ended before its horizon: not a trial of the study
        return obs, reward, terminated, truncated, info

    def flush(self) -> list[Path]:
        """Wait until every finished trial is committed; the episodes committed so far."""
        self._committer.wait()
        return self.recorded

    def close(self) -> None:
        self._discard()
        try:
            self._committer.close()
        finally:
            super().close()

    def _discard(self) -> None:
        writer, self._writer = self._writer, None
        if writer is not None:
            writer.abort()
            writer.partial.unlink(missing_ok=True)


class _Committer:
    """Commits finished episodes (:func:`record.episode.commit_episodes`) on a thread, in order."""

    def __init__(self, recorded: list[Path]) -> None:
        self._recorded = recorded
        self._queue: queue.Queue[Path | None] = queue.Queue()
        self._error: BaseException | None = None
        self._thread: threading.Thread | None = None

    def submit(self, partial: Path) -> None:
        self._raise()
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="groundhog-commit", daemon=True)
            self._thread.start()
        self._queue.put(partial)

    def _run(self) -> None:
        while (partial := self._queue.get()) is not None:
            try:
                if self._error is None:
                    self._recorded.extend(commit_episodes([partial]))
            except BaseException as exc:  # reported on the recorder's thread
                self._error = exc
            finally:
                self._queue.task_done()
        self._queue.task_done()

    def wait(self) -> None:
        if self._thread is not None:
            self._queue.join()
        self._raise()

    def close(self) -> None:
        if self._thread is not None:
            self._queue.put(None)
            self._thread.join()
            self._thread = None
        self._raise()

    def _raise(self) -> None:
        if self._error is not None:
            error, self._error = self._error, None
            raise error
