"""Errors raised by :mod:`policies`: invalid models handed to a solver or a decision-maker."""

from __future__ import annotations

__all__ = ["ModelError", "PolicyError"]


class PolicyError(Exception):
    """Base class of every error raised by :mod:`policies`."""


class ModelError(PolicyError, ValueError):
    """A model is invalid: a probability table that does not sum to 1, a shape that does not fit."""
