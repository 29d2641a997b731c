"""The study verbs: ``record``, ``analyze``, ``reproduce``, ``studies``, ``demo``, ``bench``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .verbs import Verb, add_json, add_out, add_policies, add_study, bounded, emit, note, policies_of, warn

__all__ = ["VERBS"]

BENCHMARKS = (
    "vi",
    "record",
    "export",
    "swarm",
    "replay",
    "pomdp",
    "traffic",
    "envs",
    "reproduce",
    "validate",
    "traffic-equivalence",
    "all",
)


def _load(study: str, training_sets: int | None = None):  # -> record.config.Study
    from record.config import load_study, resolve_study

    return load_study(resolve_study(study), training_sets=training_sets)


def _add_training_sets(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--training-sets",
        type=bounded(1),
        metavar="R",  # the study refuses more than it allows
        help="Groundhog Day: evaluate every replaying arm against R independently drawn training sets "
        "(default: the study's `training_sets`, 1 unless it says otherwise)",
    )


def _record_args(p: argparse.ArgumentParser) -> None:
    add_study(p)
    p.add_argument("--trials", type=bounded(1), help="trials per arm (default: the study's `trials`)")
    p.add_argument("--arms", nargs="+", metavar="ARM", help="arms (or groups, or columns) to record; default: all")
    p.add_argument("--seed", type=bounded(0), help="root seed (default: the study's `seed`)")
    _add_training_sets(p)
    p.add_argument("--workers", type=bounded(1, 1024), help="worker processes (default: one per core)")
    p.add_argument("--shard", metavar="i/N", help="record only the trials with trial %% N == i (for job arrays)")
    p.add_argument("--force", action="store_true", help="overwrite episodes recorded with another seed or scenario")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--wait",
        action="store_true",
        help="if another groundhog is recording this study into OUT, wait for it (default: refuse)",
    )
    p.add_argument(
        "--foxglove",
        action="store_true",
        help="also record foxglove.Grid and foxglove.SceneUpdate topics (open the episode in Foxglove)",
    )
    p.add_argument(
        "--engine",
        choices=("local", "ray"),
        default="local",
        help="run trials in local processes (default) or as Ray tasks (RAY_ADDRESS joins a cluster; needs the ray "
        "extra and a shared file system for OUT)",
    )
    add_policies(p, "imported in every worker by name")


def record(args: argparse.Namespace) -> int:
    from record.run import RunOptions, parse_shard, record_study

    study = _load(args.study, args.training_sets)
    report = record_study(
        study,
        out=args.out,
        trials=args.trials,
        arms=args.arms,
        seed=args.seed,
        force=args.force,
        foxglove=args.foxglove,
        policies=policies_of(args.policy),
        run=RunOptions(
            workers=args.workers,
            shard=parse_shard(args.shard) if args.shard else None,
            progress=not args.no_progress,
            engine=args.engine,
            wait=args.wait,
        ),
    )
    line = (
        f"{report.study}: {report.recorded} recorded, {report.skipped} already present"
        + (f" ({report.recovered} finished by an interrupted run, committed now)" if report.recovered else "")
        + (f", {report.training} training episodes recorded" if report.training else "")
        + (f", {report.redone} redone" if report.redone else "")
        + f" in {report.seconds:.1f} s → {report.out / 'episodes'}"
    )
    print(line)
    if args.foxglove and report.skipped:
        note(
            f"the {report.skipped} episodes already present were kept as they are (only episodes recorded now "
            "carry the Foxglove topics); record into another --out to have them all"
        )
    if report.interrupted:
        print("interrupted: every finished episode is intact; run the same command again to resume", file=sys.stderr)
        return 130
    return 0


def _some(items: list[str], limit: int = 6) -> str:
    """A list for one line of a screen: the first few, and how many more."""
    shown = ", ".join(items[:limit])
    return shown if len(items) <= limit else f"{shown} and {len(items) - limit} more"


def _counted(result) -> str:
    """How many trials of each arm were analysed, as they are (not as expected)."""
    per_arm = [len({t for t in e.trials if t < result.expected}) for e in result.arms.values() if e.episodes]
    if not per_arm:
        return "no arm has episodes"
    low, high = min(per_arm), max(per_arm)
    each = f"{low} trials of each" if low == high else f"{low}–{high} trials per arm"
    return f"{each} of {len(per_arm)} arms; {result.expected} expected"


def _warn_missing(result, args: argparse.Namespace) -> None:
    """What is missing, in as few lines as say it: arms not recorded, arms with fewer trials than
    expected (and the --trials that matches what was recorded), incomplete and invalid files."""
    expected = args.trials or result.expected
    absent = [arm for arm, e in result.arms.items() if e.episodes == 0]
    short = {arm: e.episodes for arm, e in result.arms.items() if e.episodes > 0 and result.missing[arm]}
    if absent:
        warn(f"{len(absent)} arm(s) not recorded: {_some(absent)}")
    if short:
        counts = sorted(set(short.values()))
        hint = f"; pass --trials {counts[0]} to analyse the first {counts[0]} of each" if args.trials is None else ""
        warn(
            f"{len(short)} arm(s) hold fewer than the {expected} trials expected "
            f"({_some([f'{a}: {n}' for a, n in short.items()])}){hint}"
        )
    for arm, e in result.arms.items():
        if e.incomplete or e.invalid:
            first = f"; first: {e.invalid[0][0].name}: {e.invalid[0][1]}" if e.invalid else ""
            warn(f"arm {arm}: {len(e.incomplete)} incomplete, {len(e.invalid)} invalid episode file(s) left out{first}")
    unchecked = {arm: e.unverifiable for arm, e in result.arms.items() if e.unverifiable}
    if unchecked:
        warn(
            f"{sum(unchecked.values())} episode(s) analysed are summary-only imports whose numbers no check can "
            f"recompute (the original's results files; {', '.join(f'{a}: {n}' for a, n in unchecked.items())})"
        )


def _analyze_args(p: argparse.ArgumentParser) -> None:
    add_study(p)
    p.add_argument("--trials", type=bounded(1), help="trials expected per arm, for the missing-trial report")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    _add_training_sets(p)
    store = p.add_mutually_exclusive_group()
    store.add_argument(
        "--tables-to",
        metavar="s3://BUCKET/PREFIX",
        help="also copy the study's Parquet tables to an S3-compatible object store (credentials "
        "and endpoint from AWS_ACCESS_KEY_ID, AWS_SECRET_ACCESS_KEY, AWS_REGION, "
        "AWS_ENDPOINT_URL)",
    )
    store.add_argument(
        "--tables-from",
        metavar="s3://BUCKET/PREFIX",
        help="analyse the tables an earlier --tables-to put on the object store instead of the "
        "episodes under OUT (the reports still go to OUT/<study>/reports)",
    )
    p.add_argument(
        "--report",
        action="store_true",
        help="also write the resilience report: reports/report.html (self-contained) and reports/report.tex",
    )


def analyze(args: argparse.Namespace) -> int:
    from analyze import ObjectStore, analyze_study

    study = _load(args.study, args.training_sets)
    source = ObjectStore(args.tables_from) if args.tables_from else None
    target = ObjectStore(args.tables_to) if args.tables_to else None  # a bad URL fails before the work
    if target is not None:
        target.check_reachable()  # and so does a bucket that is not there
    result = analyze_study(
        study,
        out=args.out,
        trials=args.trials,
        figures=not args.no_figures,
        report=args.report,
        progress=True,
        tables_from=source,
    )
    _warn_missing(result, args)
    print(f"{study.name}: {result.used} episodes analysed ({_counted(result)}) in {result.seconds:.1f} s")
    print(f"  tables:  {result.reports / 'percent_change.md'}")
    print(f"           {result.reports / 'percent_change.csv'}")
    print(f"           {result.reports / 'statistics.md'}")
    if not args.no_figures:
        print(f"  figures: {result.reports / 'figures'}")
    if target is not None:
        from record.episode import StudyLayout

        arms = [a for a, e in result.arms.items() if e.episodes]
        written = target.upload(StudyLayout.of(args.out, study.name), arms)
        print(f"  tables → {target.url.rstrip('/')}/{study.name}/tables ({len(arms)} arms, {written / 1e6:.1f} MB)")
    return 0


def _reproduce_args(p: argparse.ArgumentParser) -> None:
    add_out(p)
    p.add_argument("--trials", type=bounded(1), help="trials per arm (default: each study's own)")
    p.add_argument("--only", nargs="+", metavar="TABLE", default=(), help="e.g. 'Table 4.5.2' or gd-recursive")
    p.add_argument("--workers", type=bounded(1, 1024), help="worker processes (default: one per core)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument(
        "--no-report", action="store_true", help="skip each study's resilience report (report.html, report.tex)"
    )
    p.add_argument(
        "--no-overlap",
        action="store_true",
        help="analyse each study in this process right after its recording (default: in a background process "
        "while the next study records, which keeps both cores busy; the files written are the same)",
    )
    _add_training_sets(p)


def reproduce(args: argparse.Namespace) -> int:
    from .reproduce import reproduce as run_reproduce

    done = run_reproduce(
        args.out,
        trials=args.trials,
        only=args.only,
        workers=args.workers,
        progress=not args.no_progress,
        figures=not args.no_figures,
        report=not args.no_report,
        training_sets=args.training_sets,
        overlap=False if args.no_overlap else None,  # by default, when it is safe (see reproduce)
    )
    for d in done:
        print(
            f"{d.reproduces:14s} {d.name:32s} {d.recorded:6d} recorded, {d.skipped:6d} present  "
            f"record {d.record_seconds:7.1f} s  analyse {d.analyze_seconds:6.1f} s"
        )
    print(f"index: {args.out / 'index.md'}, {args.out / 'index.html'}")
    if done and done[-1].interrupted:
        print("interrupted: every finished episode is intact; run the same command again to resume", file=sys.stderr)
        return 130
    return 0


def studies(args: argparse.Namespace) -> int:
    from record.config import data_dir, load_study

    for path in sorted((data_dir() / "studies").glob("*.toml")):
        study = load_study(path)
        if args.json:
            emit(
                {
                    "name": study.name,
                    "reproduces": study.reproduces,
                    "title": study.title,
                    "trials": study.trials,
                    "seed": study.seed,
                    "arms": [a.name for a in study.arms],
                    "path": str(path),
                    "sha256": study.sha256,
                }
            )
        else:
            print(f"{study.name:32s} {study.reproduces:14s} {len(study.arms):3d} arms  {study.title}")
    return 0


def _demo_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("groundhog-demo"), help="output root (default: groundhog-demo)")
    p.add_argument("--trials", type=bounded(1), default=100, help="trials per arm (default: 100)")
    p.add_argument("--workers", type=bounded(1, 1024), help="worker processes (default: one per core)")


def demo(args: argparse.Namespace) -> int:
    from .demo import run_demo

    run_demo(out=args.out, trials=args.trials, workers=args.workers)
    return 0


def _bench_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "what",
        nargs="*",
        metavar="|".join(BENCHMARKS),
        help="what to measure (default: all; 'reproduce' — every bundled study at --trials, in a "
        "subprocess, with the peak memory of all its processes together — and 'validate' — "
        "datasets validate on 14 swarm arms × --trials episodes (715: 10,010) — and "
        "'traffic-equivalence' — the traffic study recorded at --trials by the code before its "
        "compiled trial (or --reference DIR) and by this code, compared arm by arm — only when named)",
    )
    p.add_argument("--trials", type=bounded(1), default=500, help="trials per measurement (default: 500)")
    p.add_argument("--repeat", type=bounded(1, 100), default=3, help="repeats; medians are reported (default: 3)")
    p.add_argument("--workers", type=bounded(1, 1024), help="also measure a pool of this many workers (default: cores)")
    p.add_argument(
        "--files",
        type=Path,
        metavar="DIR",
        help="with 'pomdp': solve and simulate every .pomdp file of DIR instead (time, vectors, V(b0), "
        "ADR; published Perseus results and SARSOP's figures quoted in issue 27 beside)",
    )
    p.add_argument(
        "--time-limit",
        type=bounded(1, 10**6, kind=float),
        default=600.0,
        metavar="S",
        help="with --files: seconds each solve may take (default: 600)",
    )
    p.add_argument(
        "--grow",
        action="store_true",
        help="with --files: solve each file SARSOP's lower bound is quoted for (the large ones) on a growing "
        "belief set from the blind policies (`pomdp solve --grow --init blind`) for as long as SARSOP took, and "
        "say when V(b0) came within 1 %% of that bound",
    )
    p.add_argument(
        "--episodes-dir",
        type=Path,
        metavar="DIR",
        help="with 'envs': record the episodes under DIR (a temporary folder inside it, removed after; default: "
        "the system's temporary folder) — recording's cost includes that file system's, which the bench names",
    )
    p.add_argument(
        "--reference",
        type=Path,
        help="a source tree of the code to compare with (swarm: default the last commit before the compiled "
        "loops; traffic-equivalence: the last before the compiled traffic trial; export: the code of 2026-12-21 "
        "that issue 27 set its conversion target on; from this checkout's git history)",
    )


def bench(args: argparse.Namespace) -> int:
    from .bench import run_benchmarks

    unknown = sorted(set(args.what) - set(BENCHMARKS))
    if unknown:
        print(
            f"groundhog: error: unknown benchmark {', '.join(unknown)}; expected {', '.join(BENCHMARKS)}",
            file=sys.stderr,
        )
        return 2
    if args.episodes_dir is not None and not args.episodes_dir.is_dir():
        print(f"groundhog: error: --episodes-dir {args.episodes_dir}: not a folder", file=sys.stderr)
        return 2
    if args.files is not None:
        from .bench import bench_pomdp_files

        if set(args.what) != {"pomdp"}:
            print("groundhog: error: --files goes with `groundhog bench pomdp` alone", file=sys.stderr)
            return 2
        if not args.files.is_dir():
            print(f"groundhog: error: {args.files}: not a folder of .pomdp files", file=sys.stderr)
            return 2
        bench_pomdp_files(args.files, time_limit=args.time_limit, grow=args.grow)
        return 0
    run_benchmarks(
        args.what or ["all"],
        trials=args.trials,
        repeat=args.repeat,
        workers=args.workers,
        reference=args.reference,
        episodes_dir=args.episodes_dir,
    )
    return 0


VERBS = (
    Verb(
        ("record",),
        "record the trials of a study as episode files",
        "Record every trial of a study as one MCAP episode under OUT/<study>/episodes/<arm>/. Resumable: valid "
        "episodes are skipped and unfinished ones redone; Ctrl-C keeps every finished episode.",
        _record_args,
        record,
    ),
    Verb(
        ("analyze",),
        "tables, statistics and figures of a recorded study",
        "Convert a study's episodes to Parquet tables (cached), compute per-arm statistics and the percent-change "
        "table of every comparison, and draw eCDF and box plots. Reads episode files only.",
        _analyze_args,
        analyze,
    ),
    Verb(
        ("reproduce",),
        "record and analyse every bundled study, and write an index",
        "Run every bundled study (or those named with --only, by study name or by the table or figure it "
        "reproduces) in the order of what they reproduce: record (skipping episodes already present and valid; "
        "Groundhog Day studies record their training first), analyse, and write OUT/index.md and OUT/index.html "
        "with each study's table, episode count and run times.",
        _reproduce_args,
        reproduce,
    ),
    Verb(
        ("studies",),
        "list the bundled studies",
        "List the bundled studies and the table or figure each reproduces.",
        add_json,
        studies,
    ),
    Verb(
        ("demo",),
        "record and analyse the two single-robot studies at a reduced trial count",
        "Record single-fsm-vs-mdp and single-mmmdp-voting with a few trials per arm, analyse them, and print where "
        "the tables and figures are.",
        _demo_args,
        demo,
    ),
    Verb(
        ("bench",),
        "measure solver, recording and conversion speed",
        "Print the speed figures recorded in BENCHMARKS.md, each with its ratio to the reference the issue names, "
        "medians over repeats, and peak memory.",
        _bench_args,
        bench,
    ),
)
