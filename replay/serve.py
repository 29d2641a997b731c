"""Serve episodes to Foxglove over its WebSocket protocol, with play, pause, seek and speed.

``groundhog replay serve PATH…`` opens a Foxglove WebSocket server (the ``foxglove-sdk`` package,
optional extra ``foxglove``) on localhost and plays one episode, or every episode of a folder one
after another, on a single timeline: episode *k* starts one step after episode *k − 1* ends, and
one step of simulated time is one second at speed 1. The Foxglove app connects to
``ws://localhost:8765``; its playback bar pauses, plays, changes the speed and seeks. Clients of
either subprotocol name connect — ``foxglove.sdk.v1`` (the Foxglove app, the SDKs) and
``foxglove.websocket.v1`` (``@foxglove/ws-protocol`` and the viewers built on it) — through a thin
relay in front of the SDK's server (:mod:`.ws_bridge`). A client that subscribes late (while
playing, paused, or after the end) is sent the current state at once: the latest map, robots and
progress at the playhead.

Channels, all JSON with JSON Schemas:

* every Groundhog topic of the episodes (``/step``, ``/events``, ``/ate``, …) as recorded;
* ``/foxglove/grid`` (``foxglove.Grid``: the map, with food) and ``/foxglove/scene``
  (``foxglove.SceneUpdate``: the robots) — taken from the episode when it was recorded with
  ``--foxglove``, otherwise derived here from ``/step``, ``map.txt`` and ``/events``
  (:mod:`.world_view`), so every foraging episode can be watched;
* ``/groundhog/progress`` — per step: the episode, the step, each agent's accumulated reward U so
  far and their mean (what the shipped layout plots).

``data/foxglove/groundhog.layout.json`` (installed with the package; :func:`layout_path`) is a
Foxglove layout with the map and robots in a 3D panel, U over time in a plot and the AT&E notes.
Time-ordered messages are sent when the playhead passes them; a seek sends the messages at the new
time at once, so a paused view shows the state there.
"""

from __future__ import annotations

import bisect
import json
import logging
import signal
import sys
import threading
import time
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgspec

from policies.errors import one_line, parameter
from record.episode import NS_PER_STEP, TOPICS, Episode, json_schema, read_episode
from record.episode.foxglove import grid_message, scene_message
from record.errors import EpisodeError

from .errors import ReplayError
from .world_view import episode_map, world_states
from .ws_bridge import SubprotocolBridge

__all__ = [
    "LAYOUTS",
    "PROGRESS_TOPIC",
    "EpisodePlayer",
    "Listening",
    "Timeline",
    "build_timeline",
    "layout_path",
    "serve",
]

PROGRESS_TOPIC = "/groundhog/progress"
#: The per-step topics of the one-agent worlds, whose ``reward`` the progress accumulates.
_REWARD_TOPICS = ("/traffic/step", "/gym/step")
#: The topics that describe the state at a time (sent again to a client that subscribes late).
STATE_TOPICS = frozenset({"/foxglove/grid", "/foxglove/scene", PROGRESS_TOPIC})
_PROGRESS_SCHEMA = json.dumps(
    {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "groundhog.Progress",
        "description": "Per step of a served episode: where it is and each agent's reward accumulated so far.",
        "type": "object",
        "properties": {
            "episode_id": {"type": "string"},
            "step": {"type": "integer"},
            "U": {"type": "array", "items": {"type": "number"}},
            "U_mean": {"type": "number"},
        },
        "required": ["episode_id", "step", "U", "U_mean"],
    },
    separators=(",", ":"),
).encode()
#: The most episode files one server plays (each is indexed at start-up).
MAX_EPISODES = 100_000
_TICK = 0.02


#: The shipped layout of each world's episodes.
LAYOUTS = {
    "foraging-fullmap": "groundhog.layout.json",
    "foraging-swarm": "groundhog.layout.json",
    "foraging-real": "groundhog.layout.json",
    "traffic": "groundhog-traffic.layout.json",
    "gymnasium": "groundhog-gymnasium.layout.json",
}


@dataclass(frozen=True)
class Listening:
    """Where :func:`serve` listens (what its ``ready`` callback receives)."""

    host: str
    port: int


def layout_path(world: str = "foraging-fullmap") -> Path:
    """The Foxglove layout shipped with the package for episodes of ``world`` (every foraging world
    shares one; the traffic and the generic Gymnasium world have their own)."""
    from record.config import data_dir

    return data_dir() / "foxglove" / LAYOUTS.get(world, LAYOUTS["foraging-fullmap"])


@dataclass(frozen=True)
class _Entry:
    path: Path
    episode_id: str
    start: int
    end: int
    world: str = ""


