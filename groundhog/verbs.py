"""The shape of a command-line verb, shared by the command modules and :mod:`groundhog.cli`."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

__all__ = ["DEFAULT_OUT", "Verb", "add_out", "add_study"]

DEFAULT_OUT = Path("out")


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
