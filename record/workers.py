"""How Groundhog starts worker processes: forked on Linux, spawned elsewhere.

A forked worker starts at once, shares the parent's loaded modules and compiled code (the trial
loops, the ``/step`` parser: LLVM loaded once), and never re-runs the caller's ``__main__`` — so a
plain script, a script read from stdin, a notebook or the REPL can validate, convert, verify or
record in parallel without an ``if __name__ == "__main__"`` guard (a spawned worker re-imports an
unguarded script and fails). Workers only read and write episode files and tables; none touches
the thread pools of polars or DuckDB a parent may hold. On macOS and Windows fork is unsafe or
absent: workers are spawned, and a script there needs the guard.
"""

from __future__ import annotations

import sys
from multiprocessing import get_context
from multiprocessing.context import ForkContext, SpawnContext

__all__ = ["FORK", "worker_context"]

#: Whether workers are forked on this platform.
FORK = sys.platform.startswith("linux")


def worker_context() -> ForkContext | SpawnContext:
    """The multiprocessing context every Groundhog pool and process uses (see the module)."""
    return get_context("fork") if FORK else get_context("spawn")