@dataclass
class Timeline:
    """Episodes laid end to end; each one's messages are loaded when the playhead reaches it.

    Attributes:
        entries: the episodes with their start and end times (ns) on the timeline.
        channels: topic → (schema name, JSON Schema bytes) of every channel served.
    """

    entries: list[_Entry]
    channels: dict[str, tuple[str, bytes]]
    _cache: dict[int, list[tuple[int, str, bytes]]] = field(default_factory=dict, repr=False)

    @property
    def layouts(self) -> list[Path]:
        """The shipped layouts for the worlds of the episodes (:func:`layout_path`)."""
        return list(dict.fromkeys(layout_path(e.world) for e in self.entries))

    @property
    def start(self) -> int:
        return self.entries[0].start

    @property
    def end(self) -> int:
        return self.entries[-1].end

    def episode_at(self, t: int) -> int:
        """The index of the episode playing at time ``t`` (the last one after the end)."""
        starts = [e.start for e in self.entries]
        return max(0, min(len(starts) - 1, bisect.bisect_right(starts, t) - 1))

    def messages(self, index: int) -> list[tuple[int, str, bytes]]:
        """``(time, topic, payload)`` of episode ``index`` in time order (derived topics included)."""
        if index not in self._cache:
            self._cache.clear()  # one episode in memory at a time
            entry = self.entries[index]
            self._cache[index] = _episode_messages(_read(entry.path), entry.start)
        return self._cache[index]


def _read(path: Path) -> Episode:
    try:
        return read_episode(path)
    except EpisodeError as exc:
        raise ReplayError(str(exc)) from None


def _files(paths: Iterable[Path]) -> list[Path]:
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            out += sorted(q for q in p.rglob("*.mcap") if q.is_file())
        elif p.is_file():
            out.append(p)
        else:
            raise ReplayError(f"{p}: no such episode or folder")
        if len(out) > MAX_EPISODES:
            raise ReplayError(f"more than {MAX_EPISODES:,} episodes: serve a smaller folder")
    if not out:
        raise ReplayError("no episode (*.mcap) in " + ", ".join(map(str, paths)))
    return out


def _has_map(ep: Episode) -> bool:
    return "map.txt" in ep.attachments and "/step" in ep.topics


def build_timeline(paths: Sequence[Path]) -> Timeline:
    """Index the episodes under ``paths`` (files, or folders searched for ``*.mcap``).

    Raises:
        ReplayError: a path that does not exist, no episode, or an episode that does not read.
    """
    entries: list[_Entry] = []
    channels: dict[str, tuple[str, bytes]] = {PROGRESS_TOPIC: ("groundhog.Progress", _PROGRESS_SCHEMA)}
    t = 0
    for path in _files(paths):
        ep = _read(path)
        topics = dict(ep.topics)
        if _has_map(ep):
            topics.setdefault("/foxglove/grid", "foxglove.Grid")
            topics.setdefault("/foxglove/scene", "foxglove.SceneUpdate")
        for topic, name in topics.items():
            if topic not in TOPICS or TOPICS[topic][0] != name:
                raise ReplayError(f"{path}: topic {topic} has schema {name!r}, not one this version serves")
            channels.setdefault(topic, (name, json_schema(TOPICS[topic][1], title=name)))
        last = max((m.log_time for m in ep.raw), default=0)
        duration = max(ep.info.steps * NS_PER_STEP, last + NS_PER_STEP)
        entries.append(_Entry(path, ep.info.episode_id, t, t + duration - NS_PER_STEP, ep.info.world))
        t += duration + NS_PER_STEP
    return Timeline(entries, channels)


