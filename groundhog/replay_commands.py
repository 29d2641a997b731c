"""The ``replay`` verbs: ``render``, ``play``, ``serve`` and ``verify``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .dataset_commands import episode_files
from .verbs import Verb, add_json, add_policies, bounded, emit, policies_of, say, warn

__all__ = ["VERBS"]


def _render_args(r: argparse.ArgumentParser) -> None:
    r.add_argument("episode", type=Path, help="an episode file (.mcap)")
    r.add_argument("--out", type=Path, required=True, help="output file: .png, .gif or .mp4 (mp4 needs ffmpeg)")
    r.add_argument("--step", type=bounded(0), help="the step to draw for .png (default: the last)")
    r.add_argument(
        "--fps", type=bounded(0.1, 1000, kind=float), default=8.0, help="frames per second of an animation (default: 8)"
    )
    r.add_argument("--every", type=bounded(1), default=1, help="draw every N-th step of an animation (default: 1)")
    r.add_argument("--scale", type=bounded(1, 256), default=16, help="pixels per cell in a GIF (default: 16)")
    r.add_argument(
        "--palette",
        choices=("dissertation", "accessible"),
        default="dissertation",
        help="colours: the dissertation's (default; home and obstacles both black) or a colour-blind-safe set "
        "(Okabe-Ito; every colour a reader must tell apart stays apart under protanopia, deuteranopia, tritanopia)",
    )


def render(args: argparse.Namespace) -> int:
    from replay import render_episode

    out = render_episode(
        args.episode,
        args.out,
        step=args.step,
        scale=args.scale,
        fps=args.fps,
        every=args.every,
        palette=args.palette,
        progress=True,
    )
    print(f"wrote {out}")
    return 0


def _play_args(pl: argparse.ArgumentParser) -> None:
    pl.add_argument("episode", type=Path, help="an episode file (.mcap)")
    pl.add_argument(
        "--rate",
        type=bounded(0, 10**6, kind=float),
        default=0.0,
        help="speed: 1 = one step per second; 0 = no waiting (default)",
    )
    pl.add_argument("--from", dest="start", type=bounded(0), help="first step to play")
    pl.add_argument("--to", dest="end", type=bounded(0), help="last step to play (inclusive)")
    pl.add_argument("--topics", nargs="+", metavar="TOPIC", help="only these topics (e.g. /step /events)")


def play(args: argparse.Namespace) -> int:
    from replay import play_json_lines

    play_json_lines(args.episode, sys.stdout.write, rate=args.rate, start=args.start, end=args.end, topics=args.topics)
    return 0


def _verify_args(ve: argparse.ArgumentParser) -> None:
    ve.add_argument("paths", nargs="+", type=Path, metavar="EPISODE", help="episode files or directories")
    ve.add_argument(
        "--workers", type=bounded(1, 1024), default=1, help="processes re-simulating in parallel (default 1)"
    )
    ve.add_argument("--quiet", action="store_true", help="print only episodes that differ and the total")
    ve.add_argument(
        "--fresh-policies",
        action="store_true",
        help="solve every MDP/POMDP policy again in a private cache instead of loading the (sealed, checked) "
        "policy cache: also proves the policies; slower (traffic: about 9 s per policy)",
    )
    ve.add_argument(
        "--study",
        metavar="STUDY",
        help="the study (bundled name or .toml path) the episodes were recorded by: each must be an "
        "episode of one of its arms (scenario, stream index, map) — what catches arms relabelled "
        "consistently, which no file alone betrays",
    )
    ve.add_argument(
        "--root",
        type=Path,
        metavar="DIR",
        help="the dataset root in which Groundhog Day episodes' replayed episodes are looked up "
        "(default: the dataset each episode lies in, DIR/<study>/episodes/<arm>/)",
    )
    add_policies(ve, "to re-simulate its episodes")
    add_json(ve)


def verify(args: argparse.Namespace) -> int:
    from record.episode import PARTIAL_SUFFIX
    from replay import verify_episodes

    good = bad = 0
    paths = [p for p in episode_files(args.paths) if not p.name.endswith(PARTIAL_SUFFIX)]
    if not paths:
        print(f"groundhog: error: no episodes found under {', '.join(map(str, args.paths))}", file=sys.stderr)
        return 1
    study = None
    if args.study:
        from record.config import load_study, resolve_study

        study = load_study(resolve_study(args.study))
    results = verify_episodes(
        paths,
        workers=args.workers,
        fresh_policies=args.fresh_policies,
        study=study,
        root=args.root,
        policies=policies_of(args.policy),
    )
    for result in results:
        path = result.path
        if args.json:
            status = "error" if result.error is not None else ("ok" if result.ok else "differs")
            bad += status != "ok"
            if status != "ok" or not args.quiet:
                emit(
                    {
                        "path": str(path),
                        "status": status,
                        "steps": result.steps,
                        "detail": result.error if result.error is not None else result.difference,
                    }
                )
            continue
        if result.error is not None:
            say(f"{path}: cannot verify: {result.error}")
            bad += 1
        elif result.ok:
            good += 1
            if not args.quiet:
                say(f"{path}: ok ({result.steps} steps re-simulated identically)")
        else:
            bad += 1
            say(f"{path}: DIFFERS at {result.difference}")
    if not args.json:
        print(f"{good} reproduced, {bad} differ or cannot be verified")
    return 1 if bad else 0


def _serve_args(se: argparse.ArgumentParser) -> None:
    se.add_argument(
        "paths", nargs="+", type=Path, metavar="PATH", help="episode files or folders (searched for *.mcap)"
    )
    se.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to listen on (default: 127.0.0.1, this machine only; 0.0.0.0 exposes every "
        "episode to the network)",
    )
    se.add_argument("--port", type=bounded(0, 65535), default=8765, help="port (default: 8765; 0: any free port)")
    se.add_argument(
        "--rate",
        type=bounded(0.001, 10**6, kind=float),
        default=1.0,
        help="playback speed at start: 1 = one step per second (default: 1)",
    )
    se.add_argument(
        "--play", action="store_true", help="start playing at once (default: wait for the app's play button)"
    )


def serve(args: argparse.Namespace) -> int:
    from replay.serve import build_timeline
    from replay.serve import serve as run

    timeline = build_timeline(args.paths)  # errors before the server starts
    if args.host not in ("127.0.0.1", "localhost", "::1"):
        warn(f"serving on {args.host}: anyone who reaches this port can read the episodes")

    def ready(server) -> None:
        n = len(timeline.entries)
        print(f"serving {n} episode{'s' if n != 1 else ''} on ws://{args.host}:{server.port} (Ctrl-C stops)")
        print(f"  Foxglove: Open connection → Foxglove WebSocket → ws://localhost:{server.port}")
        for layout in timeline.layouts:
            print(f"  layout:   {layout} (Layouts → Import from file)")
        print("  clients of either subprotocol connect: foxglove.sdk.v1, foxglove.websocket.v1", flush=True)

    run(args.paths, host=args.host, port=args.port, speed=args.rate, play=args.play, ready=ready)
    return 0


VERBS = (
    Verb(
        ("replay", "render"),
        "draw an episode (PNG: one step; GIF or MP4: the whole trial)",
        "Draw an episode in the dissertation's colours: real robots red/blue/purple by heading (grey when dead), "
        "virtual ones light, food green by heading, home and obstacles black.",
        _render_args,
        render,
    ),
    Verb(
        ("replay", "play"),
        "print an episode's messages in time order as JSON lines",
        'Stream the messages of an episode to stdout, one JSON object per line ({"topic", "log_time", '
        '"message"}), at --rate times simulated speed (0: as fast as possible).',
        _play_args,
        play,
    ),
    Verb(
        ("replay", "serve"),
        "serve episodes to Foxglove over WebSocket, with play, pause, seek and speed",
        "Open a Foxglove WebSocket server and play the episodes (one, or a folder's one after another) on one "
        "timeline: the recorded topics, plus the map and robots as foxglove.Grid and foxglove.SceneUpdate "
        "(derived from the steps when the episode was recorded without --foxglove) and /groundhog/progress "
        "(accumulated reward). Connect the Foxglove app to the printed address and import the printed layout. "
        "Needs the extra 'foxglove' (pip install 'groundhog[foxglove]').",
        _serve_args,
        serve,
    ),
    Verb(
        ("replay", "verify"),
        "re-simulate episodes from their stored scenario and seed and compare every step",
        "The determinism check for data you received: re-run each episode from its scenario.toml, map and seed "
        "(and the episodes it replayed) and report the first differing step and field. Exit 1 if any differs. "
        "It proves that this code, on this machine, turns the stored inputs into the stored episode; it assumes "
        "the solved policies it loads from the policy cache are honest (they are checked, not re-derived) unless "
        "--fresh-policies solves them again.",
        _verify_args,
        verify,
    ),
)
