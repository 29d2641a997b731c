"""Where an analysis reads a study's episodes table from: the local Parquet cache or an object store.

An analysis needs, per arm, what was found (an :class:`~analyze.tables.export.ArmExport`: the
episodes and trials present, the incomplete and invalid files) and the episodes table itself — one
row per episode × agent, with its ``arm``. A :class:`TableSource` answers both, wherever the
tables live, so :func:`analyze.study.analyze_study` never asks:

* :class:`LocalTables` — the tables under ``OUT/<study>/tables``, converted from the episodes
  under ``OUT/<study>/episodes`` when their manifest is out of date (:mod:`.export`);
* :class:`StoredTables` — the tables an earlier analysis copied to an object store
  (:mod:`.object_store`); the episodes themselves are not there, so the analyses that read
  episodes (the traffic vote, the diverse swarms' specialization) are left out.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import polars as pl

from record.config import Study
from record.episode import ArmIdentity, StudyLayout

from ..errors import NoEpisodesError
from .export import ArmExport, export_arms
from .object_store import ObjectStore

__all__ = ["LocalTables", "StoredTables", "StudyTables", "TableSource"]


@dataclass(frozen=True)
class StudyTables:
    """A study's episodes table as a source holds it.

    Attributes:
        exports: per arm, in the order asked, what was found.
        frames: per arm with episodes, its rows of the episodes table (with an ``arm`` column).
    """

    exports: list[ArmExport]
    frames: dict[str, pl.DataFrame]


class TableSource(Protocol):
    """Where an analysis reads the episodes table of a study's arms from."""

    @property
    def where(self) -> str:
        """The place, for messages (a folder or an object-store URL)."""

    @property
    def has_episodes(self) -> bool:
        """Whether the episode files are at hand too (the analyses that read them can run)."""

    def read(self, study: Study, *, workers: int | None = None) -> StudyTables:
        """Every arm's export and rows (arms without episodes have no frame), in the study's arm order."""


class LocalTables:
    """The tables under ``OUT/<study>/tables``, brought up to date with the episodes first."""

    def __init__(self, layout: StudyLayout) -> None:
        self.layout = layout

    @property
    def where(self) -> str:
        return str(self.layout.episodes)

    @property
    def has_episodes(self) -> bool:
        return True

    def read(self, study: Study, *, workers: int | None = None) -> StudyTables:
        """Convert what changed (in ``workers`` processes) and read every arm's part. Only the
        episodes of each arm of ``study`` count: its scenario and stream index (a relabelled copy
        of another arm's episodes is listed invalid).

        Raises:
            NoEpisodesError: no arm has a folder of episodes (nothing is written then).
        """
        layout = self.layout
        arms = [a.name for a in study.arms]
        if not any(layout.arm_dir(a).is_dir() for a in arms):
            raise NoEpisodesError(
                f"study {study.name}: no episodes under {layout.episodes}: record the study into {layout.out} first"
            )
        identities = {a.name: ArmIdentity.of(a) for a in study.arms}

        def trusted(name: str) -> dict[str, list[int]]:
            """The episodes this user's `record` wrote or checked in full for the arm, at the study's
            seed (asked only when the arm's tables are built: record.run loads the compiler)."""
            from record.run.plan import trusted_files
            from record.run.trial import TrialContext

            arm = study.arm(name)
            return trusted_files(
                layout, TrialContext(study.name, arm, arm.seed if arm.seed is not None else study.seed)
            )

        exports = export_arms(layout, arms, workers=workers, identities=identities, trusted=trusted)
        frames = {
            e.arm: pl.read_parquet(layout.table_part("episodes", e.arm)).with_columns(pl.lit(e.arm).alias("arm"))
            for e in exports
            if e.episodes > 0
        }
        return StudyTables(exports, frames)


class StoredTables:
    """The episodes tables an earlier analysis put on an object store (:meth:`ObjectStore.upload`)."""

    def __init__(self, store: ObjectStore) -> None:
        self.store = store

    @property
    def where(self) -> str:
        return self.store.url

    @property
    def has_episodes(self) -> bool:
        return False

    def read(self, study: Study, *, workers: int | None = None) -> StudyTables:
        exports: list[ArmExport] = []
        frames: dict[str, pl.DataFrame] = {}
        for arm in (a.name for a in study.arms):
            table = self.store.episodes(study.name, arm)
            frame = pl.DataFrame() if table is None else pl.from_arrow(table)
            assert isinstance(frame, pl.DataFrame)
            trials = sorted(set(frame["trial"].to_list())) if len(frame) else []
            exports.append(ArmExport(arm=arm, episodes=len(trials), trials=trials))
            if len(frame):
                frames[arm] = frame.with_columns(pl.lit(arm).alias("arm"))
        return StudyTables(exports, frames)
