"""Errors raised by :mod:`replay`."""

from __future__ import annotations

__all__ = ["ReplayError"]


class ReplayError(Exception):
    """Base class of every error raised by :mod:`replay`."""