def _episode_messages(ep: Episode, offset: int) -> list[tuple[int, str, bytes]]:
    raw = sorted(ep.raw, key=lambda m: m.log_time)  # stable: file order within a step
    out = [(offset + m.log_time, m.topic, m.data) for m in raw]
    derived: list[tuple[int, str, bytes]] = []
    if _has_map(ep):
        encode = msgspec.json.encode
        grid = episode_map(ep)
        totals: dict[int, float] = {}
        own_viz = "/foxglove/grid" in ep.topics
        for step, food in world_states(ep, grid):
            t = offset + step.step * NS_PER_STEP
            if not own_viz:
                g = grid_message(step.step, grid.width, grid.height, grid.home, grid.obstacles, food)
                scene = scene_message(step.step, step.agents)
                derived += [(t, "/foxglove/grid", encode(g)), (t, "/foxglove/scene", encode(scene))]
            real = [a for a in step.agents if not a.virtual]
            for a in real:
                totals[a.id] = totals.get(a.id, 0.0) + a.reward
            us = [totals[a.id] for a in real]
            progress = {
                "episode_id": ep.info.episode_id,
                "step": step.step,
                "U": us,
                "U_mean": sum(us) / len(us) if us else 0.0,
            }
            derived.append((t, PROGRESS_TOPIC, encode(progress)))
    else:  # one agent's reward per step: the traffic world, the generic Gymnasium world
        topic = next((name for name in _REWARD_TOPICS if name in ep.topics), None)
        total = 0.0
        for step in ep.decode_all(topic) if topic is not None else []:
            total += float(step.reward)
            progress = {"episode_id": ep.info.episode_id, "step": step.step, "U": [total], "U_mean": total}
            derived.append((offset + step.step * NS_PER_STEP, PROGRESS_TOPIC, msgspec.json.encode(progress)))
    # derived messages of a step come before the recorded ones of the same time, as the recorder writes them
    merged = sorted(
        [(t, 0, i, topic, data) for i, (t, topic, data) in enumerate(derived)]
        + [(t, 1, i, topic, data) for i, (t, topic, data) in enumerate(out)]
    )
    return [(t, topic, data) for t, _k, _i, topic, data in merged]


class EpisodePlayer:
    """The playhead: what is sent when, under the app's play, pause, seek and speed requests."""

    def __init__(self, timeline: Timeline, log: Any, *, speed: float = 1.0, playing: bool = False) -> None:
        self.timeline = timeline
        self.log = log  # log(topic, payload, time)
        self.speed = speed
        self.playing = playing
        self.time = timeline.start
        self._episode = 0
        self._index = 0  # next message of the current episode to send
        self.lock = threading.Lock()

    @property
    def ended(self) -> bool:
        return (
            self.time >= self.timeline.end
            and self._episode == len(self.timeline.entries) - 1
            and self._index >= len(self.timeline.messages(self._episode))
        )

    def seek(self, t: int) -> None:
        """Move the playhead to ``t`` (clamped to the timeline) and send the messages at ``t``."""
        t = max(self.timeline.start, min(self.timeline.end, int(t)))
        self.time = t
        self._episode = self.timeline.episode_at(t)
        times = [m[0] for m in self.timeline.messages(self._episode)]
        self._index = bisect.bisect_left(times, t)
        self._send_until(t)

    def resend(self, topic: str) -> None:
        """Send again the latest message of ``topic`` at or before the playhead (its current state)."""
        messages = self.timeline.messages(self._episode)
        for when, name, data in reversed(messages[: self._index]):
            if name == topic:
                self.log(topic, data, when)
                return

    def advance(self, seconds: float) -> None:
        """Move the playhead ``seconds`` of wall time at the current speed, sending what it passes."""
        if not self.playing:
            return
        self.time = min(self.timeline.end, self.time + int(seconds * 1e9 * self.speed))
        self._send_until(self.time)
        if self.ended:
            self.playing = False

    def _send_until(self, t: int) -> None:
        while True:
            messages = self.timeline.messages(self._episode)
            while self._index < len(messages) and messages[self._index][0] <= t:
                when, topic, data = messages[self._index]
                self.log(topic, data, when)
                self._index += 1
            if self._index < len(messages) or self._episode + 1 >= len(self.timeline.entries):
                return
            if self.timeline.entries[self._episode + 1].start > t:
                return
            self._episode += 1
            self._index = 0


class ClientLog(logging.Handler):
    """Where the Foxglove SDK's complaints about clients go while serving: each on one line with its
    control characters escaped (a client's text is quoted in them: it must not drive the terminal),
    at most ``burst`` lines per ``window`` seconds, then one line counting what was held back — a
    client that floods the server with bad messages cannot flood the terminal."""

    def __init__(self, stream: Any = None, *, burst: int = 10, window: float = 10.0) -> None:
        super().__init__(logging.WARNING)
        self.stream = stream if stream is not None else sys.stderr
        self.burst, self.window = burst, window
        self.started, self.lines, self.held = 0.0, 0, 0

    def emit(self, record: logging.LogRecord) -> None:
        now = time.monotonic()
        if now - self.started >= self.window:
            self.flush_held()
            self.started, self.lines = now, 0
        if self.lines >= self.burst:
            self.held += 1
            return
        self.lines += 1
        try:
            text = record.getMessage()
        except Exception:  # a record whose arguments do not format
            text = str(record.msg)
        self._write(f"foxglove: {one_line(text)[:500]}")

    def flush_held(self) -> None:
        if self.held:
            self._write(f"foxglove: {self.held} more messages about clients held back in the last {self.window:g} s")
            self.held = 0

    def _write(self, line: str) -> None:
        try:
            self.stream.write(line + "\n")
            self.stream.flush()
        except (OSError, ValueError):
            pass  # a closed stderr must not stop the server


