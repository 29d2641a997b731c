"""The shape of a command-line verb, shared by the command modules and :mod:`groundhog.cli`."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

__all__ = ["DEFAULT_OUT", "Verb", "add_out", "add_study", "one_line", "say"]

DEFAULT_OUT = Path("out")


def one_line(text: str) -> str:
    """``text`` with every control character (newline, escape, NUL, …) written as a Python escape, so
    that a name from a dataset can neither break a message into several lines nor drive the terminal."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def say(text: str) -> None:
    """Print one line to stdout that may hold text from a dataset (see :func:`one_line`)."""
    print(one_line(text))


@dataclass(frozen=True)
class Verb:
    """One verb of the ``groundhog`` command.

    Attributes:
        path: the words that name it (``("record",)``, ``("datasets", "ls")``).
        help: one line for the list of verbs; ``description`` the paragraph of its ``--help``.
        arguments: adds the verb's arguments to its parser.
        run: does the work with the parsed arguments (calling the public API) and returns the
            exit code.
        defaults: show argument defaults in ``--help``.
    """

    path: tuple[str, ...]
    help: str
    description: str
    arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]
    defaults: bool = False


def add_study(p: argparse.ArgumentParser) -> None:
    p.add_argument("study", help="a study file (.toml) or the name of a bundled study (see `groundhog studies`)")
    add_out(p, "output root; the study goes to OUT/<study> (default: out)")


def add_out(p: argparse.ArgumentParser, help: str = "output root (default: out)") -> None:
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help=help)
