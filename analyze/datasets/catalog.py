"""The dataset catalog: one row per episode file under a root, kept current, queried with DuckDB.

``<root>/.groundhog/catalog.parquet`` holds, per episode file (``*.mcap`` and unfinished
``*.mcap.partial``): its path relative to the root, size, modification time and sha256, its
status — exactly ``groundhog datasets validate``'s verdict (:mod:`record.episode.validation`):
``ok``, ``incomplete`` or ``invalid``, with the reason — and what its ``episode`` and
``summary`` records say (id, study, arm, trial, world, policy, content, source, agents, steps,
U total and per agent). :func:`refresh` brings it up to date: a file whose size and mtime match
its row keeps the row; a changed one is re-read (and when its sha256 did not change, only the
stat fields are updated); new files are added and removed ones dropped — so a listing never shows
a stale row. The file is replaced atomically. :func:`ls` queries it with DuckDB.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from policies.errors import parameter
from record.episode import (
    MAX_EPISODE_BYTES,
    NOT_IN_DATASET,
    Verdict,
    dataset_entries,
    derived_dir,
    file_sha256,
    is_episode_file,
    is_link,
    meta_dir,
    split_path,
    verdict,
    verdicts,
)
from record.episode import catalog_path as _catalog_file
from record.replacing import folders_removed_on_error, replacing
from record.seal import is_sealed, seal_file

from ..errors import AnalyzeError

__all__ = ["CATALOG_SCHEMA", "Refresh", "catalog_path", "kept_in", "ls", "refresh"]

CATALOG_SCHEMA = pa.schema(
    [
        ("path", pa.string()),
        ("size", pa.int64()),
        ("mtime_ns", pa.int64()),
        ("inode", pa.int64()),
        ("ctime_ns", pa.int64()),
        ("sha256", pa.string()),
        ("status", pa.string()),
        ("reason", pa.string()),
        ("episode_id", pa.string()),
        ("study", pa.string()),
        ("arm", pa.string()),
        ("trial", pa.int64()),
        ("world", pa.string()),
        ("policy", pa.string()),
        ("content", pa.string()),
        ("source", pa.string()),
        ("agents", pa.int64()),
        ("steps", pa.int64()),
        ("U_total", pa.float64()),
        ("U_mean", pa.float64()),
        ("code_version", pa.string()),
    ],
    # The verdict's rules are part of the cache: a catalog written under other rules is rebuilt.
    metadata={b"groundhog.catalog": b"3: status = validate's verdict; rows keyed by size, mtime, inode, ctime"},
)


@dataclass(frozen=True)
class Refresh:
    """What :func:`refresh` did: rows kept, re-read, added, dropped; and the catalog's path."""

    path: Path
    kept: int
    reread: int
    added: int
    dropped: int


def kept_in(root: Path) -> tuple[Path, bool]:
    """The folder holding ``root``'s catalog and splits, and whether it is elsewhere than
    ``ROOT/.groundhog`` — in the Groundhog cache folder, because the root cannot be written (a
    read-only copy of a dataset, a shared drive)."""
    meta = meta_dir(root)
    if os.access(meta if meta.is_dir() else root, os.W_OK):  # asked, not tried: nothing is created here
        return meta, False
    from record.user_cache import default_cache_dir

    digest = hashlib.sha256(str(Path(root).resolve()).encode()).hexdigest()[:16]
    return default_cache_dir() / "catalogs" / digest, True


def catalog_path(root: Path) -> Path:
    """Where the catalog of ``root`` is kept (:func:`record.episode.catalog_path`, or in the cache
    folder when the root is read-only: :func:`kept_in`)."""
    meta, elsewhere = kept_in(root)
    return _catalog_file(root, meta=meta if elsewhere else None)


def _row(root: Path, v: Verdict, st: os.stat_result, sha: str) -> dict[str, Any]:
    """A catalog row: the file's facts and validation's verdict (:mod:`record.episode.validation`)."""
    row: dict[str, Any] = {f.name: None for f in CATALOG_SCHEMA}
    row.update(
        path=str(v.path.relative_to(root)),
        size=st.st_size,
        mtime_ns=st.st_mtime_ns,
        inode=st.st_ino,
        ctime_ns=st.st_ctime_ns,
        sha256=sha,
        status=v.status,
        reason=v.reason,
    )
    info, summary = v.info, v.summary
    if info is not None:
        row.update(
            episode_id=info.episode_id,
            study=info.study,
            arm=info.arm,
            trial=info.trial,
            world=info.world,
            policy=info.policy,
            content=info.content,
            source=info.source,
            agents=info.agents,
            steps=info.steps,
            code_version=info.code_version,
        )
    if summary is not None and summary.U_total is not None:
        row["U_total"] = summary.U_total
        row["U_mean"] = summary.U_total / max(len(summary.agents), 1)
    return row


