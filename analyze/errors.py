"""Errors raised by :mod:`analyze`."""

from __future__ import annotations

__all__ = ["AnalyzeError", "NoEpisodesError"]


class AnalyzeError(Exception):
    """Base class of every error raised by :mod:`analyze`."""


class NoEpisodesError(AnalyzeError):
    """An arm to analyse has no complete episode."""
