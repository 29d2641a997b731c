"""Where everything of a dataset lives: the only module that spells a dataset's layout.

A study's files go under ``OUT/<study>/``::

    episodes/<arm>/trial-000000.mcap               one episode per trial (.partial while unfinished)
    training/<arm>.training/trial-000000.mcap      Groundhog Day training episodes of an arm
    tables/<table>/arm=<arm>/part-<k>.parquet      derived tables (episodes, steps, deliveries)
    tables/_manifests/<arm>.json                   what each arm's tables were built from
    reports/                                       tables, CSV and the report; figures/ below
    .lock                                          held by the one ``record`` writing the study
    .verified/<arm>.json                           episodes ``record`` found valid, by file identity

and any root holding episodes (a study tree, an import, a merge) keeps its catalog and splits in
``ROOT/.groundhog/``. Episode ids are ``<study>/<arm>/<trial:06d>``. Names that become path
components (study, arm) must be one safe component each: :func:`safe_component` refuses
anything else, so no name from a study file or a dataset can place a file outside its root.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import re
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from policies.errors import parameter

from ..errors import DatasetPathError, RecordError
from .confine import confined_dir, derived_dir, is_link

__all__ = [
    "EPISODE_SUFFIX",
    "PARTIAL_SUFFIX",
    "TABLES",
    "TRAINING_STREAM",
    "TRAINING_SUFFIX",
    "StudyLayout",
    "catalog_path",
    "episode_file_name",
    "episode_id",
    "file_sha256",
    "final_path",
    "is_episode_file",
    "is_training_arm",
    "meta_dir",
    "parse_episode_id",
    "partial_path",
    "dataset_root_of",
    "replayed_episode_path",
    "safe_component",
    "split_path",
    "training_arm_name",
    "trial_of_file",
]

EPISODE_SUFFIX = ".mcap"
PARTIAL_SUFFIX = ".partial"
TRAINING_SUFFIX = ".training"
#: Spawn-key offset of training stages: training trial k of arm a draws from arm index a + 10000.
TRAINING_STREAM = 10_000
#: The derived tables of a study (``tables/<name>/arm=<arm>/part-<k>.parquet``).
TABLES = ("episodes", "steps", "deliveries")
_META_DIR = ".groundhog"
_TRIAL_FILE = re.compile(r"^trial-(\d{6,})\.mcap$")
#: The longest study, arm or split name.
MAX_NAME = 100
_SAFE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]*$")


def safe_component(value: str, what: str) -> str:
    """``value`` if it is one safe path component: ASCII letters, digits, ``_ . -``, starting with
    a letter or digit, without ``..``, at most :data:`MAX_NAME` characters (a file system's limit
    is 255 bytes for the whole component, which holds ``arm=`` or ``.json`` around the name)."""
    if (
        not isinstance(value, str)
        or not _SAFE.match(value)
        or value in (".", "..")
        or ".." in value
        or len(value) > MAX_NAME
    ):
        shown = value if not isinstance(value, str) or len(value) <= 60 else f"{value[:40]}… ({len(value)} characters)"
        raise RecordError(
            f"{what} {shown!r} cannot name a folder: use letters, digits, '_', '.' or '-', "
            f"starting with a letter or digit, without '..', at most {MAX_NAME} characters"
        )
    return value


def episode_id(study: str, arm: str, trial: int) -> str:
    """The stable id ``<study>/<arm>/<trial:06d>``."""
    return f"{study}/{arm}/{trial:06d}"


def parse_episode_id(value: str) -> tuple[str, str, int]:
    """``(study, arm, trial)`` of an episode id; each part checked to be a safe name."""
    parts = value.split("/")
    if len(parts) != 3 or not parts[2].isdigit():
        raise RecordError(f"episode id {value!r} is not <study>/<arm>/<trial>")
    return safe_component(parts[0], "study"), safe_component(parts[1], "arm"), int(parts[2])


def episode_file_name(trial: int) -> str:
    """``trial-<trial:06d>.mcap``."""
    if trial < 0:
        raise RecordError(f"trial indices are non-negative, got {trial}")
    return f"trial-{trial:06d}{EPISODE_SUFFIX}"


def trial_of_file(name: str) -> int | None:
    """The trial index of an episode file name, or None when the name is not ``trial-N.mcap``."""
    m = _TRIAL_FILE.match(name)
    return int(m.group(1)) if m else None


def is_episode_file(name: str, *, partial: bool = False) -> bool:
    """Whether ``name`` is an episode file (``*.mcap``; with ``partial`` also ``*.mcap.partial``)."""
    return name.endswith(EPISODE_SUFFIX) or (partial and name.endswith(EPISODE_SUFFIX + PARTIAL_SUFFIX))


def partial_path(path: Path) -> Path:
    """Where the episode ``path`` is written until it is complete."""
    return path.with_name(path.name + PARTIAL_SUFFIX)


def final_path(partial: Path) -> Path:
    """The episode a ``.partial`` file becomes when it is committed."""
    if not partial.name.endswith(PARTIAL_SUFFIX):
        raise ValueError(f"{partial} is not a .partial file")
    return partial.with_name(partial.name[: -len(PARTIAL_SUFFIX)])


def training_arm_name(arm: str) -> str:
    """The arm whose trials are the training episodes of Groundhog Day arm ``arm``."""
    return arm + TRAINING_SUFFIX


def is_training_arm(arm: str) -> bool:
    return arm.endswith(TRAINING_SUFFIX)


def file_sha256(path: Path) -> str:
    """The sha256 of a file's bytes (read in blocks), as hex — the one file hash of a dataset."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def meta_dir(root: Path) -> Path:
    """Where a root keeps its catalog and splits: ``ROOT/.groundhog``."""
    return Path(root) / _META_DIR


