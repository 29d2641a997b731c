"""Errors raised by :mod:`record`: bad configuration, bad maps, bad or incomplete episodes.

Every message says what was expected, what was found and where (file, key or topic and time),
so the CLI can print it as it is, without a traceback.
"""

from __future__ import annotations

from policies.errors import GroundhogError, GroundhogWarning

__all__ = [
    "ConfigError",
    "DatasetPathError",
    "EpisodeError",
    "FewerWorkersWarning",
    "ImportSourceError",
    "IncompleteEpisodeError",
    "MapError",
    "PolicyCacheWarning",
    "RecordError",
    "UnsupportedFormatError",
]


class RecordError(GroundhogError):
    """Base class of every error raised by :mod:`record`."""


class ConfigError(RecordError):
    """A study or scenario file is invalid.

    Args:
        path: the file.
        detail: what is wrong, naming the key and the expected type.
    """

    def __init__(self, path: object, detail: str) -> None:
        self.path = str(path)
        self.detail = detail
        super().__init__(f"{self.path}: {detail}")


class DatasetPathError(RecordError):
    """A path inside a dataset is not what Groundhog may write to or read: a symbolic link where it
    writes, a FIFO or device where an episode file should be, a file far beyond any episode's size.

    Args:
        path: the path.
        detail: what it is and why that is refused.
    """

    def __init__(self, path: object, detail: str) -> None:
        self.path = str(path)
        self.detail = detail
        super().__init__(f"{self.path}: {detail}")


class MapError(RecordError):
    """A text map is malformed."""

    def __init__(self, source: object, detail: str) -> None:
        self.source = str(source)
        self.detail = detail
        super().__init__(f"{self.source}: {detail}")


class _LocatedError(RecordError):
    """A defect in a file, optionally at a topic (or array) and a log time."""

    def __init__(
        self,
        path: object,
        detail: str,
        *,
        topic: str | None = None,
        log_time: int | None = None,
    ) -> None:
        self.path = str(path)
        self.detail = detail
        self.topic = topic
        self.log_time = log_time
        where = f"{self._where()}:" if topic is not None else ""
        super().__init__(f"{self.path}:{where} {detail}")

    def _where(self) -> str:
        return f" {self.topic}" + (f" at log_time {self.log_time} ns" if self.log_time is not None else "")


class EpisodeError(_LocatedError):
    """An episode file fails validation.

    Args:
        path: the episode file.
        detail: what is wrong.
        topic: the topic of the offending message, if any.
        log_time: its log time in nanoseconds, if any.
    """

    def _where(self) -> str:
        at = f" at t={self.log_time / 1e9:g} s (log_time {self.log_time})" if self.log_time is not None else ""
        return f" topic {self.topic}{at}"


class ImportSourceError(_LocatedError):
    """A file to import (a ROS 2 bag, a legacy ``.npz``) cannot become episodes.

    Args:
        path: the source file.
        detail: what is wrong.
        topic: the topic (bags) or array key (``.npz``) concerned, if any.
        log_time: the log time in nanoseconds of the offending message, if any.
    """


class IncompleteEpisodeError(EpisodeError):
    """The episode has no ``summary`` record: the trial did not finish (or the file is cut)."""


class UnsupportedFormatError(EpisodeError):
    """The episode (or one of its schemas) has a format version this reader does not read."""


class PolicyCacheWarning(GroundhogWarning):
    """A file of the solved-policy cache was damaged, changed or stale and is being solved again."""


class FewerWorkersWarning(GroundhogWarning):
    """A run records with fewer worker processes than asked, because they would not fit in memory."""
