"""Episodes → Parquet tables (the analysis cache), hive-partitioned by arm.

For every arm of a study two tables are written under ``OUT/<study>/tables/``:

* ``episodes/arm=<arm>/part-0.parquet`` — one row per episode × agent: the ``summary`` record
  (U, food delivered, failed grabs, battery died, home visits, distance) with the episode's keys;
* ``deliveries/arm=<arm>/part-0.parquet`` — swarm worlds: one row per food delivered, with the
  agent's personality and the quadrant (cluster) the food came from;
* ``steps/arm=<arm>/part-<k>.parquet`` — one row per episode × step × agent: the ``/step``
  messages (state before the step, action, reward, FSM task); one part per slice of up to 250
  episodes, so the slices of every arm convert in parallel.

Tables are derived data: they are rebuilt from the episode files whenever the set of files, a
size or a modification time differs from the manifest stored beside them — which also lists every
table file it vouches for, and is used only if this user sealed it (:mod:`record.seal`), so the
tables of a received dataset are rebuilt from its episodes — and can be deleted at any time.
Conversion streams: rows are written in row groups, so memory does not grow with the number of
trials. Incomplete (``.partial``) and invalid episodes are listed, never counted.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from record.episode import (
    NOT_IN_DATASET,
    PARTIAL_SUFFIX,
    ArmIdentity,
    StudyLayout,
    is_episode_file,
    is_link,
)
from record.replacing import folders_removed_on_error, replacing
from record.seal import is_sealed, seal_file
from record.workers import FORK, worker_context

from .conversion import ConvertedPart, convert
from .schemas import DELIVERIES_SCHEMA, EPISODES_SCHEMA

__all__ = ["ArmExport", "export_arm", "export_arms"]

#: Bumped whenever what the export accepts changes, so a cached verdict is not kept (4: the arms of
#: further Groundhog Day training sets, ``<arm>.set<r>``, are valid).
_MANIFEST_VERSION = 5  # 5: files keyed by inode and ctime too; the arm's identity; unverifiable


@dataclass
class ArmExport:
    """The result of converting one arm.

    Attributes:
        arm: arm name.
        episodes: complete, valid episodes converted (or found in the up-to-date cache).
        trials: their trial indices.
        incomplete: ``.partial`` files (unfinished trials), not counted.
        invalid: ``(file, reason)`` of episodes that failed to read.
        rebuilt: the tables were (re)written in this run.
        rows: step rows written.
    """

    arm: str
    episodes: int = 0
    trials: list[int] = field(default_factory=list)
    incomplete: list[Path] = field(default_factory=list)
    invalid: list[tuple[Path, str]] = field(default_factory=list)
    rebuilt: bool = False
    rows: int = 0
    #: Episodes whose numbers no check can recompute (summary-only imports), among ``episodes``.
    unverifiable: int = 0


def _listing(arm_dir: Path) -> tuple[list[os.DirEntry[str]], list[Path], list[tuple[Path, str]]]:
    """The arm's episode files, its unfinished ones, and what lies there but is no file of the
    dataset (a symbolic link, a FIFO, …; an arm folder that is itself a link: nothing is read)."""
    files, partials, foreign = [], [], []
    if is_link(arm_dir):
        return [], [], [(arm_dir, NOT_IN_DATASET["link"])]
    if arm_dir.is_dir():
        for entry in os.scandir(arm_dir):
            if is_episode_file(entry.name):
                if entry.is_symlink() or not entry.is_file(follow_symlinks=False):
                    foreign.append((Path(entry.path), NOT_IN_DATASET["link" if entry.is_symlink() else "other"]))
                else:
                    files.append(entry)
            elif entry.name.endswith(PARTIAL_SUFFIX):
                partials.append(Path(entry.path))
    files.sort(key=lambda e: e.name)
    return files, sorted(partials), sorted(foreign)


@dataclass(frozen=True)
class _Plan:
    """An arm whose tables must be rebuilt, and the slices of files its parts are made from."""

    arm: str
    layout: StudyLayout
    files: list[tuple[str, int, int]]  # path, size, mtime_ns
    fingerprint: list[list]
    result: ArmExport
    identity: ArmIdentity | None


_FILES_PER_PART = 250


def _plan(layout: StudyLayout, arm: str, identity: ArmIdentity | None) -> _Plan | ArmExport:
    """The cached result if the arm's tables are up to date, else what to rebuild. A file is known
    by its size, modification time, inode and status-change time (a copy put in its place by tar or
    rsync keeps the first two, never the last two); the arm's identity is part of the key."""
    entries, partials, foreign = _listing(layout.arm_dir(arm))
    result = ArmExport(arm=arm, incomplete=partials, invalid=foreign)
    stats = [e.stat() for e in entries]
    files = [(e.path, st.st_size, st.st_mtime_ns) for e, st in zip(entries, stats, strict=True)]
    fingerprint = [
        [e.name, st.st_size, st.st_mtime_ns, st.st_ino, st.st_ctime_ns] for e, st in zip(entries, stats, strict=True)
    ]
    if identity is not None:
        map_digest = hashlib.sha256(identity.map_text.encode()).hexdigest() if identity.map_text is not None else ""
        fingerprint.append(["arm identity", identity.scenario_sha256, identity.stream_index, map_digest])
    manifest_path = layout.manifest(arm)
    if manifest_path.exists() and layout.table_part("episodes", arm).exists() and is_sealed(manifest_path):
        try:
            manifest = json.loads(manifest_path.read_text())
        except (OSError, ValueError):
            manifest = None
        if (
            isinstance(manifest, dict)
            and manifest.get("version") == _MANIFEST_VERSION
            and manifest.get("files") == fingerprint
            and manifest.get("tables") == _table_fingerprint(layout, arm)
        ):
            result.episodes = len(manifest["trials"])
            result.trials = list(manifest["trials"])
            result.invalid = foreign + [(Path(p), r) for p, r in manifest.get("invalid", [])]
            result.unverifiable = int(manifest.get("unverifiable", 0))
            result.rows = manifest.get("rows", 0)
            return result
    return _Plan(arm, layout, files, fingerprint, result, identity)


