"""Pause Python's cyclic garbage collector around allocation-heavy loops.

Recording and converting episodes allocate millions of small, acyclic objects (messages,
tuples); the cyclic collector then spends most of the time re-scanning them, up to 5× the cost of
the work itself. Nothing in those loops forms reference cycles, so reference counting frees
everything and the collector can wait until the loop is done.
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["paused_gc"]


@contextmanager
def paused_gc() -> Iterator[None]:
    """Disable the cyclic collector inside the block (re-enabled after, if it was on)."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()
