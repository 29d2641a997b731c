"""What the trials of one process share: solved policies and the decision-makers built from them."""

from __future__ import annotations

from collections.abc import Callable, Hashable
from pathlib import Path
from typing import Any, TypeVar

from .policy_cache import PolicyCache

__all__ = ["Resources"]

T = TypeVar("T")


class Resources:
    """A process's solved-policy cache and its memo of built objects.

    Building a decision-maker from a 32000-state policy, or opening the episodes a Groundhog Day
    arm replays, costs more than a trial; a process does it once per key and every later trial of
    the arm reuses it (decision-makers are ``reset`` at the start of every trial).

    Args:
        cache: the solved-policy cache (default: :class:`PolicyCache` at its default place).
    """

    def __init__(self, cache: PolicyCache | None = None) -> None:
        self.policies = cache if cache is not None else PolicyCache()
        self._built: dict[Hashable, Any] = {}

    @classmethod
    def at(cls, cache_dir: Path | str | None) -> Resources:
        """Resources whose policy cache is ``cache_dir`` (None: the default place)."""
        return cls(PolicyCache(Path(cache_dir) if cache_dir is not None else None))

    def built(self, key: Hashable, build: Callable[[], T]) -> T:
        """The object built for ``key`` in this process (built now if it was not yet)."""
        try:
            value: T = self._built[key]
            return value
        except KeyError:
            value = self._built[key] = build()
            return value
