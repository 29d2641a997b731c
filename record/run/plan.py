"""Planning a ``record`` run: what exists under the output, and which trials remain to be recorded.

A trial is a pure function of (arm, trial index), so a run is idempotent: a valid episode of the
same study, seed and scenario is kept; a broken, salvaged, short or unfinished one is recorded
again; a valid episode of another seed or scenario is *foreign* and refused unless ``force``.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from policies.errors import parameter

from ..config.arms import Arm
from ..episode.layout import PARTIAL_SUFFIX, StudyLayout, episode_id, final_path, trial_of_file
from ..episode.validation import checked_episode
from ..episode.writer import commit_episodes
from ..errors import EpisodeError, RecordError
from ..replacing import replacing
from ..seal import is_sealed, seal_file
from .seeding import trial_spawn_key
from .trial import TrialContext

__all__ = ["Plan", "existing_status", "file_identity", "plan_trials", "remember_recorded", "trusted_files"]

Status = Literal["valid", "broken", "foreign"]


def existing_status(path: Path, ctx: TrialContext, trial: int) -> Status:
    """``valid``, ``broken`` or ``foreign`` (a valid episode of another scenario or seed).

    ``valid`` is what ``datasets validate`` accepts (the same checks: a file whose content
    contradicts itself is recorded again, not kept) of this context's seed, spawn key and scenario.
    """
    try:
        ep, _parse = checked_episode(path, compiled=True)
    except EpisodeError:
        return "broken"
    info = ep.info
    if ep.summary is None or ep.summary.salvaged or ep.summary.steps_run != ctx.arm.scenario.steps:
        return "broken"  # a salvaged or short episode is recorded again in full
    if (
        info.episode_id != episode_id(ctx.study, ctx.arm.name, trial)
        or info.seed_entropy != ctx.root_seed
        or info.spawn_key != list(trial_spawn_key(ctx.arm.stream_index + ctx.stream, trial))
        or info.scenario_sha256 != ctx.arm.scenario_sha256
    ):
        return "foreign"
    return "valid"


class _Verified:
    """The episodes of one arm already found valid for one context, keyed by file identity.

    A resume of a study of 100,000 trials would otherwise read every finished episode again before
    recording anything (about 0.45 ms each). An entry holds the file's size, modification time,
    inode and status-change time (which no one can set: a replacement with the same size and
    modification time, as ``tar`` and ``rsync`` leave it, has a new inode and ctime) and the context
    it was valid for; any change to the file or to the context makes it miss, and the file is read
    and checked in full. The cache file is sealed with this user's key (:mod:`record.seal`), so one
    that came with a dataset is ignored. An entry is made only for a file this user's ``record``
    wrote itself or read and found valid in full (``datasets validate``'s checks and this
    context's seed, streams and scenario): ``record`` skips such files, and ``analyze`` reads them
    without checking their content again (:func:`trusted_files`); ``validate`` checks every file.
    """

    _VERSION = 2

    def __init__(self, path: Path, ctx: TrialContext) -> None:
        self.path = path
        key = (
            ctx.study,
            ctx.arm.name,
            ctx.root_seed,
            ctx.arm.scenario_sha256,
            ctx.arm.stream_index + ctx.stream,
            ctx.arm.scenario.steps,
            sorted(map(str, ctx.replay)),
        )
        self.key = hashlib.sha256(json.dumps(key).encode()).hexdigest()
        self.entries: dict[str, list[int]] = {}
        self.changed = False
        try:
            raw = path.read_bytes() if path.is_file() and path.stat().st_size < 64 << 20 else b""
            data = json.loads(raw) if raw and is_sealed(path, raw) else {}
            if data.get("version") == self._VERSION and data.get("key") == self.key:
                self.entries = {str(k): [int(x) for x in v] for k, v in data["files"].items()}
        except (OSError, ValueError, TypeError, KeyError, AttributeError, RecursionError):
            pass  # no cache, or not one we wrote: check every file

    @staticmethod
    def _identity(st: os.stat_result) -> list[int]:
        return [st.st_size, st.st_mtime_ns, st.st_ino, st.st_ctime_ns]

    def valid(self, file: Path, ctx: TrialContext, trial: int) -> Status:
        try:
            identity = self._identity(file.stat())
        except OSError:
            return "broken"
        if self.entries.get(file.name) == identity:
            return "valid"
        status = existing_status(file, ctx, trial)
        if status == "valid":
            self.entries[file.name] = identity
            self.changed = True
        return status

    def add(self, file: Path) -> None:
        """Remember ``file`` as valid (an episode this context has just recorded and committed)."""
        try:
            self.entries[file.name] = self._identity(file.stat())
            self.changed = True
        except OSError:
            pass  # not committed after all: a later resume reads it

    def save(self) -> None:
        if not self.changed:
            return
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with replacing(self.path) as tmp:
                tmp.write_text(json.dumps({"version": self._VERSION, "key": self.key, "files": self.entries}))
            seal_file(self.path)
        except OSError:
            pass  # a read-only or full disk: the next resume checks the files again


@dataclass
class Plan:
    """The trials to record per arm, and what was found.

    Attributes:
        todo: arm name → trial indices to record, ascending.
        planned: trials selected (arms × trials, after sharding).
        skipped: valid episodes already present.
        redone: broken or unfinished files that will be recorded again.
        recovered: complete ``.partial`` files (finished, not yet committed when a run was killed)
            committed now, counted among ``skipped`` when they are in the plan.
    """

    todo: dict[str, list[int]] = field(default_factory=dict)
    planned: int = 0
    skipped: int = 0
    redone: int = 0
    recovered: int = 0

    @property
    def total(self) -> int:
        return sum(len(v) for v in self.todo.values())


def plan_trials(
    layout: StudyLayout,
    arms: Sequence[Arm],
    contexts: Mapping[str, TrialContext],
    n_trials: int,
    *,
    shard: tuple[int, int] | None = None,
    force: bool = False,
) -> Plan:
    """List what exists for ``arms`` and what remains (committing complete ``.partial`` files of this
    plan, removing unfinished ones). Call it only while holding :meth:`StudyLayout.writing`.

    Raises:
        RecordError: episodes of another seed or scenario exist and ``force`` is off.
    """
    plan = Plan()
    foreign: list[Path] = []
    for arm in arms:
        ctx = contexts[arm.name]
        arm_dir = layout.derived(layout.arm_dir(arm.name))  # a real folder, no links in it
        layout.derived(layout.verified(arm.name).parent)
        verified = _Verified(layout.verified(arm.name), ctx)
        if arm_dir.is_dir():
            for stale in sorted(arm_dir.glob(f"*{PARTIAL_SUFFIX}")):
                # A run killed between finishing a trial and committing it leaves a complete .partial:
                # when it is exactly the episode this run would record, commit it instead of redoing it.
                t = trial_of_file(stale.name.removesuffix(PARTIAL_SUFFIX))
                if t is not None and not final_path(stale).exists() and existing_status(stale, ctx, t) == "valid":
                    commit_episodes([stale])
                    plan.recovered += 1
                else:
                    stale.unlink()
        for t in range(n_trials):
            if shard is not None and t % shard[1] != shard[0]:
                continue
            plan.planned += 1
            path = layout.episode(arm.name, t)
            if path.exists():
                status = verified.valid(path, ctx, t)
                if status == "valid":
                    plan.skipped += 1
                    continue
                if status == "foreign" and not force:
                    foreign.append(path)
                    continue
                plan.redone += 1
            plan.todo.setdefault(arm.name, []).append(t)
        verified.save()
    if foreign:
        raise RecordError(
            f"{len(foreign)} existing episode(s) were recorded with another seed or scenario "
            f"(first: {foreign[0]}); use another {parameter('out')}, or {parameter('force')} to overwrite them"
        )
    return plan


def file_identity(st: os.stat_result) -> list[int]:
    """What the resume cache knows a file by: size, modification time, inode, status-change time."""
    return _Verified._identity(st)


def trusted_files(layout: StudyLayout, ctx: TrialContext) -> dict[str, list[int]]:
    """The episode files of ``ctx``'s arm that this user's ``record`` wrote or found valid in full for
    ``ctx`` (file name → :func:`file_identity`), from the sealed resume cache; empty when there is
    none, it is not sealed by this user, or it was made for another context."""
    return dict(_Verified(layout.verified(ctx.arm.name), ctx).entries)


def remember_recorded(layout: StudyLayout, contexts: Mapping[str, TrialContext], todo: Mapping[str, list[int]]) -> None:
    """Note the episodes a run has just recorded (those of ``todo`` now under their final names) as
    valid in the resume cache, so that the next run over the same output need not read them."""
    for arm, trials in todo.items():
        verified = _Verified(layout.verified(arm), contexts[arm])
        for t in trials:
            path = layout.episode(arm, t)
            if path.exists():
                verified.add(path)
        verified.save()
