"""Converting episodes into table rows: one slice of an arm's episodes per call, in a worker.

Each episode goes through exactly what ``datasets validate`` does
(:func:`record.episode.checked_episode`: every CRC, every message decoded, every content check) —
unless this user's own ``record`` wrote it or already checked it so in full, as its sealed resume
cache says of the file's unchanged identity (size, mtime, inode, ctime): it is then read, every CRC
checked, without the content checks again (:func:`record.episode.trusted_episode`) —
its ``/step`` messages parsed into columns once (by the compiled parser,
:mod:`record.episode.compiled.step_columns`; the strict decoder for any other encoding), checked
against the columns' ranges, and only then turned into rows: the episode's summary rows, its
deliveries, and its step rows, streamed into the slice's Parquet part in row groups. An episode
that fails any check is listed as invalid with the reason, never counted.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from record.collector import paused_gc
from record.episode import (
    AgentStep,
    ArmIdentity,
    DeliveryEvent,
    Step,
    check_arm,
    checked_episode,
    field_ranges,
    trusted_episode,
    unverifiable,
)
from record.errors import EpisodeError
from record.replacing import replacing

from .schemas import DELIVERIES_SCHEMA, EPISODES_SCHEMA, STEPS_SCHEMA, food_cluster

__all__ = ["ConvertedPart", "convert", "steps_of"]


_ROW_GROUP = 256 * 1024
#: The topics a trusted episode's rows come from (the others' chunks are still checked by their CRCs).
_TOPICS = ("/step", "/events")


@dataclass
class ConvertedPart:
    """What converting a slice of episodes gave: their episode and delivery rows (by column), their
    trials, the files found invalid and why, and how many step rows went to the slice's part file."""

    episodes: dict[str, list]
    deliveries: dict[str, list]
    trials: list[int]
    invalid: list[tuple[Path, str]]
    rows: int
    #: Episodes whose numbers no check can recompute (summary-only imports).
    unverifiable: int = 0
    #: Episodes read without their content checks: this user's ``record`` wrote or checked them.
    trusted: int = 0


def _identity(path: Path) -> list[int] | None:
    from record.run.plan import file_identity  # only where tables are built: record.run loads the compiler

    try:
        return file_identity(path.stat())
    except OSError:
        return None


def convert(
    files: list[tuple[str, int, int]],
    steps_path: Path,
    arm: str = "",
    identity: ArmIdentity | None = None,
    trusted: Mapping[str, list[int]] | None = None,
) -> ConvertedPart:
    """Read ``files`` and write their step rows to ``steps_path``; return their episode rows. With
    ``identity``, an episode that is not of the study's arm ``arm`` is invalid (a relabelled copy).
    ``trusted``: file name → file identity of the episodes this user's ``record`` wrote or checked
    in full for this arm (:func:`record.run.plan.trusted_files`); a file whose identity is unchanged
    is read without its content checks again (every CRC is still checked)."""
    ep_cols: dict[str, list] = {name: [] for name in EPISODES_SCHEMA.names}
    dl_cols: dict[str, list] = {name: [] for name in DELIVERIES_SCHEMA.names}
    part = ConvertedPart(episodes=ep_cols, deliveries=dl_cols, trials=[], invalid=[], rows=0)
    buffer = _StepBuffer()
    with paused_gc(), replacing(steps_path) as tmp:
        writer = pq.ParquetWriter(tmp, WRITTEN_SCHEMA, compression="zstd", store_schema=False)
        try:
            for path_text, size, _mtime in files:
                path = Path(path_text)
                try:
                    known = trusted.get(path.name) if trusted else None
                    if known is not None and known == _identity(path):
                        ep, parsed = trusted_episode(path, topics=_TOPICS)
                        part.trusted += 1
                    else:
                        # exactly what `datasets validate` accepts (the same function), /step parsed once
                        ep, parsed = checked_episode(path, compiled=True)
                        if identity is not None:
                            check_arm(path, ep.info, ep.attachments, arm, identity)
                    cols, personalities, tasks = steps_of(ep, parsed)
                    first = cols[0] == cols[0, 0] if cols.shape[1] else np.zeros(0, dtype=bool)  # step 0's agents
                    personality = {
                        int(a): (int(p) if p >= 0 else None)
                        for a, p in zip(cols[1][first], personalities[first], strict=True)
                    }
                    swarm = bool(first.any()) and personalities[0] >= 0
                    events = ep.decode_all("/events") if swarm else []
                except EpisodeError as exc:
                    part.invalid.append((path, exc.detail))
                    continue
                info, summary = ep.info, ep.summary
                assert summary is not None
                part.unverifiable += unverifiable(info)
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


