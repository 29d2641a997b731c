"""Keeping every write and every read of a dataset inside the folder the user named.

A dataset received from elsewhere may carry symbolic links where Groundhog writes — a ``.lock``,
``tables/``, ``reports/``, ``.groundhog/``, an arm folder, a report file — pointing outside it, or
"episode files" that are not files at all (a FIFO, a link to ``/dev/zero``, a sparse file of many
gigabytes). The rules, enforced here and nowhere else:

* **Folders we write into are real folders inside the root.** :func:`confined_dir` walks from the
  named root down to the folder, refusing any part that is a symbolic link or not a folder, and
  creates the missing parts one by one.
* **Folders that hold only what we derived hold no links at all.** :func:`derived_dir` is
  :func:`confined_dir` plus a check that nothing inside the folder is a symbolic link (we never make
  one), so no file written there — by us or by a library that opens paths itself — can be
  redirected.
* **Only regular files of a known size are read.** :func:`regular_file` opens without blocking
  (a FIFO cannot stall it), refuses anything but a regular file and a file beyond
  :data:`MAX_EPISODE_BYTES`, and tells its size up front.
* **What belongs to a dataset** is what :func:`dataset_entries` lists: real folders and regular
  files reached without following a link; a link is listed as such, so every command can name it
  instead of following it.

Every refusal is a :class:`~record.errors.DatasetPathError` naming the path and what it is.
"""

from __future__ import annotations

import os
import stat
import time
from collections.abc import Iterator
from pathlib import Path

from ..errors import DatasetPathError

__all__ = [
    "MAX_EPISODE_BYTES",
    "NOT_IN_DATASET",
    "confined_dir",
    "dataset_entries",
    "derived_dir",
    "is_link",
    "open_new_file",
    "regular_file",
]

#: Why an entry of a dataset's folders is not one of its episode files.
NOT_IN_DATASET = {
    "link": "a symbolic link: a dataset's episodes are files in it, never links to elsewhere",
    "other": "not a regular file (a FIFO, a device or a socket), so not an episode",
}

#: The largest episode file read: 100,000 steps of 12 robots (the world's limits) are about 300 MB;
#: with replayed agents and the Foxglove topics a few times that.
MAX_EPISODE_BYTES = 4 << 30


def is_link(path: Path) -> bool:
    """Whether ``path`` itself is a symbolic link (never following it)."""
    try:
        return stat.S_ISLNK(os.lstat(path).st_mode)
    except OSError:
        return False


def _parts(root: Path, path: Path) -> list[Path]:
    """The folders from just below ``root`` down to ``path``; ``path`` must lie under ``root``."""
    root, path = Path(os.path.abspath(root)), Path(os.path.abspath(path))
    if path == root:
        return []
    try:
        rel = path.relative_to(root)
    except ValueError:
        raise DatasetPathError(path, f"is not inside {root}") from None
    out, current = [], root
    for part in rel.parts:
        current = current / part
        out.append(current)
    return out


def confined_dir(root: Path, path: Path) -> Path:
    """``path`` as a real folder under ``root`` (the folder the user named, which may itself be a
    link): every part below ``root`` is a folder and no link; missing parts are created.

    Raises:
        DatasetPathError: a part is a symbolic link or not a folder.
    """
    root = Path(root)
    if not root.exists():
        root.mkdir(parents=True, exist_ok=True)  # the named root itself: where the user asked
    for part in _parts(root, path):
        try:
            st = os.lstat(part)
        except FileNotFoundError:
            try:
                os.mkdir(part, 0o755)
            except FileExistsError:  # made meanwhile by another process: check it as found
                st = os.lstat(part)
            else:
                continue
        if stat.S_ISLNK(st.st_mode):
            raise DatasetPathError(part, "is a symbolic link where Groundhog writes; a dataset may not bring one")
        if not stat.S_ISDIR(st.st_mode):
            raise DatasetPathError(part, "is not a folder, where Groundhog keeps one")
    return Path(path)


