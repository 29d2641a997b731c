"""groundhog — record, replay and analyse robot decision-making trials under ambiguity.

Every dissertation experiment is a study file (TOML) in data/studies; a study's episodes (one MCAP
file per trial) and everything derived from them go under OUT/<study name>/.

Examples:

    groundhog demo                                    # small default study, tables and plots
    groundhog studies                                 # the bundled studies
    groundhog record single-fsm-vs-mdp --trials 1000  # record (resumable; Ctrl-C is safe)
    groundhog analyze single-fsm-vs-mdp               # percent-change tables, CSV, figures
    groundhog datasets validate out/                  # strict check of every episode
    groundhog datasets ls out/ --where "U_mean > 0"   # the catalog of every episode
    groundhog analyze gd-recursive --report           # + a self-contained HTML resilience report
    groundhog reproduce --trials 100                  # every bundled study, with an index
    groundhog bench                                   # speed figures for BENCHMARKS.md
"""

from __future__ import annotations

import argparse
import errno
import os
import sys
import traceback
import warnings
from collections.abc import Sequence
from typing import Any, NoReturn, TextIO

from policies.errors import GroundhogError, GroundhogWarning
from record.version import __version__

from . import dataset_commands, pomdp_commands, replay_commands, study_commands
from .verbs import Verb, one_line, warn

__all__ = ["GROUPS", "VERBS", "build_parser", "main"]

#: Every verb of the command, in the order of ``--help``: the words that name it → a public function.
VERBS: tuple[Verb, ...] = (
    *study_commands.VERBS[:2],  # record, analyze
    *dataset_commands.VERBS,
    *replay_commands.VERBS,
    *pomdp_commands.VERBS,
    *study_commands.VERBS[2:],  # reproduce, studies, demo, bench
)

#: The verbs that take a second word, and their one-line help.
GROUPS = {
    "datasets": "dataset tools (validate, ls, info, split, merge, import-ros2, import-npz)",
    "replay": "render, play back and re-simulate (verify) episodes",
    "pomdp": "solve and simulate models in Cassandra's .pomdp format",
}


class _Defaults(argparse.ArgumentDefaultsHelpFormatter):
    """Defaults in ``--help``, except where there is none or the help already says it."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if action.default is None or "(default" in text:
            return text
        return super()._get_help_string(action)


class _Parser(argparse.ArgumentParser):
    """argparse, with a usage error as one line that says where the help is."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {one_line(message)} (see `{self.prog} --help`)\n")


def build_parser() -> argparse.ArgumentParser:
    """The ``groundhog`` argument parser, built from :data:`VERBS`."""
    parser = _Parser(prog="groundhog", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"groundhog {__version__}")
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    groups: dict[str, Any] = {}
    for verb in VERBS:
        first = verb.path[0]
        if len(verb.path) == 1:
            target = sub
        else:
            if first not in groups:
                g = sub.add_parser(first, help=GROUPS[first], description=GROUPS[first].capitalize() + ".")
                groups[first] = g.add_subparsers(dest=f"{first}_command", required=True, metavar="VERB")
            target = groups[first]
        formatter = _Defaults if verb.defaults else argparse.HelpFormatter
        p = target.add_parser(verb.path[-1], help=verb.help, description=verb.description, formatter_class=formatter)
        verb.arguments(p)
        p.set_defaults(run=verb.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command ``argv`` (default: ``sys.argv``); return the exit code (docs/cli.md)."""
    args = build_parser().parse_args(argv)
    with warnings.catch_warnings():
        warnings.showwarning = _show_warning
        return _run(args)


#: API parameters the command line spells otherwise than ``--<name with dashes>`` (positional
#: arguments by their metavar).
_SPELLINGS = {"speed": "--rate", "root": "ROOT", "study": "STUDY", "episode": "EPISODE", "policies": "--policy"}


def option_name(name: str) -> str:
    """How the command line spells the API parameter ``name`` in a message (``trials`` → ``--trials``)."""
    return _SPELLINGS.get(name, "--" + name.replace("_", "-"))


def _show_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: TextIO | None = None,
    line: str | None = None,
) -> None:
    """A warning as one line for the user (``--debug`` has the tracebacks; the source line is noise)."""
    warn(message.spelled(option_name) if isinstance(message, GroundhogWarning) else str(message), file)


def _run(args: argparse.Namespace) -> int:
    try:
        return int(args.run(args))
    except GroundhogError as exc:
        if args.debug:
            traceback.print_exc()
        print(f"groundhog: error: {one_line(exc.spelled(option_name))}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # `groundhog datasets validate … | head`: the reader has had enough
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # no second error when Python flushes stdout at exit
        return 141
    except (ConnectionError, TimeoutError) as exc:  # a service (a Ray cluster, an object store), not a file
        if args.debug:
            traceback.print_exc()
        detail = one_line(str(exc) or type(exc).__name__)[:500]
        print(f"groundhog: error: a service refused or could not be reached: {detail}", file=sys.stderr)
        return 4
    except OSError as exc:
        if args.debug:
            traceback.print_exc()
        print(f"groundhog: error: {one_line(os_error_message(exc, where=_output_of(args)))}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print("groundhog: interrupted", file=sys.stderr)
        return 130


def _output_of(args: argparse.Namespace) -> str | None:
    """The folder a command writes into, to name when a library's error does not say which file failed."""
    for name in ("out", "root"):
        value = getattr(args, name, None)
        if value is not None:
            return str(value)
    return None


def os_error_message(exc: OSError, *, where: str | None = None) -> str:
    """One line for a failure of the file system the user can cause and fix: what, where, what to do.

    ``where`` names the place when the error does not (pyarrow and DuckDB report errno but no path).
    """
    filename = exc.filename if exc.filename is not None else (f"writing under {where}" if where else "a file")
    if exc.errno == errno.EEXIST and exc.filename is not None and os.path.isfile(exc.filename):
        return f"{exc.filename}: is a file, not a folder: choose another --out"
    fixes = {
        errno.ENOSPC: "no space left on its device: free some space or choose another --out; every episode "
        "committed so far is intact and a new run resumes where it stopped",
        errno.EDQUOT: "disk quota exceeded: free some space or choose another --out",
        errno.EROFS: "the file system is read-only: choose another --out",
        errno.EACCES: "permission denied: choose a folder you can write (--out) or fix its permissions",
        errno.EPERM: "operation not permitted: choose a folder you can write (--out)",
        errno.ENOTDIR: "a part of this path is a file, not a folder: choose another --out",
        errno.EISDIR: "this is a folder, where a file was expected",
        errno.EEXIST: "already exists (and is not what was expected there): choose another --out",
        errno.ENAMETOOLONG: "the path is too long for the file system",
        errno.ENOENT: "no such file or folder",
    }
    fix = fixes.get(exc.errno or 0, exc.strerror or str(exc))
    return f"{filename}: {fix}"


if __name__ == "__main__":
    raise SystemExit(main())
