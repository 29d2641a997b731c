"""Errors raised by :mod:`analyze`."""

from __future__ import annotations

from policies.errors import GroundhogError

__all__ = ["AnalyzeError", "NoEpisodesError"]


class AnalyzeError(GroundhogError):
    """Base class of every error raised by :mod:`analyze`."""


class NoEpisodesError(AnalyzeError):
    """An arm to analyse has no complete episode."""
