"""Errors raised by :mod:`replay`."""

from __future__ import annotations

from policies.errors import GroundhogError

__all__ = ["ReplayError"]


class ReplayError(GroundhogError):
    """Base class of every error raised by :mod:`replay`."""
