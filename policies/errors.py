"""The project's error root, and the errors raised by :mod:`policies`.

:class:`GroundhogError` is the base of every error any Groundhog package raises on purpose
(``record``, ``replay``, ``analyze`` derive theirs from it). It lives here, in the lowest layer,
because every other package imports :mod:`policies` and none may be imported by it. The command
line catches it in one place and prints its message as one line.
"""

from __future__ import annotations

__all__ = ["GroundhogError", "ModelError", "PolicyCheckError", "PolicyError"]


class GroundhogError(Exception):
    """Base class of every error raised by a Groundhog package; its message is meant for the user."""


class PolicyError(GroundhogError):
    """Base class of every error raised by :mod:`policies`."""


class ModelError(PolicyError, ValueError):
    """A model is invalid: a probability table that does not sum to 1, a shape that does not fit."""


class PolicyCheckError(PolicyError):
    """A decision-maker does not honour its interface (raised by :func:`policies.checks.check_policy`)."""