def catalog_path(root: Path, *, meta: Path | None = None) -> Path:
    """The catalog of every episode file under ``root`` (in ``meta`` instead of
    :func:`meta_dir` when the root cannot hold it)."""
    return (meta or meta_dir(root)) / "catalog.parquet"


def split_path(root: Path, name: str, *, meta: Path | None = None) -> Path:
    """The stored assignment of split ``name`` of ``root`` (in ``meta``: see :func:`catalog_path`)."""
    return (meta or meta_dir(root)) / "splits" / f"{safe_component(name, 'split name')}.parquet"


def dataset_root_of(episode: Path, study: str | None = None) -> Path:
    """The dataset root ``OUT`` an episode lies in: ``OUT/<study>/{episodes,training}/<arm>/<file>``
    (with ``study``, its own study's folder).

    Raises:
        RecordError: the file is not at such a place (then the root must be named).
    """
    parts = Path(os.path.abspath(episode)).parents
    if (
        len(parts) < 4
        or parts[1].name not in ("episodes", "training")
        or (study is not None and parts[2].name != study)
    ):
        raise RecordError(
            f"{episode} is not inside a dataset (OUT/{study or '<study>'}/episodes/<arm>/{Path(episode).name}): "
            "name the dataset root it belongs to"
        )
    return parts[3]


def replayed_episode_path(episode: Path, replayed_id: str, root: Path | None = None) -> Path:
    """Where an episode replayed by ``episode`` (by its id) lies in the dataset ``root``
    (default: the dataset ``episode`` lies in, :func:`dataset_root_of`) — always inside it, under
    ``training/`` when its arm is a training arm, its folders named by safe components only.

    Raises:
        RecordError: the id is malformed or names an unsafe component, or ``episode`` is in no
            dataset and no root is given.
    """
    study, arm, trial = parse_episode_id(replayed_id)
    if root is None:
        root = dataset_root_of(episode)
    return StudyLayout.of(root, study).episode(arm, trial)


@dataclass(frozen=True)
class StudyLayout:
    """The folders and files of one study under an output root.

    Attributes:
        root: ``OUT/<study>``.
    """

    root: Path

    @classmethod
    def of(cls, out: Path, study: str) -> StudyLayout:
        return cls(Path(out) / safe_component(study, "study name"))

    @property
    def episodes(self) -> Path:
        return self.root / "episodes"

    @property
    def training(self) -> Path:
        return self.root / "training"

    @property
    def tables(self) -> Path:
        return self.root / "tables"

    @property
    def reports(self) -> Path:
        return self.root / "reports"

    @property
    def figures(self) -> Path:
        return self.reports / "figures"

    def arm_dir(self, arm: str) -> Path:
        """The folder of an arm's episodes (``training/`` for a training arm)."""
        base = self.training if is_training_arm(arm) else self.episodes
        return base / safe_component(arm, "arm name")

    def episode(self, arm: str, trial: int) -> Path:
        return self.arm_dir(arm) / episode_file_name(trial)

    def table_dir(self, table: str, arm: str) -> Path:
        if table not in TABLES:
            raise ValueError(f"unknown table {table!r}; tables: {', '.join(TABLES)}")
        return self.tables / table / f"arm={safe_component(arm, 'arm name')}"

    def table_part(self, table: str, arm: str, part: int = 0) -> Path:
        return self.table_dir(table, arm) / f"part-{part}.parquet"

    def table_glob(self, table: str) -> str:
        """A glob over every part of ``table`` (for DuckDB and polars scans)."""
        return str(self.tables / table / "*" / "*.parquet")

    def manifest(self, arm: str) -> Path:
        return self.tables / "_manifests" / f"{safe_component(arm, 'arm name')}.json"

    @property
    def out(self) -> Path:
        """The output root the user named (``OUT``), above which nothing is written."""
        return self.root.parent

    def derived(self, folder: Path) -> Path:
        """``folder`` (under the study) made ready to hold derived files: a real folder, no links
        inside (:func:`record.episode.confine.derived_dir`)."""
        return derived_dir(self.out, folder)

    def verified(self, arm: str) -> Path:
        """What ``record`` already checked of an arm's episodes (so a resume does not read them again)."""
        return self.root / ".verified" / f"{safe_component(arm, 'arm name')}.json"

    @contextmanager
    def writing(self, *, wait: bool = False) -> Iterator[None]:
        """Hold ``OUT/<study>/.lock`` (``flock``, the holder's pid inside) while recording.

        Raises:
            RecordError: another process holds it and ``wait`` is off (naming its pid).
            DatasetPathError: the study folder or the lock is a symbolic link.
        """
        confined_dir(self.root.parent, self.root)
        path = self.root / ".lock"
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
        except OSError:
            if is_link(path):
                raise DatasetPathError(path, "is a symbolic link where Groundhog keeps its lock") from None
            raise
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
            except BlockingIOError:
                holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "?"
                raise RecordError(
                    f"{self.root} is being recorded by another groundhog process (pid {holder}); wait for it to "
                    f"finish, record into another {parameter('out')}, or pass {parameter('wait')} to start when it "
                    "is done"
                ) from None
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
            yield
        finally:
            os.close(fd)  # closing releases the lock