@contextmanager
def _client_log() -> Iterator[ClientLog]:
    """The ``foxglove`` loggers routed to a :class:`ClientLog` for as long as the server runs."""
    logger = logging.getLogger("foxglove")
    handler = ClientLog()
    saved = logger.propagate, logger.level
    logger.addHandler(handler)
    logger.propagate = False
    if logger.level == logging.NOTSET or logger.level < logging.WARNING:
        logger.setLevel(logging.WARNING)
    try:
        yield handler
    finally:
        handler.flush_held()
        logger.removeHandler(handler)
        logger.propagate, level = saved[0], saved[1]
        logger.setLevel(level)


def serve(
    paths: Sequence[Path],
    *,
    host: str = "127.0.0.1",
    port: int = 8765,
    speed: float = 1.0,
    play: bool = False,
    ready: Any = None,
    stop: threading.Event | None = None,
) -> None:
    """Serve the episodes under ``paths`` until ``stop`` is set (or Ctrl-C).

    Args:
        paths: episode files or folders.
        host, port: where to listen (localhost by default; port 0 picks a free one).
        speed: playback speed at start (1: one step per second).
        play: start playing at once instead of waiting for the app's play button.
        ready: called with the server once it listens (``server.port`` is the port).
        stop: set it to stop the server.

    Raises:
        ReplayError: no episode, an unreadable one, a bad speed, or the extra is not installed.
    """
    if not speed > 0:
        raise ReplayError(f"{parameter('speed')} must be positive, got {speed}")
    try:
        import foxglove
        import websockets  # noqa: F401 - the bridge for clients of the former subprotocol name
        from foxglove.websocket import Capability, PlaybackCommand, PlaybackState, PlaybackStatus, ServerListener
    except ImportError:
        raise ReplayError("replay serve needs the Foxglove SDK: pip install 'groundhog[foxglove]'") from None
    timeline = build_timeline(paths)
    context = foxglove.Context()
    channels = {
        topic: foxglove.Channel(
            topic,
            message_encoding="json",
            context=context,
            schema=foxglove.Schema(name=name, encoding="jsonschema", data=schema),
        )
        for topic, (name, schema) in timeline.channels.items()
    }
    player = EpisodePlayer(
        timeline, lambda topic, data, t: channels[topic].log(data, log_time=t), speed=speed, playing=play
    )

    def state(request_id: str | None, did_seek: bool) -> PlaybackState:
        status = (
            PlaybackStatus.Ended
            if player.ended
            else (PlaybackStatus.Playing if player.playing else PlaybackStatus.Paused)
        )
        return PlaybackState(
            status=status,
            current_time=player.time,
            playback_speed=player.speed,
            did_seek=did_seek,
            request_id=request_id,
        )

    class Listener(ServerListener):
        def on_subscribe(self, client, channel):
            if channel.topic in STATE_TOPICS:  # a late joiner sees the state at the playhead at once
                with player.lock:
                    player.resend(channel.topic)

        def on_playback_control_request(self, request):
            with player.lock:
                if request.playback_speed and request.playback_speed > 0:
                    player.speed = float(request.playback_speed)
                did_seek = request.seek_time is not None
                if did_seek:
                    player.seek(request.seek_time)
                player.playing = request.playback_command == PlaybackCommand.Play and not player.ended
                return state(request.request_id, did_seek)

    with _client_log():
        server = foxglove.start_server(  # on a private port: clients reach it through the bridge
            name="groundhog replay",
            host="127.0.0.1",
            port=0,
            context=context,
            server_listener=Listener(),
            capabilities=[Capability.Time, Capability.PlaybackControl],
            playback_time_range=(timeline.start, timeline.end),
            message_backlog_size=65536,
        )
        bridge = SubprotocolBridge(host, port, server.port)
        try:
            bridge.start()
        except ReplayError:
            server.stop()
            raise
        stop = stop or threading.Event()
        # Ctrl-C (and a polite kill) ends the loop between ticks, so the server always stops cleanly.
        main = threading.current_thread() is threading.main_thread()
        previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)} if main else {}
        if ready is not None:
            ready(Listening(host, bridge.port))
        was_playing = player.playing
        last = time.monotonic()
        try:
            while not stop.is_set():
                time.sleep(_TICK)
                now = time.monotonic()
                with player.lock:
                    player.advance(now - last)
                    server.broadcast_time(player.time)
                    if was_playing and not player.playing:  # reached the end
                        server.broadcast_playback_state(state("", False))
                    was_playing = player.playing
                last = now
        finally:
            bridge.stop()
            server.stop()
            for s, handler in previous.items():
                signal.signal(s, handler)
