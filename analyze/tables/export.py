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
table file it vouches for, and is used only if this user sealed it (:mod:`analyze.datasets.seal`), so the
tables of a received dataset are rebuilt from its episodes — and can be deleted at any time.
Conversion streams: rows are written in row groups, so memory does not grow with the number of
trials. Incomplete (``.partial``) and invalid episodes are listed, never counted.
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from record.collector import paused_gc
from record.episode import (
    PARTIAL_SUFFIX,
    AgentStep,
    DeliveryEvent,
    Step,
    StepArrays,
    StudyLayout,
    check_content,
    field_ranges,
    is_episode_file,
    read_episode,
)
from record.errors import EpisodeError
from record.replacing import folders_removed_on_error, replacing

from ..datasets.seal import is_sealed, seal_file

__all__ = [
    "DELIVERIES_SCHEMA",
    "EPISODES_SCHEMA",
    "STEPS_SCHEMA",
    "ArmExport",
    "export_arm",
    "export_arms",
    "food_cluster",
]

EPISODES_SCHEMA = pa.schema(
    [
        ("episode_id", pa.string()),
        ("study", pa.string()),
        ("group", pa.string()),
        ("column", pa.string()),
        ("trial", pa.int32()),
        ("agent", pa.int32()),
        ("n_agents", pa.int32()),
        ("steps", pa.int32()),
        ("U", pa.float64()),
        ("food_delivered", pa.int32()),
        ("failed_grabs", pa.int32()),
        ("battery_died", pa.bool_()),
        ("home_visits", pa.int32()),
        ("distance", pa.int32()),
        ("seed_entropy", pa.int64()),
        ("file", pa.string()),
        ("file_size", pa.int64()),
        ("personality", pa.int32()),
    ]
)

DELIVERIES_SCHEMA = pa.schema(
    [
        ("episode_id", pa.string()),
        ("trial", pa.int32()),
        ("step", pa.int32()),
        ("agent", pa.int32()),
        ("personality", pa.int32()),
        ("food_x", pa.int32()),
        ("food_y", pa.int32()),
        ("food_heading", pa.int32()),
        ("cluster", pa.string()),
    ]
)


def food_cluster(x: int | None, y: int | None, width: int, height: int) -> str | None:
    """The quadrant a food came from: ``NW``, ``NE``, ``SW`` or ``SE`` (x < width/2 is west)."""
    if x is None or y is None:
        return None
    return ("N" if 2 * y >= height else "S") + ("W" if 2 * x < width else "E")


STEPS_SCHEMA = pa.schema(
    [
        ("episode_id", pa.string()),
        ("trial", pa.int32()),
        ("step", pa.int32()),
        ("agent", pa.int32()),
        ("x", pa.int16()),
        ("y", pa.int16()),
        ("has_food", pa.bool_()),
        ("battery", pa.int16()),
        ("heading", pa.int8()),
        ("task", pa.string()),
        ("action", pa.int8()),
        ("reward", pa.int32()),
        ("virtual", pa.bool_()),
    ]
)

_ROW_GROUP = 256 * 1024
#: Bumped whenever what the export accepts changes, so a cached verdict is not kept (4: the arms of
#: further Groundhog Day training sets, ``<arm>.set<r>``, are valid).
_MANIFEST_VERSION = 4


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


def _listing(arm_dir: Path) -> tuple[list[os.DirEntry[str]], list[Path]]:
    files, partials = [], []
    if arm_dir.is_dir():
        for entry in os.scandir(arm_dir):
            if is_episode_file(entry.name):
                files.append(entry)
            elif entry.name.endswith(PARTIAL_SUFFIX):
                partials.append(Path(entry.path))
    files.sort(key=lambda e: e.name)
    return files, sorted(partials)


@dataclass(frozen=True)
class _Plan:
    """An arm whose tables must be rebuilt, and the slices of files its parts are made from."""

    arm: str
    layout: StudyLayout
    files: list[tuple[str, int, int]]  # path, size, mtime_ns
    fingerprint: list[list]
    result: ArmExport


@dataclass
class _Part:
    episodes: dict[str, list]
    deliveries: dict[str, list]
    trials: list[int]
    invalid: list[tuple[Path, str]]
    rows: int


_FILES_PER_PART = 250


