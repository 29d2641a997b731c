"""The error :mod:`envs` raises on purpose (under the project's root, :class:`GroundhogError`)."""

from __future__ import annotations

from policies.errors import GroundhogError, GroundhogWarning

__all__ = ["EnvError", "EnvWarning"]


class EnvError(GroundhogError, ValueError):
    """An environment was asked for something its study, arm or trial cannot give (an unknown arm,
    an arm of another world, a trial cut short when recording, an action outside its space).

    It is also a :class:`ValueError`, what Gymnasium users catch for a bad argument."""


class EnvWarning(GroundhogWarning):
    """Something an environment ignored (a reset option it does not know)."""
