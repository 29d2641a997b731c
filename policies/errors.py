"""The project's error and warning roots, and the errors raised by :mod:`policies`.

:class:`GroundhogError` is the base of every error any Groundhog package raises on purpose
(``record``, ``replay``, ``analyze`` derive theirs from it), :class:`GroundhogWarning` of every
warning. They live here, in the lowest layer, because every other package imports :mod:`policies`
and none may be imported by it. The command line catches errors in one place and prints each
message as one line.

A message that names one of the caller's parameters names it with :func:`parameter`: the library
is called from Python and from the command line, and each spells the same parameter its own way.
``str(error)`` spells it as the Python API does (`` `trials` ``); the command line passes its own
spelling to :meth:`GroundhogError.spelled` (``--trials``).
"""

from __future__ import annotations

import re
from collections.abc import Callable

__all__ = [
    "GroundhogError",
    "GroundhogWarning",
    "ModelError",
    "PolicyCheckError",
    "PolicyError",
    "one_line",
    "parameter",
    "spell_parameters",
]

# A parameter inside a message: its name between two private-use characters, which no message
# text of ours uses (a name from a dataset that holds them is only mis-spelled, never harmful).
_OPEN, _CLOSE = "\ue000", "\ue001"
_PARAMETER = re.compile(f"{_OPEN}([A-Za-z_][A-Za-z0-9_]*){_CLOSE}")


def parameter(name: str) -> str:
    """The API parameter ``name`` (``trials``, ``shard``, ``where``) as it goes into an error or
    warning message, to be spelled by whoever shows the message (see the module)."""
    if not name.isidentifier():
        raise ValueError(f"not a parameter name: {name!r}")
    return f"{_OPEN}{name}{_CLOSE}"


def _python(name: str) -> str:
    return f"`{name}`"


def spell_parameters(text: str, spell: Callable[[str], str] = _python) -> str:
    """``text`` with every :func:`parameter` written as ``spell(name)`` (default: `` `name` ``)."""
    return _PARAMETER.sub(lambda m: spell(m.group(1)), text)


def one_line(text: str) -> str:
    """``text`` with every control character (newline, escape, NUL, …) written as a Python escape, so
    that text from a dataset or a network client can neither break a message into several lines nor
    drive the terminal."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


class GroundhogError(Exception):
    """Base class of every error raised by a Groundhog package; its message is meant for the user."""

    def __str__(self) -> str:
        return spell_parameters(super().__str__())

    def spelled(self, spell: Callable[[str], str]) -> str:
        """The message with its parameters spelled by ``spell`` (the command line: as its options)."""
        return spell_parameters(super().__str__(), spell)


class GroundhogWarning(UserWarning):
    """Base class of every warning a Groundhog package issues; its message is meant for the user."""

    def __str__(self) -> str:
        return spell_parameters(super().__str__())

    def spelled(self, spell: Callable[[str], str]) -> str:
        """The message with its parameters spelled by ``spell`` (the command line: as its options)."""
        return spell_parameters(super().__str__(), spell)


class PolicyError(GroundhogError):
    """Base class of every error raised by :mod:`policies`."""


class ModelError(PolicyError, ValueError):
    """A model is invalid: a probability table that does not sum to 1, a shape that does not fit."""


class PolicyCheckError(PolicyError):
    """A decision-maker does not honour its interface (raised by :func:`policies.checks.check_policy`)."""