def _plan(layout: StudyLayout, arm: str) -> _Plan | ArmExport:
    """The cached result if the arm's tables are up to date, else what to rebuild."""
    entries, partials = _listing(layout.arm_dir(arm))
    result = ArmExport(arm=arm, incomplete=partials)
    stats = [e.stat() for e in entries]
    files = [(e.path, st.st_size, st.st_mtime_ns) for e, st in zip(entries, stats, strict=True)]
    fingerprint = [[e.name, st.st_size, st.st_mtime_ns] for e, st in zip(entries, stats, strict=True)]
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
            result.invalid = [(Path(p), r) for p, r in manifest.get("invalid", [])]
            result.rows = manifest.get("rows", 0)
            return result
    return _Plan(arm, layout, files, fingerprint, result)


def _table_fingerprint(layout: StudyLayout, arm: str) -> list[list]:
    """``[relative path, size, mtime_ns]`` of every table file of ``arm`` (what a manifest vouches for)."""
    out = []
    for table in ("episodes", "deliveries", "steps"):
        for part in sorted(layout.table_dir(table, arm).glob("*.parquet")):
            st = part.stat()
            out.append([part.relative_to(layout.tables).as_posix(), st.st_size, st.st_mtime_ns])
    return out


def _convert(files: list[tuple[str, int, int]], steps_path: Path) -> _Part:
    """Read ``files`` and write their step rows to ``steps_path``; return their episode rows."""
    ep_cols: dict[str, list] = {name: [] for name in EPISODES_SCHEMA.names}
    dl_cols: dict[str, list] = {name: [] for name in DELIVERIES_SCHEMA.names}
    part = _Part(episodes=ep_cols, deliveries=dl_cols, trials=[], invalid=[], rows=0)
    buffer = _StepBuffer()
    with paused_gc(), replacing(steps_path) as tmp:
        writer = pq.ParquetWriter(tmp, STEPS_SCHEMA, compression="zstd")
        try:
            for path_text, size, _mtime in files:
                path = Path(path_text)
                try:
                    ep = read_episode(path)
                    cols, personalities, tasks = _steps_of(ep)
                    first = cols[0] == cols[0, 0] if cols.shape[1] else np.zeros(0, dtype=bool)  # step 0's agents
                    personality = {int(a): (int(p) if p >= 0 else None)
                                   for a, p in zip(cols[1][first], personalities[first], strict=True)}  # fmt: skip
                    swarm = bool(first.any()) and personalities[0] >= 0
                    timed = ep.timed("/events")
                    _check(ep, cols, timed)  # only episodes that pass validation's content checks
                    events = [e for _t, e in timed] if swarm else []
                except EpisodeError as exc:
                    part.invalid.append((path, exc.detail))
                    continue
                info, summary = ep.info, ep.summary
                assert summary is not None
                if events:
                    width, height = _map_size(ep)
                    for e in events:
                        if type(e) is DeliveryEvent:
                            dl_cols["episode_id"].append(info.episode_id)
                            dl_cols["trial"].append(info.trial)
                            dl_cols["step"].append(e.step)
                            dl_cols["agent"].append(e.agent)
                            dl_cols["personality"].append(personality.get(e.agent))
                            dl_cols["food_x"].append(e.food_x)
                            dl_cols["food_y"].append(e.food_y)
                            dl_cols["food_heading"].append(e.food_heading)
                            dl_cols["cluster"].append(food_cluster(e.food_x, e.food_y, width, height))
                for a in summary.agents:
                    ep_cols["episode_id"].append(info.episode_id)
                    ep_cols["study"].append(info.study)
                    ep_cols["group"].append(info.group)
                    ep_cols["column"].append(info.column)
                    ep_cols["trial"].append(info.trial)
                    ep_cols["agent"].append(a.id)
                    ep_cols["n_agents"].append(info.agents)
                    ep_cols["steps"].append(summary.steps_run)
                    ep_cols["U"].append(a.U)
                    ep_cols["food_delivered"].append(a.food_delivered)
                    ep_cols["failed_grabs"].append(a.failed_grabs)
                    ep_cols["battery_died"].append(a.battery_died)
                    ep_cols["home_visits"].append(a.home_visits)
                    ep_cols["distance"].append(a.distance)
                    ep_cols["seed_entropy"].append(info.seed_entropy)
                    ep_cols["file"].append(path.name)
                    ep_cols["file_size"].append(size)
                    ep_cols["personality"].append(personality.get(a.id))
                buffer.add(info.episode_id, info.trial, cols, tasks)
                part.trials.append(info.trial)
                if len(buffer) >= _ROW_GROUP:
                    part.rows += buffer.flush(writer)
            part.rows += buffer.flush(writer)
        finally:
            writer.close()
    return part


