"""A recorder for any agent loop: a Gymnasium wrapper that writes each trial as a Groundhog episode.

Wrap a Groundhog environment and drive it with whatever loop you have — a trained policy, a
planner, a hand-written controller, a vector env: every trial that ``reset`` begins and that runs
its study's whole horizon becomes ``OUT/<study>/episodes/<arm>/trial-NNNNNN.mcap``, with the same
schema, metadata, attachments and summary as ``groundhog record`` writes, committed atomically (a
``.partial`` file renamed once the summary is written). The environment keeps a trial's messages
until it is whole; the recorder then writes them in one pass — nothing of a trial is on disk before,
so a trial abandoned by a new ``reset`` or by ``close`` (not a trial of the study) leaves nothing.
Episode boundaries come from ``reset``, so Gymnasium's next-step autoreset inside a vector env
(which calls ``reset`` on the sub-env instead of stepping it) records no phantom step.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, Protocol, SupportsFloat, runtime_checkable

import gymnasium
import msgspec

from record.config import Study
from record.episode.layout import StudyLayout, episode_file_name
from record.episode.schema import EpisodeInfo, EpisodeSummary
from record.episode.writer import EpisodeWriter
from record.errors import RecordError
from record.writer_process import episode_parts, writer_channel

from .errors import EnvError
from .foreign import ForeignTrace

__all__ = ["RecordEpisodes", "RecordableEnv", "Recorder", "Recording"]


@runtime_checkable
class RecordableEnv(Protocol):
    """What a Groundhog environment tells its recorder (every bundled world implements it)."""

    study: Study

    def episode_header(self) -> tuple[str, str, EpisodeInfo, dict[str, tuple[str, bytes]]]:
        """Study, arm, ``episode`` record and attachments of the trial ``reset`` began."""

    def trial_messages(self) -> Sequence[tuple[str, msgspec.Struct, int]]:
        """Every message of the trial so far — ``(topic, message, step)`` in file order."""

    def trial_complete(self) -> bool:
        """Whether the trial has run its whole horizon (asked only after a step that ended the
        episode: the horizon must end it, as a truncation)."""

    def episode_summary(self) -> EpisodeSummary:
        """The summary of the finished trial."""


class Recorder:
    """What every recorder wrapper has (mixed in before the wrapper class): :meth:`flush`, and a
    :meth:`close` that commits the last trials before closing the environment."""

    _recording: Recording

    def flush(self) -> list[Path]:
        """Wait until every finished trial is committed; the episodes committed so far."""
        return self._recording.flush()

    def close(self) -> None:
        try:
            self._recording.close()
        finally:
            super().close()  # type: ignore[misc]  # the wrapper class this is mixed into


class RecordEpisodes(Recorder, gymnasium.Wrapper):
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

    A finished trial's messages are encoded here, in the loop; the file around them is made and
    committed by the process's episode writer (:mod:`record.writer_process`: a helper process of
    its own, shared by every recorder in this one) while the loop goes on stepping — building,
    creating and ``fsync``-ing a file costs about as much as a whole 100-step trial. :meth:`flush`
    and :meth:`close` wait for it. Killing the loop's process loses only the finished trials still
    waiting in its memory for the pipe — none unless the helper had fallen a megabyte behind (the
    helper commits everything it was sent, then ends); a trial is never left half written under
    its name, and a ``.partial`` file a kill of the helper leaves is whole — ``groundhog record``
    of the study commits it on resume.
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
        self._recording = Recording(out, overwrite)
        self.recorded = self._recording.recorded
        self._base: RecordableEnv = base  # checked once: a Protocol check costs more than a step
        self._trials = trials

    @property
    def out(self) -> Path:
        return self._recording.out

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        self._recording.discard()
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
        self._recording.begin(self._base)
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict]:
        result = self.env.step(action)
        recording = self._recording
        if recording.writer is None:
            return result
        if self._foreign is not None:
            self._foreign.record(action, *result[:4])
        if result[2] or result[3]:  # a trial can only be whole at the end of an episode
            recording.stepped(self._base, True)
        return result


class Recording:
    """The episode a recorder is writing and the ones it has committed — what the Gymnasium and the
    PettingZoo recorders share (:mod:`envs.swarm.recorder`).

    Args:
        out: the dataset folder.
        overwrite: replace an episode that is already there.
    """

    def __init__(self, out: str | Path, overwrite: bool) -> None:
        self.out = Path(out)
        self.overwrite = overwrite
        self.recorded: list[Path] = []
        self.writer: EpisodeWriter | None = None
        self._channel = writer_channel(self.recorded)  # the process's episode writer (or inline)
        self._folders: dict[tuple[str, str], tuple[Path, set[str]]] = {}  # per (study, arm): its folder,
        # the episodes there or on their way
        self._names: set[str] = set()  # those of the folder of the episode under way

    def begin(self, base: RecordableEnv) -> None:
        """Begin the episode of the trial ``base``'s ``reset`` began (refusing one recorded already)."""
        self.discard()
        study, arm, header, attachments = base.episode_header()
        folder, names = self._folder(study, arm)
        name = episode_file_name(header.trial)
        if not self.overwrite and name in names:
            raise EnvError(_recorded_already(folder / name, header.trial, arm))
        self.writer = EpisodeWriter(folder / name, header, attachments=attachments)
        self._names = names

    def _folder(self, study: str, arm: str) -> tuple[Path, set[str]]:
        """An arm's folder and the episode names in it, listed once (a ``stat`` per trial costs more
        than a step); what another process adds later is caught when the file is committed."""
        known = self._folders.get((study, arm))
        if known is None:
            folder = StudyLayout.of(self.out, study).arm_dir(arm)
            try:
                names = {n for n in os.listdir(folder) if n.endswith(".mcap")}
            except FileNotFoundError:
                names = set()
            known = self._folders[(study, arm)] = (folder, names)
        return known

    def stepped(self, base: RecordableEnv, ended: bool) -> None:
        """After a step of ``base``: send a whole trial to be written and committed; drop one that
        ``ended`` short. A trial is whole only at a step that ends its episode (its horizon
        truncates it), so nothing is asked of ``base`` before then."""
        writer = self.writer
        if writer is None or not ended:
            return
        if base.trial_complete():
            self.writer = None
            self._names.add(writer.path.name)
            parts = episode_parts(writer, base.trial_messages(), base.episode_summary(), overwrite=self.overwrite)
            _as_env_error(self._channel.submit, parts)
        else:
            self.discard()  # ended before its horizon: not a trial of the study

    def flush(self) -> list[Path]:
        _as_env_error(self._channel.wait)
        return self.recorded

    def close(self) -> None:
        self.discard()
        _as_env_error(self._channel.wait)

    def discard(self) -> None:
        """Abandon the episode under way (nothing of it is on disk yet)."""
        self.writer = None


def _as_env_error(call: Callable[..., None], *args: object) -> None:
    """What the episode writer reports (an episode another process recorded meanwhile, a full disk,
    the writer process gone) as the environments' own error."""
    try:
        call(*args)
    except RecordError as exc:
        raise EnvError(str(exc)) from None


def _recorded_already(path: Path, trial: int, arm: str) -> str:
    return f"{path} is already recorded (trial {trial} of arm {arm}); pass overwrite=True"
