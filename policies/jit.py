"""The one way Groundhog compiles a function: ``numba.njit`` with the compiled code cached on disk.

Compiled rules are ordinary Python functions over numbers and arrays; :func:`njit` compiles one
the first time it is called and caches the machine code beside the source (``__pycache__``) or,
where that folder is read-only (an installed package), in the user's cache folder
(``~/.cache/numba``, or ``NUMBA_CACHE_DIR``). ``NUMBA_DISABLE_JIT=1`` runs every rule as plain
Python, slowly and with the same results, for debugging.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba

__all__ = ["njit"]

F = TypeVar("F", bound=Callable[..., Any])


def njit(function: F) -> F:
    """``function`` compiled in nopython mode, cached on disk."""
    return cast(F, numba.njit(cache=True)(function))
