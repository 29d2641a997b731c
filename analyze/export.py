"""Episodes → Parquet tables (the analysis cache), hive-partitioned by arm.

For every arm of a study two tables are written under ``OUT/<study>/tables/``:

* ``episodes/arm=<arm>/part-0.parquet`` — one row per episode × agent: the ``summary`` record
  (U, food delivered, failed grabs, battery died, home visits, distance) with the episode's keys;
* ``steps/arm=<arm>/part-0.parquet`` — one row per episode × step × agent: the ``/step``
  messages (state before the step, action, reward, FSM task).

Tables are derived data: they are rebuilt from the episode files whenever the set of files, a
size or a modification time differs from the manifest stored beside them, and can be deleted at
any time. Conversion streams: rows are written in row groups, so memory does not grow with the
number of trials. Incomplete (``.partial``) and invalid episodes are listed, never counted.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from record.errors import EpisodeError
from record.reader import read_episode
from record.writer import PARTIAL_SUFFIX

__all__ = ["EPISODES_SCHEMA", "STEPS_SCHEMA", "ArmExport", "export_arm"]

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
    ]
)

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
_MANIFEST_VERSION = 1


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
            if entry.name.endswith(".mcap"):
                files.append(entry)
            elif entry.name.endswith(PARTIAL_SUFFIX):
                partials.append(Path(entry.path))
    files.sort(key=lambda e: e.name)
    return files, sorted(partials)


def export_arm(arm: str, arm_dir: Path, tables_dir: Path) -> ArmExport:
    """Convert the episodes in ``arm_dir`` into the arm's two Parquet tables (if out of date)."""
    files, partials = _listing(arm_dir)
    result = ArmExport(arm=arm, incomplete=partials)
    manifest_path = tables_dir / "_manifests" / f"{arm}.json"
    stats = [e.stat() for e in files]
    fingerprint = [[e.name, st.st_size, st.st_mtime_ns] for e, st in zip(files, stats, strict=True)]
    episodes_file = tables_dir / "episodes" / f"arm={arm}" / "part-0.parquet"
    steps_file = tables_dir / "steps" / f"arm={arm}" / "part-0.parquet"
    if manifest_path.exists() and episodes_file.exists() and steps_file.exists():
        try:
            manifest = json.loads(manifest_path.read_text())
        except (OSError, ValueError):
            manifest = None
        if manifest and manifest.get("version") == _MANIFEST_VERSION and manifest.get("files") == fingerprint:
            result.episodes = len(manifest["trials"])
            result.trials = list(manifest["trials"])
            result.invalid = [(Path(p), r) for p, r in manifest.get("invalid", [])]
            result.rows = manifest.get("rows", 0)
            return result
    for path in (episodes_file, steps_file):
        path.parent.mkdir(parents=True, exist_ok=True)
    tmp_steps = steps_file.with_name("part-0.parquet.tmp")
    tmp_episodes = episodes_file.with_name("part-0.parquet.tmp")
    ep_cols: dict[str, list] = {name: [] for name in EPISODES_SCHEMA.names}
    step_rows: list[tuple] = []
    writer = pq.ParquetWriter(tmp_steps, STEPS_SCHEMA, compression="zstd")
    try:
        for entry, st in zip(files, stats, strict=True):
            path = Path(entry.path)
            try:
                ep = read_episode(path)
                steps = ep.steps()
            except EpisodeError as exc:
                result.invalid.append((path, exc.detail))
                continue
            info, summary = ep.info, ep.summary
            assert summary is not None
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
                ep_cols["file"].append(entry.name)
                ep_cols["file_size"].append(st.st_size)
            step_rows.extend(_step_rows(info.episode_id, info.trial, steps))
            result.episodes += 1
            result.trials.append(info.trial)
            if len(step_rows) >= _ROW_GROUP:
                result.rows += _flush(writer, step_rows)
        result.rows += _flush(writer, step_rows)
    finally:
        writer.close()
    pq.write_table(pa.table(ep_cols, schema=EPISODES_SCHEMA), tmp_episodes, compression="zstd")
    os.replace(tmp_steps, steps_file)
    os.replace(tmp_episodes, episodes_file)
    manifest_path.parent.mkdir(parents=True, exist_ok=True)
    manifest_path.write_text(
        json.dumps(
            {
                "version": _MANIFEST_VERSION,
                "files": fingerprint,
                "trials": result.trials,
                "rows": result.rows,
                "invalid": [[str(p), r] for p, r in result.invalid],
            }
        )
    )
    result.rebuilt = True
    return result


def _step_rows(episode_id: str, trial: int, steps: list) -> list[tuple]:
    return [
        (
            episode_id,
            trial,
            s.step,
            a.id,
            a.x,
            a.y,
            a.has_food,
            a.battery,
            a.heading,
            a.task,
            a.action,
            a.reward,
            a.virtual,
        )
        for s in steps
        for a in s.agents
    ]


def _flush(writer: pq.ParquetWriter, rows: list[tuple]) -> int:
    n = len(rows)
    if n:
        columns = list(zip(*rows, strict=True))
        writer.write_table(
            pa.Table.from_arrays(
                [pa.array(col, type=f.type) for col, f in zip(columns, STEPS_SCHEMA, strict=True)],
                schema=STEPS_SCHEMA,
            )
        )
        rows.clear()
    return n
