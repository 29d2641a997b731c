"""The shape of a command-line verb, shared by the command modules and :mod:`groundhog.cli`."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from policies.errors import one_line

__all__ = [
    "DEFAULT_OUT",
    "Verb",
    "add_json",
    "add_out",
    "add_study",
    "bounded",
    "emit",
    "note",
    "one_line",
    "say",
    "warn",
]

DEFAULT_OUT = Path("out")


def bounded(low: float, high: float | None = None, *, kind: type = int) -> Callable[[str], Any]:
    """An argparse ``type``: a number of ``kind`` in ``[low, high]``, refused with the range otherwise."""
    span = f"at least {low}" if high is None else f"between {low} and {high}"

    def parse(text: str) -> Any:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected {'an integer' if kind is int else 'a number'} {span}, got {text!r}"
            ) from None
        if value != value or value < low or (high is not None and value > high):  # value != value: NaN
            raise argparse.ArgumentTypeError(f"expected {span}, got {text}")
        return value

    parse.__name__ = kind.__name__  # argparse names the type in its messages
    return parse


def say(text: str) -> None:
    """Print one line to stdout that may hold text from a dataset (see :func:`one_line`)."""
    print(one_line(text))


def warn(text: str, file: TextIO | None = None) -> None:
    """One line on stderr (or ``file``): ``groundhog: warning: …`` (something the user should act on
    or know is missing)."""
    print(f"groundhog: warning: {one_line(text)}", file=file or sys.stderr, flush=True)


def note(text: str) -> None:
    """One line on stderr: ``groundhog: note: …`` (how a command went about its work; nothing is wrong)."""
    print(f"groundhog: note: {one_line(text)}", file=sys.stderr, flush=True)


def add_json(p: argparse.ArgumentParser) -> None:
    """The ``--json`` switch of the verbs whose output a program may read."""
    p.add_argument("--json", action="store_true", help="one JSON object per line instead of text, for programs")


def emit(obj: dict[str, Any]) -> None:
    """Print ``obj`` as one line of JSON (control characters escaped by the encoder)."""
    print(json.dumps(obj, ensure_ascii=False, default=str))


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


def add_policies(p: argparse.ArgumentParser, purpose: str) -> None:
    p.add_argument(
        "--policy",
        action="append",
        default=[],
        type=_policy_option,
        metavar="ARM=MODULE:FACTORY",
        help=f"the code of an arm's external decision-maker ({purpose}): ARM is an arm, a group or the name the "
        "study declares; MODULE:FACTORY an importable factory(observation_space, action_space, seed) -> agent "
        "with agent.act(obs) (docs/envs.md). Repeat for several arms. Only this option makes Groundhog import "
        "code: a study file or dataset never does",
    )


def _policy_option(value: str) -> tuple[str, str]:
    key, sep, spec = value.partition("=")
    if not sep or not key or ":" not in spec:
        raise argparse.ArgumentTypeError(f"expected ARM=MODULE:FACTORY, got {value!r}")
    return key, spec


def policies_of(values: list[tuple[str, str]]) -> dict[str, str]:
    """``--policy ARM=MODULE:FACTORY`` options as the API's ``policies`` mapping."""
    out: dict[str, str] = {}
    for key, spec in values:
        if key in out and out[key] != spec:
            print(f"groundhog: error: --policy gives {key!r} two factories", file=sys.stderr)
            raise SystemExit(2)
        out[key] = spec
    return out


def add_out(p: argparse.ArgumentParser, help: str = "output root (default: out)") -> None:
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help=help)