_DUPLICATE = "duplicate episode id "


def _mark_duplicates(rows: list[dict[str, Any]]) -> None:
    """Validation's rule between files, applied afresh to the whole catalog: of the ``ok`` files
    sharing an episode id, the first in path order keeps it and the others are ``invalid``."""
    seen: dict[str, str] = {}
    for row in rows:
        if row["status"] == "invalid" and (row["reason"] or "").startswith(_DUPLICATE):
            row.update(status="ok", reason=None)  # re-decided below: the first file may have gone
        if row["status"] == "ok" and row["episode_id"] is not None:
            first = seen.setdefault(row["episode_id"], row["path"])
            if first != row["path"]:
                row.update(status="invalid", reason=f"{_DUPLICATE}{row['episode_id']!r} (also in {first})")


def _files(root: Path) -> dict[str, tuple[Path, str]]:
    """Every episode file under ``root`` (and every link or non-file named like one), never
    following a link (:func:`record.episode.dataset_entries`): relative path → (path, kind)."""
    return {
        str(p.relative_to(root)): (p, kind)
        for p, kind in dataset_entries(root)
        if is_episode_file(p.name, partial=True)
    }


def _same_file(row: dict[str, Any], st: os.stat_result) -> bool:
    """Whether a catalog row still describes the file: same size, modification time, inode and
    status-change time (a copy put in its place by tar or rsync keeps the first two, never the last
    two)."""
    return (row["size"], row["mtime_ns"], row["inode"], row["ctime_ns"]) == (
        st.st_size,
        st.st_mtime_ns,
        st.st_ino,
        st.st_ctime_ns,
    )


def _not_in_dataset(root: Path, path: Path, kind: str) -> dict[str, Any]:
    """The row of an entry that is no episode file of the dataset (a link, a FIFO): invalid, unread."""
    v = Verdict(path, "invalid", NOT_IN_DATASET[kind])
    return _row(root, v, os.lstat(path), "")


def refresh(root: Path, *, progress: bool = False, workers: int | None = None) -> Refresh:
    """Bring ``root``'s catalog up to date with the episode files under it (see the module doc).

    ``progress`` shows a bar on stderr while more than 200 files have to be read; ``workers``
    processes (None: one per core) validate new and changed files.

    Raises:
        AnalyzeError: ``root`` is not a directory.
    """
    root = Path(root)
    if not root.is_dir():
        raise AnalyzeError(f"{root}: not a directory")
    with folders_removed_on_error(meta_dir(root)):  # a failed refresh leaves no empty ROOT/.groundhog
        return _refresh(root, progress, workers)


def _meta_folder(root: Path, path: Path) -> None:
    """The folder the catalog is kept in, checked: under the root, a real folder with no links."""
    meta, elsewhere = kept_in(root)
    if not elsewhere:
        derived_dir(root, meta)


