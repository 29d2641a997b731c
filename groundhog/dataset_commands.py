"""The ``datasets`` verbs: ``validate``, ``ls``, ``info``, ``split``, ``merge``, ``import-ros2``, ``import-npz``."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from record.episode import Episode

from .verbs import DEFAULT_OUT, Verb, add_json, bounded, emit, note, say

__all__ = ["VERBS", "episode_files"]


def episode_files(paths: Sequence[Path]) -> Iterator[Path]:
    """Every episode file (``.mcap`` and ``.mcap.partial``) named or under the folders named, sorted
    — what a dataset holds, never following a link inside a folder (a link or FIFO named like an
    episode is listed, and its verdict says what it is)."""
    from record.episode import dataset_entries, is_episode_file

    for p in paths:
        if p.is_dir():
            yield from (q for q, _kind in dataset_entries(p) if is_episode_file(q.name, partial=True))
        else:
            yield p


def _validate_args(v: argparse.ArgumentParser) -> None:
    v.add_argument("paths", nargs="+", type=Path, metavar="PATH", help="episode files or directories")
    v.add_argument(
        "--salvage",
        action="store_true",
        help="rewrite recoverable .partial files into complete episodes marked salvaged",
    )
    v.add_argument("--quiet", action="store_true", help="print only bad files and the total")
    v.add_argument(
        "--workers", type=bounded(1, 1024), default=None, help="processes checking files (default: one per core)"
    )
    add_json(v)


def validate(args: argparse.Namespace) -> int:
    from record.episode import PARTIAL_SUFFIX, salvage_episode, salvage_to_episode, validate_files
    from record.errors import EpisodeError

    good = bad = 0
    paths = list(episode_files(args.paths))
    if not paths:
        print(f"groundhog: error: no episodes found under {', '.join(map(str, args.paths))}", file=sys.stderr)
        return 1
    if args.json:
        return _validate_json(paths, args)
    missing = [p for p in paths if not p.exists()]
    for path in missing:
        say(f"{path}: no such file")
        bad += 1
    present = [p for p in paths if p.exists()]
    from tqdm import tqdm

    # with --quiet nothing is printed per good file: a bar on stderr (on a terminal) says how far it is
    bar = tqdm(total=len(present), desc="validate", unit="file", disable=None if args.quiet else True, leave=False)
    for v in validate_files(present, workers=args.workers):
        bar.update(1)
        path = v.path
        if path.name.endswith(PARTIAL_SUFFIX):
            try:
                if args.salvage:
                    out, s = salvage_to_episode(path)
                    say(f"{path}: incomplete; salvaged {s.steps} complete steps into {out}")
                else:
                    s = salvage_episode(path)
                    say(
                        f"{path}: incomplete (unfinished recording); {s.steps} complete steps recoverable "
                        "with --salvage"
                    )
            except (EpisodeError, FileExistsError) as exc:
                say(f"{path}: incomplete and not recoverable: {exc}")
            bad += 1
            continue
        if not v.ok:
            say(f"{path}: {v.reason}")
            bad += 1
            continue
        good += 1
        if not args.quiet:
            say(f"{path}: ok")
    bar.close()
    say(f"{good} valid, {bad} invalid or incomplete")
    return 1 if bad else 0


def _validate_json(paths: list[Path], args: argparse.Namespace) -> int:
    """``validate --json``: per file ``{"path", "status", "reason", "steps"}`` — status ``ok``,
    ``invalid``, ``incomplete`` (``steps``: the complete steps a salvage would recover) or ``missing``."""
    from record.episode import PARTIAL_SUFFIX, salvage_episode, salvage_to_episode, validate_files
    from record.errors import EpisodeError

    bad = 0
    for path in (p for p in paths if not p.exists()):
        emit({"path": str(path), "status": "missing", "reason": "no such file", "steps": None})
        bad += 1
    for v in validate_files([p for p in paths if p.exists()], workers=args.workers):
        row: dict[str, object] = {"path": str(v.path), "status": "ok", "reason": None, "steps": None}
        if v.path.name.endswith(PARTIAL_SUFFIX):
            row["status"] = "incomplete"
            try:
                s = salvage_to_episode(v.path)[1] if args.salvage else salvage_episode(v.path)
                row["steps"], row["reason"] = s.steps, "unfinished recording"
            except (EpisodeError, FileExistsError) as exc:
                row["reason"] = f"not recoverable: {exc}"
        elif not v.ok:
            row["status"], row["reason"] = "invalid", v.reason
        bad += row["status"] != "ok"
        if row["status"] != "ok" or not args.quiet:
            emit(row)
    return 1 if bad else 0


def _ls_args(ls: argparse.ArgumentParser) -> None:
    ls.add_argument("root", type=Path, metavar="ROOT", help="a dataset root (e.g. out/)")
    ls.add_argument(
        "--where", help="one SQL expression over the columns, e.g. \"study = 'gd-recursive' AND U_mean > 100\""
    )
    ls.add_argument("--limit", type=bounded(0), default=None, help="print at most this many rows")
    ls.add_argument("--split", help="add the part of each episode in this split (see `datasets split`)")
    ls.add_argument(
        "--json",
        action="store_true",
        help="one JSON object per episode with every catalog column, instead of the table",
    )


def _cell(v: object) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.2f}"
    return str(v)


def ls(args: argparse.Namespace) -> int:
    from analyze.datasets.catalog import kept_in
    from analyze.datasets.catalog import ls as list_catalog

    meta, elsewhere = kept_in(args.root)
    if elsewhere:
        note(f"{args.root} is read-only: its catalog is kept in {meta}")
    if args.json:
        from analyze.datasets.catalog import CATALOG_SCHEMA

        every = tuple(f.name for f in CATALOG_SCHEMA)
        columns, rows = list_catalog(args.root, where=args.where, split=args.split, columns=every, progress=True)
    else:
        from analyze.datasets.catalog import LS_COLUMNS

        wanted = (*LS_COLUMNS[:-1], "source", LS_COLUMNS[-1])
        columns, rows = list_catalog(args.root, where=args.where, split=args.split, columns=wanted, progress=True)
        k = columns.index("source")
        if any(r[k] for r in rows):  # where the episodes came from: the source, without its digest
            rows = [(*r[:k], str(r[k] or "").split(" sha256:")[0], *r[k + 1 :]) for r in rows]
        else:
            columns, rows = columns[:k] + columns[k + 1 :], [r[:k] + r[k + 1 :] for r in rows]
    shown = rows if args.limit is None else rows[: args.limit]
    if args.json:
        for r in shown:
            emit(dict(zip(columns, r, strict=True)))
        return 0
    widths = [max(len(c), *(len(_cell(r[i])) for r in shown)) if shown else len(c) for i, c in enumerate(columns)]
    say("  ".join(c.ljust(w) for c, w in zip(columns, widths, strict=True)))
    for r in shown:
        say("  ".join(_cell(v).ljust(w) for v, w in zip(r, widths, strict=True)))
    say(f"{len(rows)} episode(s)" + (f", {len(shown)} shown" if len(shown) != len(rows) else ""))
    return 0


def _split_args(sp: argparse.ArgumentParser) -> None:
    sp.add_argument("root", type=Path, metavar="ROOT", help="the dataset root whose valid episodes are split")
    sp.add_argument("--by", choices=("trial", "episode", "arm"), default="trial", help="what stays together")
    sp.add_argument("--ratios", default="0.8,0.2", help="comma-separated fractions summing to 1 (default 0.8,0.2)")
    sp.add_argument("--names", help="comma-separated part names (default train,test for two parts)")
    sp.add_argument("--seed", type=bounded(0), required=True, help="seed of the permutation")
    sp.add_argument("--name", default="split", help="name of the split (default: split)")
    sp.add_argument("--out", type=Path, help="materialise the parts as hard links under OUT/<part>/")
    sp.add_argument("--force", action="store_true", help="replace an existing split / non-empty --out")


def _export_minari_args(ex: argparse.ArgumentParser) -> None:
    ex.add_argument("root", type=Path, metavar="ROOT", help="the dataset root")
    ex.add_argument("--where", help="which episodes (the ls --where expression); default: every valid one")
    ex.add_argument("--dataset-id", required=True, metavar="NAMESPACE/NAME-vN", help="the Minari dataset id to create")
    ex.add_argument(
        "--study",
        metavar="STUDY",
        help="how the dataset's environment names the study: a bundled name or a .toml path (default: the "
        "episodes' study name, which only a bundled study resolves)",
    )
    ex.add_argument("--description", default="", help="a description to put before Groundhog's own")
    ex.add_argument("--author-email", help="a contact for the dataset (Minari asks for one)")
    ex.add_argument(
        "--swarm",
        choices=("joint", "per-robot"),
        default="joint",
        help="how swarm episodes are exported (Minari has no multi-agent format): 'joint' — one dataset of every "
        "robot's observation, one action per robot and the team's reward, replayable through groundhog/Swarm-v0 "
        "(default); 'per-robot' — one dataset per robot, NAMESPACE/NAME-robotK-vN",
    )


def export_minari(args: argparse.Namespace) -> int:
    from analyze import open_dataset

    made = open_dataset(args.root).to_minari(
        args.dataset_id,
        args.where,
        study=args.study,
        description=args.description,
        author_email=args.author_email,
        swarm=args.swarm,
    )
    for dataset in made if isinstance(made, list) else [made]:
        print(
            f"{dataset.spec.dataset_id}: {dataset.total_episodes} episodes, {dataset.total_steps} steps "
            "(Minari, arrow format)"
        )
    return 0


def split(args: argparse.Namespace) -> int:
    from analyze.datasets.curation import split as split_dataset

    try:
        ratios = [float(x) for x in args.ratios.split(",")]
    except ValueError:
        print(f"groundhog: error: --ratios {args.ratios!r}: expected numbers like 0.8,0.2", file=sys.stderr)
        return 2
    names = args.names.split(",") if args.names else None
    counts = split_dataset(
        args.root,
        ratios=ratios,
        seed=args.seed,
        by=args.by,
        names=names,
        name=args.name,
        out=args.out,
        force=args.force,
    )
    print(
        ", ".join(f"{part}: {n} episodes" for part, n in counts.items()) + f" (split {args.name!r}, seed {args.seed})"
    )
    return 0


def _merge_args(mg: argparse.ArgumentParser) -> None:
    mg.add_argument("a", type=Path, metavar="A", help="the first dataset root")
    mg.add_argument("b", type=Path, metavar="B", help="the second dataset root")
    mg.add_argument("--out", type=Path, required=True, help="the new root (outside A and B; empty unless --force)")
    mg.add_argument("--force", action="store_true", help="merge into a non-empty --out")


def merge(args: argparse.Namespace) -> int:
    from analyze.datasets.curation import merge as merge_datasets

    r = merge_datasets(args.a, args.b, out=args.out, force=args.force, progress=True)
    print(f"{r.out}: {r.linked} episodes linked, {r.duplicates} identical duplicates kept once")
    return 0


def _info_args(info: argparse.ArgumentParser) -> None:
    info.add_argument("episode", type=Path, metavar="EPISODE", help="an episode file")
    add_json(info)


def info(args: argparse.Namespace) -> int:
    from collections import Counter

    import msgspec

    from record.episode import encode_metadata, read_episode

    ep = read_episode(args.episode, allow_incomplete=True)
    if args.json:
        counts = Counter(m.topic for m in ep.raw)
        emit(
            {
                "path": str(args.episode),
                "bytes": args.episode.stat().st_size,
                "library": ep.library,
                "episode": msgspec.to_builtins(ep.info),
                "attachments": {name: len(data) for name, data in ep.attachments.items()},
                "topics": {t: {"schema": s, "messages": counts.get(t, 0)} for t, s in ep.topics.items()},
                "summary": None if ep.summary is None else msgspec.to_builtins(ep.summary),
            }
        )
        return 0
    say(f"{args.episode}  ({args.episode.stat().st_size:,} bytes, written by {ep.library or '?'})")
    say("episode:")
    for key, value in encode_metadata(ep.info).items():
        if key not in ("replayed",):
            say(f"  {key}: {value}")
    say("attachments:")
    for name, data in ep.attachments.items():
        say(f"  {name}: {len(data):,} bytes")
    counts = Counter(m.topic for m in ep.raw)
    say("topics:")
    for topic, schema in ep.topics.items():
        say(f"  {topic}: {counts.get(topic, 0):,} messages, schema {schema}")
    if ep.summary is None:
        say("summary: none (the trial did not finish)")
    else:
        s = ep.summary
        say(
            f"summary: {s.steps_run} steps, U total {s.U_total}, food delivered {s.food_delivered_total}"
            + (", salvaged" if s.salvaged else "")
        )
        for a in s.agents:
            say(
                f"  agent {a.id}: U {a.U}, delivered {a.food_delivered}, failed grabs {a.failed_grabs}, "
                f"battery died {a.battery_died}, home visits {a.home_visits}, distance {a.distance}"
            )
    say("provenance:")
    say(f"  source: {ep.info.source or 'simulated or recorded live by groundhog'}")
    exported = _exported_from(ep)
    if exported:
        say(f"  exported from: {exported}")
    for r in ep.info.replayed:
        say(f"  replayed: {r}")
    return 0


def _exported_from(ep: Episode) -> str:
    """Where an imported episode was before the dataset it came in (a Groundhog export's study, arm,
    trial and episode id, as its ``import.json`` notes them; received text, shown as text)."""
    from record.episode.checks.attachments import import_note

    note = import_note(ep.path, ep.attachments) or {}
    origin = note.get("exported_from")
    if not isinstance(origin, dict):
        return ""
    keys = ("study", "arm", "trial", "robot", "episode_id", "seed")
    parts = [f"{key} {origin[key]}" for key in keys if key in origin]
    by = f" (exported by {origin['by']})" if "by" in origin else ""
    return ", ".join(str(p) for p in parts)[:400] + by


def _import_ros2_args(im: argparse.ArgumentParser) -> None:
    im.add_argument("bags", nargs="+", type=Path, metavar="BAG", help="ROS 2 bags (.mcap)")
    im.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output root")
    im.add_argument("--study", default="real", help="study name of the episodes")
    im.add_argument("--arm", default="real", help="arm name of the episodes")
    im.add_argument("--first-trial", type=bounded(0), default=0, help="index of the first trial written")
    im.add_argument("--map", default="40x20-air-hockey", help="the grid: a bundled map name or a map file")
    im.add_argument("--battery", type=bounded(1, 10**6), default=60, help="battery size of the robot")
    im.add_argument(
        "--perception-range", type=bounded(0, 1000), default=5, help="perception range (recorded in the scenario)"
    )
    im.add_argument(
        "--personality",
        type=int,
        default=16,
        choices=range(13, 19),
        metavar="13..18",
        help="the robot's AT&E personality",
    )
    im.add_argument("--robot-topic", default="/vicon/turtle1/turtle1", help="robot pose (TransformStamped)")
    im.add_argument(
        "--food-topics",
        default=r"/vicon/food(\d+)/food\1",
        help="regular expression of the puck pose topics; group 1 is the puck's index",
    )
    im.add_argument("--force-topic", default="/turtle1/force_sensor", help="force sensor (Bool)")
    im.add_argument("--waypoint-topic", default="/turtle1/waypoint", help="move command (Twist)")
    im.add_argument("--magnet-topic", default="/turtle1/electromag", help="grab/drop command (Bool)")
    im.add_argument("--cell-size", type=float, default=0.0465, help="metres per grid cell")
    im.add_argument("--robot-y-offset", type=float, default=-0.0254, help="y offset of the robot's pose (m)")
    im.add_argument("--food-y-offset", type=float, default=0.0, help="y offset of the pucks' poses (m)")
    im.add_argument("--trial-gap", type=float, default=30.0, help="seconds without a command that start a new trial")
    im.add_argument("--steps-per-trial", type=bounded(1), default=None, help="start a new trial after this many steps")
    im.add_argument("--settle", type=float, default=6.0, help="seconds after a command at which its outcome is read")
    im.add_argument(
        "--off-grid",
        choices=("error", "drop"),
        default="error",
        help="a robot pose off the grid stops the import (error) or drops its step, counted (drop)",
    )
    im.add_argument(
        "--unchecked-crcs",
        action="store_true",
        help="import a bag whose writer left CRCs 0 (its content cannot then be checked; refused by default)",
    )


def import_ros2(args: argparse.Namespace) -> int:
    from record.importers import Ros2ImportOptions, Ros2Topics, import_ros2_bag
    from record.worlds import PoseGrid

    try:
        options = Ros2ImportOptions(
            map=args.map,
            study=args.study,
            arm=args.arm,
            first_trial=args.first_trial,
            topics=Ros2Topics(
                args.robot_topic, args.food_topics, args.force_topic, args.waypoint_topic, args.magnet_topic
            ),
            poses=PoseGrid(args.cell_size, args.robot_y_offset, args.food_y_offset),
            battery_size=args.battery,
            perception_range=args.perception_range,
            personality=args.personality,
            trial_gap=args.trial_gap,
            steps_per_trial=args.steps_per_trial,
            settle=args.settle,
            off_grid=args.off_grid,
            unchecked_crcs=args.unchecked_crcs,
        )
    except ValueError as exc:
        print(f"groundhog: error: {exc}", file=sys.stderr)
        return 2
    first = args.first_trial
    for bag in args.bags:
        report = import_ros2_bag(bag, args.out, dataclasses.replace(options, first_trial=first))
        first += len(report.episodes)
        print("\n".join(report.lines()))
    return 0


def _import_npz_args(nz: argparse.ArgumentParser) -> None:
    nz.add_argument("files", nargs="+", type=Path, metavar="NPZ", help="legacy .npz files")
    nz.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output root")
    nz.add_argument("--study", default="legacy", help="study name of the episodes")
    nz.add_argument("--arm", default=None, help="arm name (default: each file's stem)")
    nz.add_argument("--first-trial", type=bounded(0), default=0, help="index of the first trial written")
    nz.add_argument(
        "--world",
        default="foraging-swarm",
        choices=("foraging-swarm", "foraging-fullmap", "foraging-real"),
        help="the world a results file came from",
    )
    nz.add_argument("--steps", type=bounded(0, 10**7), default=0, help="steps per trial of a results file (0: unknown)")
    nz.add_argument("--map", default=None, help="the map a recording was made on (required for recordings)")
    nz.add_argument("--battery", type=bounded(1, 10**6), default=50, help="battery size of a recording's robots")
    nz.add_argument(
        "--perception-range", type=bounded(0, 1000), default=2, help="perception range of a recording's robots"
    )


def import_npz(args: argparse.Namespace) -> int:
    from record.importers import LegacyImportOptions
    from record.importers import import_npz as import_file

    first = args.first_trial
    for path in args.files:
        options = LegacyImportOptions(
            study=args.study,
            arm=args.arm,
            first_trial=first if args.arm else args.first_trial,
            world=args.world,
            steps=args.steps,
            map=args.map,
            battery_size=args.battery,
            perception_range=args.perception_range,
        )
        report = import_file(path, args.out, options)
        if args.arm:
            first += len(report.episodes)
        print("\n".join(report.lines()))
    return 0


def _import_minari_args(im: argparse.ArgumentParser) -> None:
    im.add_argument("source", metavar="DATASET_ID|PATH", help="a dataset id in Minari's local store, or its folder")
    im.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output root")
    im.add_argument("--study", default="", help="study name of the episodes (default: the dataset's name)")
    im.add_argument("--arm", default="imported", help="arm name (default: imported)")
    im.add_argument("--first-trial", type=bounded(0), default=0, help="index of the first trial written")


def import_minari(args: argparse.Namespace) -> int:
    from record.importers import MinariImportOptions
    from record.importers import import_minari as import_dataset

    options = MinariImportOptions(study=args.study, arm=args.arm, first_trial=args.first_trial)
    print("\n".join(import_dataset(args.source, args.out, options).lines()))
    return 0


VERBS = (
    Verb(
        ("datasets", "validate"),
        "strictly validate episode files",
        "Check every episode: structure, CRCs, every message against its schema, the episode and summary records, "
        "contiguous steps and consistent agents, and that no two files share an episode id. Prints one line per "
        "bad file; exits 1 if any.",
        _validate_args,
        validate,
    ),
    Verb(
        ("datasets", "ls"),
        "list the episodes under a root (a catalog kept current)",
        "One row per episode file under ROOT from the catalog ROOT/.groundhog/catalog.parquet, which is brought up "
        "to date first (new, changed and removed files; changes detected by size and mtime, confirmed by sha256). "
        "Filter with --where: one SQL expression (no statement, no sub-query) over the columns path, size, "
        "mtime_ns, sha256, status, reason, episode_id, study, arm, trial, world, policy, content, source, agents, "
        "steps, U_total, U_mean, code_version; it runs where it can read nothing but the catalog.",
        _ls_args,
        ls,
    ),
    Verb(
        ("datasets", "split"),
        "assign the episodes of a root to seeded parts (e.g. train/test)",
        "A seeded split of the valid episodes under ROOT, by trial index (every arm's trial k in the same part), "
        "by episode or by arm. The assignment is stored in ROOT/.groundhog/splits/NAME.parquet and shown by "
        "`datasets ls --split NAME`; with --out each part is materialised as hard links under OUT/<part>/. Nothing "
        "is moved or deleted; an existing split or non-empty --out is replaced only with --force.",
        _split_args,
        split,
    ),
    Verb(
        ("datasets", "export-minari"),
        "export a selection as a Minari dataset (offline RL), replayable exactly",
        "Create the Minari dataset NAMESPACE/NAME-vN (arrow format) in Minari's local store (MINARI_DATASETS_PATH, "
        "default ~/.minari/datasets) from the valid single-robot or traffic episodes --where selects (one study). "
        "Each Minari episode stores its seed and options (arm, trial): recover_environment(), reset(seed=, "
        "options=) and the stored actions give back every observation and reward. Observations keep their integer "
        "dtypes (never JPEG-encoded).",
        _export_minari_args,
        export_minari,
    ),
    Verb(
        ("datasets", "merge"),
        "combine two dataset roots into a new one (hard links)",
        "Link the valid episodes of roots A and B into OUT. Refuses an episode id present in both with different "
        "content, and roots of different episode format versions; identical duplicates are kept once. Nothing is "
        "moved or deleted; a non-empty OUT is only written into with --force.",
        _merge_args,
        merge,
    ),
    Verb(
        ("datasets", "info"),
        "what one episode holds: metadata, topics, summary, provenance",
        "Print an episode's metadata, attachments, topics (schema and message count), summary and provenance "
        "(replayed episodes, import source).",
        _info_args,
        info,
    ),
    Verb(
        ("datasets", "import-ros2"),
        "import real trials from ROS 2 bags (MCAP)",
        "Discretise ROS 2 MCAP bags of the real foraging robot (motion-capture poses, force sensor, waypoint and "
        "electromagnet commands) into foraging-real episodes under OUT/<study>/episodes/<arm>/. Every command is a "
        "decision step; a pause longer than --trial-gap starts a new trial. Everything not carried over is counted "
        "and printed. Needs the ros2 extra: pip install 'groundhog[ros2]'.",
        _import_ros2_args,
        import_ros2,
        defaults=True,
    ),
    Verb(
        ("datasets", "import-minari"),
        "import a local Minari dataset as episodes of the generic Gymnasium world",
        "Read a Minari dataset from the local store (MINARI_DATASETS_PATH; never downloaded) or a folder and write "
        "one gymnasium-world episode per Minari episode under OUT/<study>/episodes/<arm>/: each step's observation, "
        "action, reward and ends, the spaces in gym.json. Every value is checked against the dataset's spaces and "
        "every array's length against Minari's promise; nothing the dataset names chooses a path.",
        _import_minari_args,
        import_minari,
    ),
    Verb(
        ("datasets", "import-npz"),
        "import the original simulator's .npz results and Groundhog Day recordings",
        "Results files become summary-only episodes (one per trial); Groundhog Day recordings become states-only "
        "episodes that replay as virtual agents. Read without pickle.",
        _import_npz_args,
        import_npz,
        defaults=True,
    ),
)