def _table_fingerprint(layout: StudyLayout, arm: str) -> list[list]:
    """``[relative path, size, mtime_ns]`` of every table file of ``arm`` (what a manifest vouches for)."""
    out = []
    for table in ("episodes", "deliveries", "steps"):
        for part in sorted(layout.table_dir(table, arm).glob("*.parquet")):
            st = part.stat()
            out.append([part.relative_to(layout.tables).as_posix(), st.st_size, st.st_mtime_ns])
    return out


def _slices(plan: _Plan) -> list[tuple[list[tuple[str, int, int]], Path]]:
    n = max(1, -(-len(plan.files) // _FILES_PER_PART))
    size = -(-len(plan.files) // n) if plan.files else 0
    return [(plan.files[k * size : (k + 1) * size], plan.layout.table_part("steps", plan.arm, k)) for k in range(n)]


def _finish(plan: _Plan, parts: list[ConvertedPart]) -> ArmExport:
    result = plan.result
    columns = {name: [v for p in parts for v in p.episodes[name]] for name in EPISODES_SCHEMA.names}
    _write_table(pa.table(columns, schema=EPISODES_SCHEMA), plan.layout.table_part("episodes", plan.arm))
    delivered = {name: [v for p in parts for v in p.deliveries[name]] for name in DELIVERIES_SCHEMA.names}
    _write_table(pa.table(delivered, schema=DELIVERIES_SCHEMA), plan.layout.table_part("deliveries", plan.arm))
    result.trials = [t for p in parts for t in p.trials]
    result.episodes = len(result.trials)
    result.invalid = result.invalid + [i for p in parts for i in p.invalid]
    result.rows = sum(p.rows for p in parts)
    result.unverifiable = sum(p.unverifiable for p in parts)
    manifest_path = plan.layout.manifest(plan.arm)
    manifest = {
        "version": _MANIFEST_VERSION,
        "files": plan.fingerprint,
        "trials": result.trials,
        "rows": result.rows,
        "invalid": [[str(p), r] for p, r in result.invalid if r not in NOT_IN_DATASET.values()],
        "unverifiable": result.unverifiable,
        "tables": _table_fingerprint(plan.layout, plan.arm),
    }
    with replacing(manifest_path) as tmp:
        tmp.write_text(json.dumps(manifest))
    seal_file(manifest_path)
    result.rebuilt = True
    return result


def _write_table(table: pa.Table, path: Path) -> None:
    """Write ``table`` to ``path`` atomically (a temporary file renamed into place)."""
    with replacing(path) as tmp:
        pq.write_table(table, tmp, compression="zstd")


def export_arms(
    layout: StudyLayout,
    arms: Sequence[str],
    *,
    workers: int | None = None,
    identities: Mapping[str, ArmIdentity] | None = None,
    trusted: Mapping[str, Mapping[str, list[int]]] | Callable[[str], Mapping[str, list[int]]] | None = None,
) -> list[ArmExport]:
    """Bring the tables of several arms of a study up to date, converting in parallel.

    Args:
        layout: the study's folders (episodes are read from them, tables written into them).
        arms: the arm names.
        workers: processes (default: one per core); each converts a slice of up to 250 episodes
            into one ``part-<k>.parquet`` file of the arm's steps partition.
        identities: per arm, what binds an episode to it (:class:`ArmIdentity`: an episode of
            another scenario or stream index — another arm's, relabelled — is invalid).
        trusted: per arm, the files this user's ``record`` wrote or checked in full for it, by file
            identity (:func:`record.run.plan.trusted_files`): read without their content checks — a
            mapping, or a function of the arm's name, asked only for the arms whose tables are built.
    """
    with folders_removed_on_error(layout.tables):
        layout.derived(layout.tables)  # a real folder with no links in it: nothing written there can escape
        known = trusted if callable(trusted) else (lambda arm: (trusted or {}).get(arm, {}))
        return _export_arms(layout, arms, workers, identities or {}, known)


def _export_arms(
    layout: StudyLayout,
    arms: Sequence[str],
    workers: int | None,
    identities: Mapping[str, ArmIdentity],
    trusted: Callable[[str], Mapping[str, list[int]]],
) -> list[ArmExport]:
    planned = [_plan(layout, a, identities.get(a)) for a in arms]
    plans = [p for p in planned if isinstance(p, _Plan)]
    jobs: list[tuple[int, list[tuple[str, int, int]], Path, str, ArmIdentity | None, Mapping[str, list[int]]]] = []
    for index, plan in enumerate(plans):
        steps_dir = plan.layout.table_dir("steps", plan.arm)
        if steps_dir.is_dir():
            for stale in steps_dir.glob("part-*.parquet"):
                stale.unlink()
        steps_dir.mkdir(parents=True, exist_ok=True)
        known = trusted(plan.arm)
        for files, path in _slices(plan):
            mine = {Path(f).name: known[Path(f).name] for f, _size, _mtime in files if Path(f).name in known}
            jobs.append((index, files, path, plan.arm, plan.identity, mine))
    n = min(len(jobs), workers if workers is not None else (os.cpu_count() or 1))
    if n <= 1:
        parts = [convert(files, path, arm, identity, mine) for _, files, path, arm, identity, mine in jobs]
    else:
        if FORK:  # forked workers then share the parser's machine code (LLVM is loaded once, here)
            from record.episode.compiled.step_columns import load_parser

            load_parser()
        with ProcessPoolExecutor(max_workers=n, mp_context=worker_context()) as pool:
            parts = list(pool.map(convert, *zip(*[j[1:] for j in jobs], strict=True)))
    by_plan: dict[int, list[ConvertedPart]] = {}
    for (index, *_job), part in zip(jobs, parts, strict=True):
        by_plan.setdefault(index, []).append(part)
    finished = {id(plan): _finish(plan, by_plan.get(i, [])) for i, plan in enumerate(plans)}
    return [finished[id(p)] if isinstance(p, _Plan) else p for p in planned]


def export_arm(layout: StudyLayout, arm: str, *, workers: int | None = 1) -> ArmExport:
    """Convert the episodes of ``arm`` into the arm's Parquet tables (if out of date)."""
    return export_arms(layout, [arm], workers=workers)[0]
