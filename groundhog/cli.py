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
import sys
import traceback
from collections.abc import Sequence

from policies.errors import GroundhogError
from record.version import __version__

from . import dataset_commands, replay_commands, study_commands
from .verbs import Verb, one_line

__all__ = ["GROUPS", "VERBS", "build_parser", "main"]

#: Every verb of the command, in the order of ``--help``: the words that name it → a public function.
VERBS: tuple[Verb, ...] = (
    *study_commands.VERBS[:2],  # record, analyze
    *dataset_commands.VERBS,
    *replay_commands.VERBS,
    *study_commands.VERBS[2:],  # reproduce, studies, demo, bench
)

#: The verbs that take a second word, and their one-line help.
GROUPS = {
    "datasets": "dataset tools (validate, ls, info, split, merge, import-ros2, import-npz)",
    "replay": "render, play back and re-simulate (verify) episodes",
}


def build_parser() -> argparse.ArgumentParser:
    """The ``groundhog`` argument parser, built from :data:`VERBS`."""
    parser = argparse.ArgumentParser(
        prog="groundhog", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--version", action="version", version=f"groundhog {__version__}")
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    groups: dict[str, argparse._SubParsersAction[argparse.ArgumentParser]] = {}
    for verb in VERBS:
        first = verb.path[0]
        if len(verb.path) == 1:
            target = sub
        else:
            if first not in groups:
                g = sub.add_parser(first, help=GROUPS[first], description=GROUPS[first].capitalize() + ".")
                groups[first] = g.add_subparsers(dest=f"{first}_command", required=True, metavar="VERB")
            target = groups[first]
        formatter = argparse.ArgumentDefaultsHelpFormatter if verb.defaults else argparse.HelpFormatter
        p = target.add_parser(verb.path[-1], help=verb.help, description=verb.description, formatter_class=formatter)
        verb.arguments(p)
        p.set_defaults(run=verb.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command ``argv`` (default: ``sys.argv``); return the exit code (docs/cli.md)."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.run(args))
    except GroundhogError as exc:
        if args.debug:
            traceback.print_exc()
        print(f"groundhog: error: {one_line(str(exc))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("groundhog: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