def _check(ep, cols: np.ndarray, events: list[tuple[int, object]]) -> None:
    """``datasets validate``'s content checks (:func:`record.episode.content.check_content`) on
    the columns already parsed: the real agents come first in every step."""
    from record.episode.compiled.step_columns import COLUMNS

    n = ep.info.agents
    real = cols[:, cols[COLUMNS.index("virtual")] == 0]
    steps = real.shape[1] // n if n else 0
    if real.shape[1] != steps * n:
        raise EpisodeError(ep.path, f"/step holds {real.shape[1]} real agent rows, not a multiple of {n} agents")

    def column(name: str) -> np.ndarray:
        return real[COLUMNS.index(name)].reshape(steps, n)

    ids = [int(i) for i in real[COLUMNS.index("agent"), :n]]
    arrays = StepArrays(ids, column("x"), column("y"), column("has_food").astype(bool), column("battery"),
                        column("action"), column("reward"))  # fmt: skip
    check_content(ep, arrays, events)


def _map_size(ep) -> tuple[int, int]:
    rows = [r for r in ep.map_text().splitlines() if r.strip() and not r.startswith(";")]
    return (len(rows[0]) if rows else 0), len(rows)


def _slices(plan: _Plan) -> list[tuple[list[tuple[str, int, int]], Path]]:
    n = max(1, -(-len(plan.files) // _FILES_PER_PART))
    size = -(-len(plan.files) // n) if plan.files else 0
    return [(plan.files[k * size : (k + 1) * size], plan.layout.table_part("steps", plan.arm, k)) for k in range(n)]


def _finish(plan: _Plan, parts: list[_Part]) -> ArmExport:
    result = plan.result
    columns = {name: [v for p in parts for v in p.episodes[name]] for name in EPISODES_SCHEMA.names}
    _write_table(pa.table(columns, schema=EPISODES_SCHEMA), plan.layout.table_part("episodes", plan.arm))
    delivered = {name: [v for p in parts for v in p.deliveries[name]] for name in DELIVERIES_SCHEMA.names}
    _write_table(pa.table(delivered, schema=DELIVERIES_SCHEMA), plan.layout.table_part("deliveries", plan.arm))
    result.trials = [t for p in parts for t in p.trials]
    result.episodes = len(result.trials)
    result.invalid = [i for p in parts for i in p.invalid]
    result.rows = sum(p.rows for p in parts)
    manifest_path = plan.layout.manifest(plan.arm)
    manifest = {
        "version": _MANIFEST_VERSION,
        "files": plan.fingerprint,
        "trials": result.trials,
        "rows": result.rows,
        "invalid": [[str(p), r] for p, r in result.invalid],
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


def export_arms(layout: StudyLayout, arms: Sequence[str], *, workers: int | None = None) -> list[ArmExport]:
    """Bring the tables of several arms of a study up to date, converting in parallel.

    Args:
        layout: the study's folders (episodes are read from them, tables written into them).
        arms: the arm names.
        workers: processes (default: one per core); each converts a slice of up to 250 episodes
            into one ``part-<k>.parquet`` file of the arm's steps partition.
    """
    with folders_removed_on_error(layout.tables):
        return _export_arms(layout, arms, workers)


def _export_arms(layout: StudyLayout, arms: Sequence[str], workers: int | None) -> list[ArmExport]:
    planned = [_plan(layout, a) for a in arms]
    plans = [p for p in planned if isinstance(p, _Plan)]
    jobs: list[tuple[int, list[tuple[str, int, int]], Path]] = []
    for index, plan in enumerate(plans):
        steps_dir = plan.layout.table_dir("steps", plan.arm)
        if steps_dir.is_dir():
            for stale in steps_dir.glob("part-*.parquet"):
                stale.unlink()
        steps_dir.mkdir(parents=True, exist_ok=True)
        jobs.extend((index, files, path) for files, path in _slices(plan))
    n = min(len(jobs), workers if workers is not None else (os.cpu_count() or 1))
    if n <= 1:
        parts = [_convert(files, path) for _, files, path in jobs]
    else:
        fork = sys.platform.startswith("linux")
        if fork:  # forked workers then share the parser's machine code (LLVM is loaded once, here)
            from record.episode.compiled.step_columns import load_parser

            load_parser()
        context = get_context("fork" if fork else "spawn")
        with ProcessPoolExecutor(max_workers=n, mp_context=context) as pool:
            parts = list(pool.map(_convert, [j[1] for j in jobs], [j[2] for j in jobs]))
    by_plan: dict[int, list[_Part]] = {}
    for (index, _files, _path), part in zip(jobs, parts, strict=True):
        by_plan.setdefault(index, []).append(part)
    finished = {id(plan): _finish(plan, by_plan.get(i, [])) for i, plan in enumerate(plans)}
    return [finished[id(p)] if isinstance(p, _Plan) else p for p in planned]


def export_arm(layout: StudyLayout, arm: str, *, workers: int | None = 1) -> ArmExport:
    """Convert the episodes of ``arm`` into the arm's Parquet tables (if out of date)."""
    return export_arms(layout, [arm], workers=workers)[0]


class _StepBuffer:
    """Rows of the steps table waiting to be written, as columns per episode."""

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        self.parts: list[tuple[str, int, np.ndarray, list[str | None]]] = []
        self.rows = 0

    def __len__(self) -> int:
        return self.rows

    def add(self, episode_id: str, trial: int, columns: np.ndarray, tasks: list[str | None]) -> None:
        """An episode's rows: ``columns`` (:data:`record.episode.compiled.step_columns.COLUMNS` × rows, task as a
        code into ``tasks``, −1 for null)."""
        self.parts.append((episode_id, trial, columns, tasks))
        self.rows += columns.shape[1]

    def flush(self, writer: pq.ParquetWriter) -> int:
        n = self.rows
        if not n:
            return 0
        counts = [c.shape[1] for _e, _t, c, _k in self.parts]
        owner = pa.array(np.repeat(np.arange(len(counts)), counts))
        cols = np.concatenate([c for _e, _t, c, _k in self.parts], axis=1)
        tasks = pa.concat_arrays(
            [pa.array([*k, None], type=pa.string()).take(pa.array(np.where(c[7] < 0, len(k), c[7])))
             for _e, _t, c, k in self.parts]
        )  # fmt: skip
        arrays = [
            pa.array([e for e, _t, _c, _k in self.parts], type=pa.string()).take(owner),
            pa.array([t for _e, t, _c, _k in self.parts], type=pa.int32()).take(owner),
        ]
        for k, column in enumerate(list(STEPS_SCHEMA)[2:]):
            if column.name == "task":
                arrays.append(tasks)
            elif pa.types.is_boolean(column.type):
                arrays.append(pa.array(cols[k] != 0))
            else:
                arrays.append(pa.array(cols[k].astype(column.type.to_pandas_dtype())))
        writer.write_table(pa.Table.from_arrays(arrays, schema=STEPS_SCHEMA))
        self.clear()
        return n


def _column_ranges() -> dict[str, tuple[int, int]]:
    """The range of each integer column of the steps table: what its Parquet type holds, narrowed
    to the range declared on the message type (a value outside makes an episode invalid)."""
    declared = {("agent" if k == "id" else k): v for k, v in field_ranges(AgentStep).items()}
    declared.update(field_ranges(Step))
    out = {}
    for f in STEPS_SCHEMA:
        if pa.types.is_integer(f.type):
            info = np.iinfo(f.type.to_pandas_dtype())
            low, high = declared.get(f.name, (None, None))
            out[f.name] = (int(info.min if low is None else max(low, info.min)),
                           int(info.max if high is None else min(high, info.max)))  # fmt: skip
    return out


_RANGES = _column_ranges()


def _steps_of(ep) -> tuple[np.ndarray, np.ndarray, list[str | None]]:
    """The episode's ``/step`` rows as columns (compiled parse; the strict decoder when the file is
    not in Groundhog's own encoding), checked against the table's column ranges.

    Raises:
        EpisodeError: a message does not decode, or a value does not fit its column.
    """
    from record.episode.compiled.step_columns import (  # compiled: loaded when a table is built, not to read one
        COLUMNS,
        step_columns,
    )

    fast = step_columns(ep.payloads("/step"))
    if fast is None:
        steps = ep.steps()
        rows = [(s.step, a.id, a.x, a.y, a.has_food, a.battery, a.heading, a.task, a.action, a.reward, a.virtual,
                 a.personality) for s in steps for a in s.agents]  # fmt: skip
        names = list(dict.fromkeys(r[7] for r in rows if r[7] is not None))
        code = {name: k for k, name in enumerate(names)}
        cols = np.array([[*r[:7], -1 if r[7] is None else code[r[7]], *r[8:11]] for r in rows], dtype=object)
        cols = cols.T.astype(np.int64) if rows else np.zeros((len(COLUMNS), 0), dtype=np.int64)
        personality = np.array([-1 if r[11] is None else r[11] for r in rows], dtype=np.int64)
        fast = (cols, personality, list(names))
    cols = fast[0]
    for k, name in enumerate(COLUMNS):
        if name in _RANGES and cols.shape[1]:
            low, high = _RANGES[name]
            if cols[k].min() < low or cols[k].max() > high:
                raise EpisodeError(ep.path, f"/step field {name}: a value outside {low}..{high}", topic="/step")
    return fast
