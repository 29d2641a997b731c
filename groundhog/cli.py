"""groundhog — record, replay and analyse robot decision-making trials under ambiguity.

Every dissertation experiment is a study file (TOML) in data/studies; a study's episodes (one MCAP
file per trial) and everything derived from them go under OUT/<study name>/.

Examples:

    groundhog demo                                    # small default study, tables and plots
    groundhog studies                                 # the bundled studies
    groundhog record single-fsm-vs-mdp --trials 1000  # record (resumable; Ctrl-C is safe)
    groundhog analyze single-fsm-vs-mdp               # percent-change tables, CSV, figures
    groundhog datasets validate out/                  # strict check of every episode
    groundhog bench                                   # speed figures for BENCHMARKS.md
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from analyze.errors import AnalyzeError
from record.errors import RecordError
from record.version import __version__
from replay.errors import ReplayError

__all__ = ["main"]

DEFAULT_OUT = Path("out")


def _add_study(p: argparse.ArgumentParser) -> None:
    p.add_argument("study", help="a study file (.toml) or the name of a bundled study (see `groundhog studies`)")
    p.add_argument(
        "--out",
        type=Path,
        default=DEFAULT_OUT,
        help="output root; the study goes to OUT/<study> (default: out)",
    )


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="groundhog", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--version", action="version", version=f"groundhog {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser(
        "record",
        help="record the trials of a study as episode files",
        description="Record every trial of a study as one MCAP episode under OUT/<study>/episodes/<arm>/. "
        "Resumable: valid episodes are skipped and unfinished ones redone; Ctrl-C keeps every finished episode.",
    )
    _add_study(p)
    p.add_argument("--trials", type=int, help="trials per arm (default: the study's `trials`)")
    p.add_argument("--arms", nargs="+", metavar="ARM", help="arms (or groups, or columns) to record; default: all")
    p.add_argument("--seed", type=int, help="root seed (default: the study's `seed`)")
    p.add_argument("--workers", type=int, help="worker processes (default: one per core)")
    p.add_argument("--shard", metavar="i/N", help="record only the trials with trial %% N == i (for job arrays)")
    p.add_argument("--force", action="store_true", help="overwrite episodes recorded with another seed or scenario")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--foxglove",
        action="store_true",
        help="also record foxglove.Grid and foxglove.SceneUpdate topics (open the episode in Foxglove)",
    )

    p = sub.add_parser(
        "analyze",
        help="tables, statistics and figures of a recorded study",
        description="Convert a study's episodes to Parquet tables (cached), compute per-arm statistics and "
        "the percent-change table of every comparison, and draw eCDF and box plots. Reads episode files only.",
    )
    _add_study(p)
    p.add_argument("--trials", type=int, help="trials expected per arm, for the missing-trial report")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")

    p = sub.add_parser("datasets", help="dataset tools (validate)")
    dsub = p.add_subparsers(dest="datasets_command", required=True, metavar="VERB")
    v = dsub.add_parser(
        "validate",
        help="strictly validate episode files",
        description="Check every episode: structure, CRCs, every message against its schema, the episode and "
        "summary records, contiguous steps and consistent agents. Prints one line per bad file; exits 1 if any.",
    )
    v.add_argument("paths", nargs="+", type=Path, metavar="PATH", help="episode files or directories")
    v.add_argument(
        "--salvage",
        action="store_true",
        help="rewrite recoverable .partial files into complete episodes marked salvaged",
    )
    v.add_argument("--quiet", action="store_true", help="print only bad files and the total")

    p = sub.add_parser("replay", help="pictures and animations of an episode")
    rsub = p.add_subparsers(dest="replay_command", required=True, metavar="VERB")
    r = rsub.add_parser(
        "render",
        help="draw an episode (PNG: one step; GIF or MP4: the whole trial)",
        description="Draw an episode in the dissertation's colours: real robots red/blue/purple by heading (grey "
        "when dead), virtual ones light, food green by heading, home and obstacles black.",
    )
    r.add_argument("episode", type=Path, help="an episode file (.mcap)")
    r.add_argument("--out", type=Path, required=True, help="output file: .png, .gif or .mp4 (mp4 needs ffmpeg)")
    r.add_argument("--step", type=int, help="the step to draw for .png (default: the last)")
    r.add_argument("--fps", type=float, default=8.0, help="frames per second of an animation (default: 8)")
    r.add_argument("--every", type=int, default=1, help="draw every N-th step of an animation (default: 1)")
    r.add_argument("--scale", type=int, default=16, help="pixels per cell in a GIF (default: 16)")

    pl = rsub.add_parser(
        "play",
        help="print an episode's messages in time order as JSON lines",
        description="Stream the messages of an episode to stdout, one JSON object per line "
        '({"topic", "log_time", "message"}), at --rate times simulated speed (0: as fast as possible).',
    )
    pl.add_argument("episode", type=Path, help="an episode file (.mcap)")
    pl.add_argument("--rate", type=float, default=0.0, help="speed: 1 = one step per second; 0 = no waiting (default)")
    pl.add_argument("--from", dest="start", type=int, help="first step to play")
    pl.add_argument("--to", dest="end", type=int, help="last step to play (inclusive)")
    pl.add_argument("--topics", nargs="+", metavar="TOPIC", help="only these topics (e.g. /step /events)")
    ve = rsub.add_parser(
        "verify",
        help="re-simulate episodes from their stored scenario and seed and compare every step",
        description="The determinism check for data you received: re-run each episode from its scenario.toml, map "
        "and seed (and the episodes it replayed) and report the first differing step and field. Exit 1 if any differs.",
    )
    ve.add_argument("paths", nargs="+", type=Path, metavar="EPISODE", help="episode files or directories")

    p = sub.add_parser("studies", help="list the bundled studies")

    p = sub.add_parser(
        "demo",
        help="record and analyse the two single-robot studies at a reduced trial count",
        description="Record single-fsm-vs-mdp and single-mmmdp-voting with a few trials per arm, analyse them, "
        "and print where the tables and figures are.",
    )
    p.add_argument("--out", type=Path, default=Path("groundhog-demo"), help="output root (default: groundhog-demo)")
    p.add_argument("--trials", type=int, default=100, help="trials per arm (default: 100)")
    p.add_argument("--workers", type=int, help="worker processes (default: one per core)")

    p = sub.add_parser(
        "bench",
        help="measure solver, recording and conversion speed",
        description="Print the speed figures recorded in BENCHMARKS.md, each with its ratio to the reference "
        "the issue names, medians over repeats, and peak memory.",
    )
    p.add_argument(
        "what", nargs="*", metavar="vi|record|export|swarm|replay|all", help="what to measure (default: all)"
    )
    p.add_argument("--trials", type=int, default=500, help="trials per measurement (default: 500)")
    p.add_argument("--repeat", type=int, default=3, help="repeats; medians are reported (default: 3)")
    p.add_argument("--workers", type=int, help="also measure a pool of this many workers (default: cores)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "record":
            return _record(args)
        if args.command == "analyze":
            return _analyze(args)
        if args.command == "datasets":
            return _validate(args)
        if args.command == "replay" and args.replay_command == "play":
            from replay.playback import play_json_lines

            play_json_lines(args.episode, sys.stdout.write, rate=args.rate, start=args.start, end=args.end,
                            topics=args.topics)  # fmt: skip
            return 0
        if args.command == "replay" and args.replay_command == "verify":
            return _verify(args)
        if args.command == "replay":
            from replay.render import render_episode

            out = render_episode(args.episode, args.out, step=args.step, scale=args.scale, fps=args.fps,
                                 every=args.every)  # fmt: skip
            print(f"wrote {out}")
            return 0
        if args.command == "studies":
            return _studies()
        if args.command == "demo":
            from .demo import run_demo

            run_demo(out=args.out, trials=args.trials, workers=args.workers)
            return 0
        if args.command == "bench":
            from .bench import run_benchmarks

            unknown = sorted(set(args.what) - {"vi", "record", "export", "swarm", "replay", "all"})
            if unknown:
                print(
                    f"groundhog: error: unknown benchmark {', '.join(unknown)}; "
                    "expected vi, record, export, swarm, replay or all",
                    file=sys.stderr,
                )
                return 2
            run_benchmarks(args.what or ["all"], trials=args.trials, repeat=args.repeat, workers=args.workers)
            return 0
    except (RecordError, AnalyzeError, ReplayError) as exc:
        print(f"groundhog: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("groundhog: interrupted", file=sys.stderr)
        return 130
    return 2


def _load(study: str):
    from record.resources import resolve_study
    from record.study import load_study

    return load_study(resolve_study(study))


def _record(args: argparse.Namespace) -> int:
    from record.runner import parse_shard
    from replay.groundhog_day import record_study

    study = _load(args.study)
    report = record_study(
        study,
        out=args.out,
        trials=args.trials,
        arms=args.arms,
        seed=args.seed,
        workers=args.workers,
        shard=parse_shard(args.shard) if args.shard else None,
        progress=not args.no_progress,
        force=args.force,
        foxglove=args.foxglove,
    )
    line = (
        f"{report.study}: {report.recorded} recorded, {report.skipped} already present"
        + (f", {report.training} training episodes recorded" if report.training else "")
        + (f", {report.redone} redone" if report.redone else "")
        + f" in {report.seconds:.1f} s → {report.out / 'episodes'}"
    )
    print(line)
    if report.interrupted:
        print(
            "interrupted: every finished episode is intact; run the same command again to resume",
            file=sys.stderr,
        )
        return 130
    return 0


def _analyze(args: argparse.Namespace) -> int:
    from analyze.study import analyze_study

    study = _load(args.study)
    result = analyze_study(study, out=args.out, trials=args.trials, figures=not args.no_figures)
    for arm, missing in result.missing.items():
        exp = result.arms[arm]
        if missing or exp.incomplete or exp.invalid:
            print(
                f"warning: arm {arm}: {exp.episodes} episodes, {missing} expected trials missing, "
                f"{len(exp.incomplete)} incomplete, {len(exp.invalid)} invalid",
                file=sys.stderr,
            )
    print(f"{study.name}: {sum(e.episodes for e in result.arms.values())} episodes analysed in {result.seconds:.1f} s")
    print(f"  tables:  {result.reports / 'percent_change.md'}")
    print(f"           {result.reports / 'percent_change.csv'}")
    print(f"           {result.reports / 'statistics.md'}")
    if not args.no_figures:
        print(f"  figures: {result.reports / 'figures'}")
    return 0


def _iter_episode_files(paths: Sequence[Path]):
    for p in paths:
        if p.is_dir():
            yield from sorted(q for q in p.rglob("*") if q.name.endswith((".mcap", ".mcap.partial")))
        else:
            yield p


def _validate(args: argparse.Namespace) -> int:
    from record.errors import EpisodeError
    from record.reader import check_episode, salvage_episode
    from record.salvage import salvage_to_episode

    good = bad = 0
    for path in _iter_episode_files(args.paths):
        if not path.exists():
            print(f"{path}: no such file")
            bad += 1
            continue
        if path.name.endswith(".partial"):
            try:
                if args.salvage:
                    out, s = salvage_to_episode(path)
                    print(f"{path}: incomplete; salvaged {s.steps} complete steps into {out}")
                else:
                    s = salvage_episode(path)
                    print(
                        f"{path}: incomplete (unfinished recording); {s.steps} complete steps recoverable "
                        "with --salvage"
                    )
            except (EpisodeError, FileExistsError) as exc:
                print(f"{path}: incomplete and not recoverable: {exc}")
            bad += 1
            continue
        try:
            check_episode(path)
        except EpisodeError as exc:
            print(str(exc))
            bad += 1
            continue
        good += 1
        if not args.quiet:
            print(f"{path}: ok")
    print(f"{good} valid, {bad} invalid or incomplete")
    return 1 if bad else 0


def _verify(args: argparse.Namespace) -> int:
    from record.errors import EpisodeError
    from replay.verify import verify_episode

    good = bad = 0
    for path in _iter_episode_files(args.paths):
        if path.name.endswith(".partial"):
            continue
        try:
            result = verify_episode(path)
        except (EpisodeError, ReplayError) as exc:
            print(f"{path}: cannot verify: {exc}")
            bad += 1
            continue
        if result.ok:
            good += 1
            print(f"{path}: ok ({result.steps} steps re-simulated identically)")
        else:
            bad += 1
            print(f"{path}: DIFFERS at {result.difference}")
    print(f"{good} reproduced, {bad} differ or cannot be verified")
    return 1 if bad else 0


def _studies() -> int:
    from record.resources import data_dir
    from record.study import load_study

    for path in sorted((data_dir() / "studies").glob("*.toml")):
        study = load_study(path)
        print(f"{study.name:32s} {study.reproduces:14s} {len(study.arms):3d} arms  {study.title}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
