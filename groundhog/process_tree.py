"""The memory of a command and every process it starts, sampled from ``/proc`` (Linux).

``ru_maxrss`` (what ``/usr/bin/time`` prints) is the peak of the single largest process; a run with
worker processes needs the peak of their *sum*. Summing resident sets would count every page a
forked worker shares with its parent once per process, so the sum is taken over the proportional
set size (PSS: a shared page split among the processes sharing it), which adds up to the memory
the tree really holds; the largest process is reported by its resident set. :class:`TreeMemory`
samples a process and all its descendants a few times a second and keeps both peaks.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

__all__ = ["TreeMemory", "tree_rss_bytes"]

_PAGE = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096


def _children() -> dict[int, list[int]]:
    kids: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        ppid = int(stat.rpartition(")")[2].split()[1])
        kids.setdefault(ppid, []).append(int(entry.name))
    return kids


def _rss(pid: int) -> int:
    try:
        return int((Path("/proc") / str(pid) / "statm").read_text().split()[1]) * _PAGE
    except (OSError, IndexError, ValueError):
        return 0


def _pss(pid: int) -> int:
    """Proportional set size in bytes (the resident set where the kernel does not report it)."""
    try:
        for line in (Path("/proc") / str(pid) / "smaps_rollup").read_text().splitlines():
            if line.startswith("Pss:"):
                return int(line.split()[1]) * 1024
    except (OSError, IndexError, ValueError):
        pass
    return _rss(pid)


def tree_rss_bytes(root: int) -> tuple[int, int]:
    """(sum of PSS, largest resident set) of ``root`` and its descendants now, in bytes."""
    kids = _children()
    todo, total, largest = [root], 0, 0
    while todo:
        pid = todo.pop()
        total += _pss(pid)
        largest = max(largest, _rss(pid))
        todo.extend(kids.get(pid, ()))
    return total, largest


class TreeMemory:
    """Sample the tree under ``pid`` every ``interval`` seconds until :meth:`stop`."""

    def __init__(self, pid: int, *, interval: float = 0.25) -> None:
        self.pid, self.interval = pid, interval
        self.peak_sum = 0
        self.peak_process = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="tree-memory", daemon=True)

    def __enter__(self) -> TreeMemory:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _run(self) -> None:
        while not self._stop.is_set():
            total, largest = tree_rss_bytes(self.pid)
            self.peak_sum = max(self.peak_sum, total)
            self.peak_process = max(self.peak_process, largest)
            self._stop.wait(self.interval)

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
