"""The verdict on episode files: ``groundhog datasets validate``, the catalog's status and what
``merge`` and ``split`` accept all come from here, so they cannot disagree.

A complete file is ``ok`` when :func:`record.episode.check_episode` accepts it — structure, CRCs,
every message against its type, and the content checks of :mod:`record.episode.content` — and no
earlier file (in path order) holds the same episode id; otherwise ``invalid`` with a one-line
reason. A ``.partial`` file, or one without a summary, is ``incomplete``.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from functools import partial
from multiprocessing import get_context
from pathlib import Path

from ..errors import EpisodeError, IncompleteEpisodeError
from .layout import PARTIAL_SUFFIX
from .reader import check_episode, read_episode
from .schema import EpisodeInfo, EpisodeSummary

__all__ = ["Verdict", "mark_duplicates", "validate_files", "verdict", "verdicts"]


@dataclass(frozen=True)
class Verdict:
    """What validation says of one file.

    Attributes:
        path: the file.
        status: ``ok``, ``invalid`` or ``incomplete``.
        reason: why it is not ``ok`` (one line), else None.
        info, summary: its records, when they could be read.
    """

    path: Path
    status: str
    reason: str | None = None
    info: EpisodeInfo | None = None
    summary: EpisodeSummary | None = None

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def verdict(path: Path, *, compiled: bool = False) -> Verdict:
    """Validate one file (duplicates are a matter between files: :func:`mark_duplicates`);
    ``compiled``: see :func:`~record.episode.reader.check_episode` (the same verdict)."""
    path = Path(path)
    if path.name.endswith(PARTIAL_SUFFIX):
        reason = "an unfinished recording (.partial; `groundhog datasets validate --salvage` recovers it)"
        try:
            ep = read_episode(path, allow_incomplete=True)
        except EpisodeError:
            return Verdict(path, "incomplete", reason)
        return Verdict(path, "incomplete", reason, ep.info, ep.summary)
    try:
        ep = check_episode(path, compiled=compiled)
    except IncompleteEpisodeError as exc:
        return Verdict(path, "incomplete", exc.detail)
    except EpisodeError as exc:
        return Verdict(path, "invalid", str(exc).removeprefix(f"{path}: ").removeprefix(f"{path}:"))
    return Verdict(path, "ok", None, ep.info, ep.summary)


def mark_duplicates(verdicts: Iterable[Verdict]) -> Iterator[Verdict]:
    """The same verdicts, with every ``ok`` file whose episode id an earlier ``ok`` file (in
    order) already holds made ``invalid``."""
    seen: dict[str, Path] = {}
    for v in verdicts:
        if v.ok and v.info is not None:
            first = seen.setdefault(v.info.episode_id, v.path)
            if first != v.path:
                v = Verdict(v.path, "invalid", f"duplicate episode id {v.info.episode_id!r} (also in {first})",
                            v.info, v.summary)  # fmt: skip
        yield v


#: From this many files on, validation runs in worker processes and reads /step compiled.
_MANY = 64


def verdicts(paths: Iterable[Path], *, workers: int | None = 1) -> Iterator[Verdict]:
    """:func:`verdict` of every file of ``paths``, in order (duplicates not marked); ``workers``
    processes (None: one per core) check the files in parallel."""
    files = [Path(p) for p in paths]
    n = (os.cpu_count() or 1) if workers is None else max(1, workers)
    check = partial(verdict, compiled=len(files) >= _MANY)  # the compiled /step parser pays off for many
    if n == 1 or len(files) < _MANY:
        yield from map(check, files)
        return
    with ProcessPoolExecutor(n, mp_context=get_context("spawn")) as pool:
        yield from pool.map(check, files, chunksize=16)


def validate_files(paths: Iterable[Path], *, workers: int | None = 1) -> Iterator[Verdict]:
    """The verdict on every file of ``paths``, in order, duplicates marked (``datasets validate``)."""
    yield from mark_duplicates(verdicts(paths, workers=workers))
