"""A dataset root as one Python object: its catalog, its episodes and its tables, filtered alike.

``open_dataset(root)`` gives a :class:`Dataset`. Every method takes the same ``where`` as ``groundhog
datasets ls --where`` — one SQL expression over the catalog's columns (``study``, ``arm``, ``trial``,
``status``, ``U_mean``…), run sandboxed (:mod:`analyze.sql`) — and works on the files it selects:

* :meth:`Dataset.catalog` — the catalog rows, every file with its validation verdict, as a polars
  DataFrame;
* :meth:`Dataset.episodes` — the valid episodes among them, decoded (:class:`record.episode.Episode`);
* :meth:`Dataset.summaries`, :meth:`Dataset.steps`, :meth:`Dataset.deliveries` — polars LazyFrames
  over the Parquet tables ``analyze`` uses (one row per agent and episode, per agent and step, per
  delivery), built on demand from the episodes and reused while the episodes are unchanged;
* :meth:`Dataset.to_arrow` — one of those tables as a pyarrow Table.

The tables are written under each study's ``tables/`` folder, so these three need a root that can
be written; the catalog and the episodes work on a read-only copy too.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import polars as pl
import pyarrow as pa

from record.episode import Episode, StudyLayout, read_episode

from ..errors import AnalyzeError
from .catalog import CATALOG_SCHEMA
from .catalog import ls as list_catalog

__all__ = ["Dataset", "open_dataset"]

Table = Literal["episodes", "steps", "deliveries"]


def open_dataset(root: Path | str) -> Dataset:
    """The dataset under ``root`` (a folder of episode files, e.g. the ``--out`` of ``record``).

    Raises:
        AnalyzeError: ``root`` is not a folder.
    """
    root = Path(root)
    if not root.is_dir():
        raise AnalyzeError(f"{root}: not a folder of episodes")
    return Dataset(root)


@dataclass(frozen=True)
class Dataset:
    """The episodes under :attr:`root`; see the module doc."""

    root: Path

    def catalog(self, where: str | None = None) -> pl.DataFrame:
        """Every episode file the ``where`` selects, with its catalog columns (the catalog is brought
        up to date first: new, changed and removed files are seen)."""
        names = tuple(f.name for f in CATALOG_SCHEMA)
        columns, rows = list_catalog(self.root, where=where, columns=names)
        schema = pa.schema([CATALOG_SCHEMA.field(c) for c in columns])
        return pl.from_arrow(pa.Table.from_pylist([dict(zip(columns, r, strict=True)) for r in rows], schema=schema))  # type: ignore[return-value]

    def _valid(self, where: str | None) -> pl.DataFrame:
        return self.catalog(where).filter(pl.col("status") == "ok")

    def episodes(self, where: str | None = None) -> Iterator[Episode]:
        """The valid episodes the ``where`` selects, decoded one at a time, in catalog order."""
        for path in self._valid(where)["path"]:
            yield read_episode(self.root / path)

    def _table(self, table: Table, where: str | None) -> pl.LazyFrame:
        from ..tables.export import export_arms

        valid = self._valid(where).filter(pl.col("study").is_not_null() & pl.col("arm").is_not_null())
        frames = []
        for study in valid["study"].unique(maintain_order=True).to_list():
            arms = valid.filter(pl.col("study") == study)["arm"].unique(maintain_order=True).to_list()
            layout = StudyLayout.of(self.root, study)
            export_arms(layout, arms)
            for arm in arms:
                part = layout.table_dir(table, arm)
                if any(part.glob("*.parquet")):
                    frames.append(
                        pl.scan_parquet(str(part / "*.parquet")).with_columns(
                            pl.lit(study).alias("study"), pl.lit(arm).alias("arm")
                        )
                    )
        if not frames:  # nothing selected: no rows, but the table's columns all the same
            return _empty(table)
        ids = valid["episode_id"].to_list()
        return pl.concat(frames, how="vertical_relaxed").filter(pl.col("episode_id").is_in(ids))

    def summaries(self, where: str | None = None) -> pl.LazyFrame:
        """One row per agent and selected episode: U, food delivered, failed grabs, distance…"""
        return self._table("episodes", where)

    def steps(self, where: str | None = None) -> pl.LazyFrame:
        """One row per agent and step of the selected episodes: cell, food in hand, battery, task, action, reward."""
        return self._table("steps", where)

    def deliveries(self, where: str | None = None) -> pl.LazyFrame:
        """One row per food delivered in the selected swarm episodes: who, when, from where."""
        return self._table("deliveries", where)

    def to_minari(
        self,
        dataset_id: str,
        where: str | None = None,
        *,
        study: str | Path | None = None,
        description: str = "",
        author_email: str | None = None,
        swarm: str = "joint",
    ) -> Any:
        """The valid episodes the ``where`` selects (one study's single-robot, traffic or swarm
        episodes) as a Minari dataset ``dataset_id`` (``NAMESPACE/NAME-vN``) in Minari's local store,
        each episode replayable from its stored seed and options; swarm episodes ``joint`` (one
        dataset) or ``per-robot`` (a list of datasets, one per robot) —
        :mod:`analyze.datasets.minari_export`."""
        from .minari_export import to_minari

        episodes = list(self.episodes(where))
        return to_minari(
            episodes, dataset_id, study=study, description=description, author_email=author_email, swarm=swarm
        )

    def to_arrow(self, table: Table = "steps", where: str | None = None) -> pa.Table:
        """One of the tables of the selected episodes as a pyarrow Table (for Hugging Face ``datasets``,
        PyTorch, DuckDB…)."""
        if table not in ("episodes", "steps", "deliveries"):
            raise AnalyzeError(f"unknown table {table!r}; tables: episodes, steps, deliveries")
        return self._table(table, where).collect().to_arrow()


def _empty(table: Table) -> pl.LazyFrame:
    """A table with its columns (and ``study``, ``arm``) and no rows."""
    from ..tables.schemas import DELIVERIES_SCHEMA, EPISODES_SCHEMA, STEPS_SCHEMA

    schema = {"episodes": EPISODES_SCHEMA, "steps": STEPS_SCHEMA, "deliveries": DELIVERIES_SCHEMA}[table]
    frame = pl.from_arrow(schema.empty_table())
    assert isinstance(frame, pl.DataFrame)
    return frame.lazy().with_columns(pl.lit(None, pl.Utf8).alias("study"), pl.lit(None, pl.Utf8).alias("arm"))