#: A temporary file of :func:`record.replacing.replacing` older than this was left by a killed run.
STALE_SECONDS = 600


def derived_dir(root: Path, path: Path) -> Path:
    """:func:`confined_dir`, and nothing inside ``path`` is a symbolic link (a folder of files we
    derive holds none, so no file written into it can be redirected, and nothing but files and
    folders, so none read from it can stall a command). Temporary files a killed run left behind
    (``.<name>.<random>.tmp``, older than :data:`STALE_SECONDS`) are removed.

    Raises:
        DatasetPathError: naming the first link found.
    """
    confined_dir(root, path)
    now = time.time()
    for dirpath, dirnames, filenames in os.walk(path):
        for name in (*dirnames, *filenames):
            entry = Path(dirpath) / name
            st = os.lstat(entry)
            if stat.S_ISLNK(st.st_mode):
                raise DatasetPathError(
                    entry, "is a symbolic link inside a folder of derived files; a dataset may not bring one"
                )
            if not (stat.S_ISREG(st.st_mode) or stat.S_ISDIR(st.st_mode)):
                kind = _KINDS.get(stat.S_IFMT(st.st_mode), "not a regular file")
                raise DatasetPathError(
                    entry, f"is {kind} inside a folder of derived files; a dataset may not bring one"
                )
            stale = now - st.st_mtime > STALE_SECONDS
            if stale and name.startswith(".") and name.endswith(".tmp") and stat.S_ISREG(st.st_mode):
                entry.unlink(missing_ok=True)
    return Path(path)


def open_new_file(path: Path) -> int:
    """Open ``path`` for writing, truncated, never through a link (``O_NOFOLLOW``); a file descriptor.

    Raises:
        DatasetPathError: ``path`` is a symbolic link.
    """
    try:
        return os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW, 0o644)
    except OSError as exc:
        if is_link(path):
            raise DatasetPathError(path, "is a symbolic link where Groundhog writes a file") from None
        raise exc from None


_KINDS = {
    stat.S_IFIFO: "a FIFO",
    stat.S_IFCHR: "a device",
    stat.S_IFBLK: "a device",
    stat.S_IFDIR: "a folder",
    stat.S_IFSOCK: "a socket",
}


def regular_file(path: Path) -> tuple[int, int]:
    """Open ``path`` for reading: ``(file descriptor, size)`` of a regular file (the caller closes it).

    A FIFO, a device, a socket or a folder is refused without waiting for a writer; a link the
    caller named is followed to what it names, which must be a regular file itself.

    Raises:
        DatasetPathError: not a regular file, or larger than :data:`MAX_EPISODE_BYTES`.
        OSError: it cannot be opened.
    """
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = _KINDS.get(stat.S_IFMT(st.st_mode), "not a regular file")
            raise DatasetPathError(path, f"is {kind}, not an episode file")
        if st.st_size > MAX_EPISODE_BYTES:
            raise DatasetPathError(
                path,
                f"is {st.st_size / 2**30:,.1f} GB, beyond the {MAX_EPISODE_BYTES >> 30} GB an episode of the "
                "world's limits can take",
            )
        os.set_blocking(fd, True)
        return fd, st.st_size
    except BaseException:
        os.close(fd)
        raise


def dataset_entries(folder: Path) -> Iterator[tuple[Path, str]]:
    """Every entry under ``folder``, never following a link: ``(path, kind)`` with kind ``file``
    (a regular file), ``link`` (a symbolic link, not followed) or ``other`` (FIFO, device, …);
    folders are walked, in name order, those whose name starts with ``.`` (ours) skipped."""
    try:
        entries = sorted(os.scandir(folder), key=lambda e: e.name)
    except (FileNotFoundError, NotADirectoryError):
        return
    for entry in entries:
        path = Path(entry.path)
        if entry.is_symlink():
            yield path, "link"
        elif entry.is_dir(follow_symlinks=False):
            if not entry.name.startswith("."):
                yield from dataset_entries(path)
        elif entry.is_file(follow_symlinks=False):
            yield path, "file"
        else:
            yield path, "other"