def _map_size(ep) -> tuple[int, int]:
    rows = [r for r in ep.map_text().splitlines() if r.strip() and not r.startswith(";")]
    return (len(rows[0]) if rows else 0), len(rows)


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
        cols = np.concatenate([c for _e, _t, c, _k in self.parts], axis=1)
        # The two string columns as dictionaries (an episode's id, a task's name held once): the
        # Parquet file is the same — its strings are dictionary-encoded either way — at a fifth
        # of the cost of making a string per row.
        names: dict[str, int] = {}
        codes = []
        for _e, _t, c, tasks in self.parts:
            own = np.array([-1 if t is None else names.setdefault(t, len(names)) for t in tasks] + [-1], dtype=np.int32)
            codes.append(own[np.where(c[7] < 0, len(tasks), c[7])])  # −1 (null) → the last
        code = np.concatenate(codes)
        arrays = [
            pa.DictionaryArray.from_arrays(
                pa.array(np.repeat(np.arange(len(counts), dtype=np.int32), counts)),
                pa.array([e for e, _t, _c, _k in self.parts], type=pa.string()),
            ),
            pa.array(np.repeat(np.array([t for _e, t, _c, _k in self.parts], dtype=np.int32), counts)),
        ]
        for k, column in enumerate(list(STEPS_SCHEMA)[2:]):
            if column.name == "task":
                dictionary = pa.array(list(names), type=pa.string())
                arrays.append(pa.DictionaryArray.from_arrays(pa.array(code, mask=code < 0), dictionary))
            elif pa.types.is_boolean(column.type):
                arrays.append(pa.array(cols[k] != 0))
            else:
                arrays.append(pa.array(cols[k].astype(column.type.to_pandas_dtype())))
        writer.write_table(pa.Table.from_arrays(arrays, schema=WRITTEN_SCHEMA))
        self.clear()
        return n


#: :data:`STEPS_SCHEMA` as the steps are written: its string columns as dictionaries, written without
#: the Arrow schema (``store_schema=False``), so the file reads back as ``STEPS_SCHEMA`` exactly.
WRITTEN_SCHEMA = pa.schema(
    [
        pa.field(f.name, pa.dictionary(pa.int32(), pa.string())) if pa.types.is_string(f.type) else f
        for f in STEPS_SCHEMA
    ]
)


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
            out[f.name] = (
                int(info.min if low is None else max(low, info.min)),
                int(info.max if high is None else min(high, info.max)),
            )
    return out


_RANGES = _column_ranges()


def steps_of(ep, parsed=None) -> tuple[np.ndarray, np.ndarray, list[str | None]]:
    """The episode's ``/step`` rows as columns (``parsed``: validation's compiled parse; else parsed
    now, or decoded strictly when the file is not in Groundhog's own encoding), checked against the
    table's column ranges.

    Raises:
        EpisodeError: a message does not decode, or a value does not fit its column.
    """
    from record.episode.compiled.step_columns import (  # compiled: loaded when a table is built, not to read one
        COLUMNS,
        step_columns,
    )

    fast = (
        (parsed.columns, parsed.personality, parsed.tasks) if parsed is not None else step_columns(ep.payloads("/step"))
    )
    if fast is None:
        steps = ep.steps()
        rows = [
            (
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
                a.personality,
            )
            for s in steps
            for a in s.agents
        ]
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