def _refresh(root: Path, progress: bool, workers: int | None) -> Refresh:
    path = catalog_path(root)
    meta, elsewhere = kept_in(root)
    if not elsewhere and (meta.exists() or is_link(meta)):
        derived_dir(root, meta)  # refuse a linked ROOT/.groundhog before reading anything from it
    old: dict[str, dict[str, Any]] = {}
    if path.exists() and is_sealed(path):  # a catalog this user did not write is rebuilt (record.seal)
        try:
            table = pq.read_table(path)
            if table.schema.equals(CATALOG_SCHEMA, check_metadata=True):
                old = {r["path"]: r for r in table.to_pylist()}
        except (OSError, pa.ArrowInvalid):
            old = {}  # a damaged catalog is rebuilt
    rows, kept, reread, added, touched = [], 0, 0, 0, 0
    files = _files(root)
    stale = sum(1 for rel in files if rel not in old)
    bar = None
    if progress and stale > 200:
        from tqdm import tqdm

        bar = tqdm(total=len(files), desc=f"cataloguing {root}", unit="file", dynamic_ncols=True)
    todo: list[tuple[int, Path, os.stat_result, str]] = []  # (row index, file, stat, sha256) to validate
    for rel, (p, kind) in sorted(files.items()):
        if kind != "file":
            rows.append(_not_in_dataset(root, p, kind))
            added += rel not in old
            continue
        st = p.stat()
        if st.st_size > MAX_EPISODE_BYTES:  # never read (nor hashed): no episode is that large
            rows.append(_row(root, verdict(p), st, ""))
            added += rel not in old
            continue
        prev = old.get(rel)
        if prev is not None and _same_file(prev, st):
            rows.append(prev)
            kept += 1
            if bar is not None:
                bar.update(1)
            continue
        sha = file_sha256(p)
        if prev is not None and sha == prev["sha256"]:  # touched, not changed: the verdict stands
            rows.append(
                {**prev, "size": st.st_size, "mtime_ns": st.st_mtime_ns, "inode": st.st_ino, "ctime_ns": st.st_ctime_ns}
            )
            kept += 1
            touched += 1
            if bar is not None:
                bar.update(1)
            continue
        if prev is not None:
            reread += 1
        else:
            added += 1
        todo.append((len(rows), p, st, sha))
        rows.append({})
    for (index, _p, st, sha), v in zip(todo, verdicts([t[1] for t in todo], workers=workers), strict=True):
        rows[index] = _row(root, v, st, sha)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    _mark_duplicates(rows)
    dropped = len(set(old) - set(files))
    if reread or added or dropped or touched or not path.exists():
        table = pa.Table.from_pylist(rows, schema=CATALOG_SCHEMA)
        _meta_folder(root, path)
        with folders_removed_on_error(path.parent):
            with replacing(path) as tmp:
                pq.write_table(table, tmp)
            seal_file(path)
    return Refresh(path, kept, reread, added, dropped)


#: The columns ``datasets ls`` shows by default.
LS_COLUMNS = ("study", "arm", "trial", "agents", "steps", "U_total", "U_mean", "size", "status", "path")
_COLUMNS = LS_COLUMNS


def ls(
    root: Path,
    *,
    where: str | None = None,
    columns: tuple[str, ...] = _COLUMNS,
    split: str | None = None,
    progress: bool = False,
) -> tuple[list[str], list[tuple]]:
    """Refresh the catalog and list its rows (filtered by the SQL ``where``), ordered by study, arm, trial.

    ``where`` is one SQL expression over the catalog's columns, nothing more
    (:func:`analyze.sql.where_expression`), run in a connection that can read nothing but
    the catalog (:func:`analyze.sql.sandbox`). With ``split``, the part each episode has in
    that split (:func:`analyze.datasets.curation.split`) is a column ``part`` (null for episodes added since).

    Raises:
        AnalyzeError: ``where`` is not one expression over the catalog's columns, or fails on them.
    """
    import duckdb

    from ..sql import run_bounded, sandbox, where_expression

    names = [f.name for f in CATALOG_SCHEMA]
    unknown = [c for c in columns if c not in names]
    if unknown:
        raise AnalyzeError(f"no catalog column {unknown[0]!r} (columns: {', '.join(names)})")
    info = refresh(root, progress=progress)
    tables = {"catalog": pq.read_table(info.path)}
    selected = ", ".join(f'c."{c}"' for c in columns)
    query = f"SELECT {selected} FROM catalog c"
    if split is not None:
        meta, elsewhere = kept_in(root)
        split_file = split_path(root, split, meta=meta if elsewhere else None)
        if not split_file.exists():
            raise AnalyzeError(f"{root}: no split named {split!r} (see `groundhog datasets split --help`)")
        tables["split"] = pq.read_table(split_file, columns=["path", "part"])
        query = f"SELECT {selected}, s.part FROM catalog c LEFT JOIN split s USING (path)"
        names.append("part")
    if where:
        query += f" WHERE ({where_expression(where, names)})"
    query += " ORDER BY c.study NULLS LAST, c.arm, c.trial, c.path"
    con = sandbox(tables)
    try:
        return run_bounded(con, query)
    except duckdb.Error as exc:
        detail = " ".join(str(exc).split())  # DuckDB's message spans lines; the CLI prints one
        raise AnalyzeError(f"{parameter('where')} {where!r}: {detail} (columns: {', '.join(names)})") from None
    finally:
        con.close()
