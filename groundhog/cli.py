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
import dataclasses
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
    p.add_argument(
        "--engine",
        choices=("local", "ray"),
        default="local",
        help="run trials in local processes (default) or as Ray tasks (RAY_ADDRESS joins a cluster; needs the ray "
        "extra and a shared file system for OUT)",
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
    p.add_argument(
        "--report",
        action="store_true",
        help="also write the resilience report: reports/report.html (self-contained) and reports/report.tex",
    )

    p = sub.add_parser("datasets", help="dataset tools (ls, info, validate, split, merge, import-ros2, import-npz)")
    dsub = p.add_subparsers(dest="datasets_command", required=True, metavar="VERB")
    v = dsub.add_parser(
        "validate",
        help="strictly validate episode files",
        description="Check every episode: structure, CRCs, every message against its schema, the episode and "
        "summary records, contiguous steps and consistent agents, and that no two files share an episode id. "
        "Prints one line per bad file; exits 1 if any.",
    )
    v.add_argument("paths", nargs="+", type=Path, metavar="PATH", help="episode files or directories")
    v.add_argument(
        "--salvage",
        action="store_true",
        help="rewrite recoverable .partial files into complete episodes marked salvaged",
    )
    v.add_argument("--quiet", action="store_true", help="print only bad files and the total")

    ls = dsub.add_parser(
        "ls",
        help="list the episodes under a root (a catalog kept current)",
        description="One row per episode file under ROOT from the catalog ROOT/.groundhog/catalog.parquet, which is "
        "brought up to date first (new, changed and removed files; changes detected by size and mtime, confirmed by "
        "sha256). Filter with an SQL condition over the columns path, size, mtime_ns, sha256, status, reason, "
        "episode_id, study, arm, trial, world, policy, content, source, agents, steps, U_total, U_mean, code_version.",
    )
    ls.add_argument("root", type=Path, metavar="ROOT", help="a dataset root (e.g. out/)")
    ls.add_argument("--where", help="SQL condition, e.g. \"study = 'gd-recursive' AND U_mean > 100\"")
    ls.add_argument("--limit", type=int, default=None, help="print at most this many rows")
    ls.add_argument("--split", help="add the part of each episode in this split (see `datasets split`)")
    sp = dsub.add_parser(
        "split",
        help="assign the episodes of a root to seeded parts (e.g. train/test)",
        description="A seeded split of the valid episodes under ROOT, by trial index (every arm's trial k in the same "
        "part), by episode or by arm. The assignment is stored in ROOT/.groundhog/splits/NAME.parquet and shown by "
        "`datasets ls --split NAME`; with --out each part is materialised as hard links under OUT/<part>/. Nothing is "
        "moved or deleted; an existing split or non-empty --out is replaced only with --force.",
    )
    sp.add_argument("root", type=Path, metavar="ROOT")
    sp.add_argument("--by", choices=("trial", "episode", "arm"), default="trial", help="what stays together")
    sp.add_argument("--ratios", default="0.8,0.2", help="comma-separated fractions summing to 1 (default 0.8,0.2)")
    sp.add_argument("--names", help="comma-separated part names (default train,test for two parts)")
    sp.add_argument("--seed", type=int, required=True, help="seed of the permutation")
    sp.add_argument("--name", default="split", help="name of the split (default: split)")
    sp.add_argument("--out", type=Path, help="materialise the parts as hard links under OUT/<part>/")
    sp.add_argument("--force", action="store_true", help="replace an existing split / non-empty --out")
    mg = dsub.add_parser(
        "merge",
        help="combine two dataset roots into a new one (hard links)",
        description="Link the valid episodes of roots A and B into OUT. Refuses an episode id present in both with "
        "different content, and roots of different episode format versions; identical duplicates are kept once. "
        "Nothing is moved or deleted; a non-empty OUT is only written into with --force.",
    )
    mg.add_argument("a", type=Path, metavar="A")
    mg.add_argument("b", type=Path, metavar="B")
    mg.add_argument("--out", type=Path, required=True)
    mg.add_argument("--force", action="store_true")
    info = dsub.add_parser(
        "info",
        help="what one episode holds: metadata, topics, summary, provenance",
        description="Print an episode's metadata, attachments, topics (schema and message count), summary and "
        "provenance (replayed episodes, import source).",
    )
    info.add_argument("episode", type=Path, metavar="EPISODE", help="an episode file")

    im = dsub.add_parser(
        "import-ros2",
        help="import real trials from ROS 2 bags (MCAP)",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        description="Discretise ROS 2 MCAP bags of the real foraging robot (motion-capture poses, force sensor, "
        "waypoint and electromagnet commands) into foraging-real episodes under OUT/<study>/episodes/<arm>/. "
        "Every command is a decision step; a pause longer than --trial-gap starts a new trial. Everything not "
        "carried over is counted and printed. Needs the ros2 extra: pip install 'groundhog[ros2]'.",
    )
    im.add_argument("bags", nargs="+", type=Path, metavar="BAG", help="ROS 2 bags (.mcap)")
    im.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output root")
    im.add_argument("--study", default="real", help="study name of the episodes")
    im.add_argument("--arm", default="real", help="arm name of the episodes")
    im.add_argument("--first-trial", type=int, default=0, help="index of the first trial written")
    im.add_argument("--map", default="40x20-air-hockey", help="the grid: a bundled map name or a map file")
    im.add_argument("--battery", type=int, default=60, help="battery size of the robot")
    im.add_argument("--perception-range", type=int, default=5, help="perception range (recorded in the scenario)")
    im.add_argument("--personality", type=int, default=16, choices=range(13, 19), metavar="13..18",
                    help="the robot's AT&E personality")  # fmt: skip
    im.add_argument("--robot-topic", default="/vicon/turtle1/turtle1", help="robot pose (TransformStamped)")
    im.add_argument("--food-topics", default=r"/vicon/food(\d+)/food\1",
                    help="regular expression of the puck pose topics; group 1 is the puck's index")  # fmt: skip
    im.add_argument("--force-topic", default="/turtle1/force_sensor", help="force sensor (Bool)")
    im.add_argument("--waypoint-topic", default="/turtle1/waypoint", help="move command (Twist)")
    im.add_argument("--magnet-topic", default="/turtle1/electromag", help="grab/drop command (Bool)")
    im.add_argument("--cell-size", type=float, default=0.0465, help="metres per grid cell")
    im.add_argument("--robot-y-offset", type=float, default=-0.0254, help="y offset of the robot's pose (m)")
    im.add_argument("--food-y-offset", type=float, default=0.0, help="y offset of the pucks' poses (m)")
    im.add_argument("--trial-gap", type=float, default=30.0, help="seconds without a command that start a new trial")
    im.add_argument("--steps-per-trial", type=int, default=None, help="start a new trial after this many steps")
    im.add_argument("--settle", type=float, default=6.0, help="seconds after a command at which its outcome is read")
    im.add_argument(
        "--off-grid",
        choices=("error", "drop"),
        default="error",
        help="a robot pose off the grid stops the import (error) or drops its step, counted (drop)",
    )

    nz = dsub.add_parser(
        "import-npz",
        help="import the original simulator's .npz results and Groundhog Day recordings",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        description="Results files become summary-only episodes (one per trial); Groundhog Day recordings become "
        "states-only episodes that replay as virtual agents. Read without pickle.",
    )
    nz.add_argument("files", nargs="+", type=Path, metavar="NPZ", help="legacy .npz files")
    nz.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output root")
    nz.add_argument("--study", default="legacy", help="study name of the episodes")
    nz.add_argument("--arm", default=None, help="arm name (default: each file's stem)")
    nz.add_argument("--first-trial", type=int, default=0, help="index of the first trial written")
    nz.add_argument(
        "--world",
        default="foraging-swarm",
        choices=("foraging-swarm", "foraging-fullmap", "foraging-real"),
        help="the world a results file came from",
    )
    nz.add_argument("--steps", type=int, default=0, help="steps per trial of a results file (0: unknown)")
    nz.add_argument("--map", default=None, help="the map a recording was made on (required for recordings)")
    nz.add_argument("--battery", type=int, default=50, help="battery size of a recording's robots")
    nz.add_argument("--perception-range", type=int, default=2, help="perception range of a recording's robots")

    p = sub.add_parser("replay", help="render, play back and re-simulate (verify) episodes")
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
    ve.add_argument("--workers", type=int, default=1, help="processes re-simulating in parallel (default 1)")
    ve.add_argument("--quiet", action="store_true", help="print only episodes that differ and the total")

    p = sub.add_parser(
        "reproduce",
        help="record and analyse every bundled study, and write an index",
        description="Run every bundled study (or those named with --only, by study name or by the table or figure it "
        "reproduces) in the order of what they reproduce: record (skipping episodes already present and valid; "
        "Groundhog Day studies record their training first), analyse, and write OUT/index.md and OUT/index.html "
        "with each study's table, episode count and run times.",
    )
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output root (default: out)")
    p.add_argument("--trials", type=int, help="trials per arm (default: each study's own)")
    p.add_argument("--only", nargs="+", metavar="TABLE", default=(), help="e.g. 'Table 4.5.2' or gd-recursive")
    p.add_argument("--workers", type=int, help="worker processes (default: one per core)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")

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
        "what",
        nargs="*",
        metavar="vi|record|export|swarm|replay|pomdp|traffic|all",
        help="what to measure (default: all)",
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
        if args.command == "datasets" and args.datasets_command == "ls":
            return _ls(args)
        if args.command == "datasets" and args.datasets_command == "info":
            return _info(args)
        if args.command == "datasets" and args.datasets_command == "split":
            return _split(args)
        if args.command == "datasets" and args.datasets_command == "merge":
            from analyze.curation import merge

            r = merge(args.a, args.b, out=args.out, force=args.force)
            print(f"{r.out}: {r.linked} episodes linked, {r.duplicates} identical duplicates kept once")
            return 0
        if args.command == "datasets" and args.datasets_command == "import-ros2":
            return _import_ros2(args)
        if args.command == "datasets" and args.datasets_command == "import-npz":
            return _import_npz(args)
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
        if args.command == "reproduce":
            return _reproduce(args)
        if args.command == "demo":
            from .demo import run_demo

            run_demo(out=args.out, trials=args.trials, workers=args.workers)
            return 0
        if args.command == "bench":
            from .bench import run_benchmarks

            unknown = sorted(set(args.what) - {"vi", "record", "export", "swarm", "replay", "pomdp", "traffic", "all"})
            if unknown:
                print(
                    f"groundhog: error: unknown benchmark {', '.join(unknown)}; "
                    "expected vi, record, export, swarm, replay, pomdp, traffic or all",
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
    from record.config import load_study, resolve_study

    return load_study(resolve_study(study))


def _record(args: argparse.Namespace) -> int:
    from record.run import parse_shard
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
        engine=args.engine,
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
    result = analyze_study(study, out=args.out, trials=args.trials, figures=not args.no_figures, report=args.report)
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
    from record.episode import check_episode, salvage_episode, salvage_to_episode
    from record.errors import EpisodeError

    good = bad = 0
    seen: dict[str, Path] = {}  # episode id → the first file that holds it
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
            ep = check_episode(path)
        except EpisodeError as exc:
            print(str(exc))
            bad += 1
            continue
        first = seen.setdefault(ep.info.episode_id, path)
        if first != path:
            print(f"{path}: duplicate episode id {ep.info.episode_id!r} (also in {first})")
            bad += 1
            continue
        good += 1
        if not args.quiet:
            print(f"{path}: ok")
    print(f"{good} valid, {bad} invalid or incomplete")
    return 1 if bad else 0


def _ls(args: argparse.Namespace) -> int:
    from analyze.catalog import ls

    columns, rows = ls(args.root, where=args.where, split=args.split, progress=True)
    shown = rows if args.limit is None else rows[: args.limit]
    widths = [max(len(c), *(len(_cell(r[i])) for r in shown)) if shown else len(c) for i, c in enumerate(columns)]
    print("  ".join(c.ljust(w) for c, w in zip(columns, widths, strict=True)))
    for r in shown:
        print("  ".join(_cell(v).ljust(w) for v, w in zip(r, widths, strict=True)))
    print(f"{len(rows)} episode(s)" + (f", {len(shown)} shown" if len(shown) != len(rows) else ""))
    return 0


def _split(args: argparse.Namespace) -> int:
    from analyze.curation import split

    try:
        ratios = [float(x) for x in args.ratios.split(",")]
    except ValueError:
        print(f"groundhog: error: --ratios {args.ratios!r}: expected numbers like 0.8,0.2", file=sys.stderr)
        return 2
    names = args.names.split(",") if args.names else None
    counts = split(args.root, ratios=ratios, seed=args.seed, by=args.by, names=names, name=args.name, out=args.out,
                   force=args.force)  # fmt: skip
    print(
        ", ".join(f"{part}: {n} episodes" for part, n in counts.items()) + f" (split {args.name!r}, seed {args.seed})"
    )
    return 0


def _cell(v: object) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.2f}"
    return str(v)


def _info(args: argparse.Namespace) -> int:
    from collections import Counter

    from record.episode import encode_metadata, read_episode

    ep = read_episode(args.episode, allow_incomplete=True)
    print(f"{args.episode}  ({args.episode.stat().st_size:,} bytes, written by {ep.library or '?'})")
    print("episode:")
    for key, value in encode_metadata(ep.info).items():
        if key not in ("replayed",):
            print(f"  {key}: {value}")
    print("attachments:")
    for name, data in ep.attachments.items():
        print(f"  {name}: {len(data):,} bytes")
    counts = Counter(m.topic for m in ep.raw)
    print("topics:")
    for topic, schema in ep.topics.items():
        print(f"  {topic}: {counts.get(topic, 0):,} messages, schema {schema}")
    if ep.summary is None:
        print("summary: none (the trial did not finish)")
    else:
        s = ep.summary
        print(f"summary: {s.steps_run} steps, U total {s.U_total}, food delivered {s.food_delivered_total}"
              + (", salvaged" if s.salvaged else ""))  # fmt: skip
        for a in s.agents:
            print(f"  agent {a.id}: U {a.U}, delivered {a.food_delivered}, failed grabs {a.failed_grabs}, "
                  f"battery died {a.battery_died}, home visits {a.home_visits}, distance {a.distance}")  # fmt: skip
    print("provenance:")
    print(f"  source: {ep.info.source or 'simulated or recorded live by groundhog'}")
    for r in ep.info.replayed:
        print(f"  replayed: {r}")
    return 0


def _import_ros2(args: argparse.Namespace) -> int:
    from record.importers import Ros2ImportOptions, Ros2Topics, import_ros2_bag
    from record.worlds.real import PoseGrid

    try:
        options = Ros2ImportOptions(
            map=args.map, study=args.study, arm=args.arm, first_trial=args.first_trial,
            topics=Ros2Topics(args.robot_topic, args.food_topics, args.force_topic, args.waypoint_topic,
                              args.magnet_topic),
            poses=PoseGrid(args.cell_size, args.robot_y_offset, args.food_y_offset),
            battery_size=args.battery, perception_range=args.perception_range, personality=args.personality,
            trial_gap=args.trial_gap, steps_per_trial=args.steps_per_trial, settle=args.settle,
            off_grid=args.off_grid,
        )  # fmt: skip
    except ValueError as exc:
        print(f"groundhog: error: {exc}", file=sys.stderr)
        return 2
    first = args.first_trial
    for bag in args.bags:
        report = import_ros2_bag(bag, args.out, dataclasses.replace(options, first_trial=first))
        first += len(report.episodes)
        print("\n".join(report.lines()))
    return 0


def _import_npz(args: argparse.Namespace) -> int:
    from record.importers import LegacyImportOptions, import_npz

    first = args.first_trial
    for path in args.files:
        options = LegacyImportOptions(
            study=args.study, arm=args.arm, first_trial=first if args.arm else args.first_trial, world=args.world,
            steps=args.steps, map=args.map, battery_size=args.battery, perception_range=args.perception_range,
        )  # fmt: skip
        report = import_npz(path, args.out, options)
        if args.arm:
            first += len(report.episodes)
        print("\n".join(report.lines()))
    return 0


def _verify(args: argparse.Namespace) -> int:
    from replay.verify import verify_episodes

    good = bad = 0
    paths = [p for p in _iter_episode_files(args.paths) if not p.name.endswith(".partial")]
    for result in verify_episodes(paths, workers=args.workers):
        path = result.path
        if result.error is not None:
            print(f"{path}: cannot verify: {result.error}")
            bad += 1
        elif result.ok:
            good += 1
            if not args.quiet:
                print(f"{path}: ok ({result.steps} steps re-simulated identically)")
        else:
            bad += 1
            print(f"{path}: DIFFERS at {result.difference}")
    print(f"{good} reproduced, {bad} differ or cannot be verified")
    return 1 if bad else 0


def _reproduce(args: argparse.Namespace) -> int:
    from .reproduce import reproduce

    done = reproduce(args.out, trials=args.trials, only=args.only, workers=args.workers,
                     progress=not args.no_progress, figures=not args.no_figures)  # fmt: skip
    for d in done:
        print(f"{d.reproduces:14s} {d.name:32s} {d.recorded:6d} recorded, {d.skipped:6d} present  "
              f"record {d.record_seconds:7.1f} s  analyse {d.analyze_seconds:6.1f} s")  # fmt: skip
    print(f"index: {args.out / 'index.md'}, {args.out / 'index.html'}")
    if done and done[-1].interrupted:
        print("interrupted: every finished episode is intact; run the same command again to resume", file=sys.stderr)
        return 130
    return 0


def _studies() -> int:
    from record.config import data_dir, load_study

    for path in sorted((data_dir() / "studies").glob("*.toml")):
        study = load_study(path)
        print(f"{study.name:32s} {study.reproduces:14s} {len(study.arms):3d} arms  {study.title}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
