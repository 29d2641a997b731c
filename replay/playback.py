"""Play an episode's messages back in time order, as fast as possible or at a rate.

``groundhog replay play EPISODE --rate 1`` prints one JSON line per message at simulated speed
(one step per second); ``--rate 0`` prints them at once. :func:`play` is the same as an iterator.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import msgspec

from policies.errors import parameter
from record.episode import read_episode

from .errors import ReplayError

__all__ = ["play", "play_json_lines"]


def play(
    path: Path,
    *,
    rate: float = 0.0,
    start: int | None = None,
    end: int | None = None,
    topics: Iterable[str] | None = None,
    sleep: Callable[[float], None] = time.sleep,
) -> Iterator[tuple[str, int, Any]]:
    """``(topic, log_time_ns, message)`` of the episode in time order.

    Args:
        path: the episode.
        rate: playback speed relative to simulated time (1 = one step per second); 0 = no waiting.
        start, end: first and last step to play (inclusive).
        topics: only these topics.
        sleep: the clock's sleep (tests pass a fake).

    Raises:
        ReplayError: a negative rate or an unknown topic.
    """
    if rate < 0:
        raise ReplayError(f"{parameter('rate')} must be 0 or positive, got {rate}")
    ep = read_episode(path, allow_incomplete=True)
    wanted = None if topics is None else set(topics)
    if wanted is not None:
        unknown = wanted - set(ep.topics)
        if unknown:
            raise ReplayError(f"{path}: no topic {', '.join(sorted(unknown))}; topics: {', '.join(sorted(ep.topics))}")
    lo = None if start is None else start * 1_000_000_000
    hi = None if end is None else end * 1_000_000_000
    messages = sorted(
        (
            m
            for m in ep.raw
            if (wanted is None or m.topic in wanted)
            and (lo is None or m.log_time >= lo)
            and (hi is None or m.log_time <= hi)
        ),
        key=lambda m: m.log_time,
    )
    origin_log: int | None = None
    origin_clock = time.monotonic()
    for m in messages:
        if rate > 0:
            if origin_log is None:
                origin_log = m.log_time
            due = origin_clock + (m.log_time - origin_log) / 1e9 / rate
            wait = due - time.monotonic()
            if wait > 0:
                sleep(wait)
        yield m.topic, m.log_time, ep.decode(m)


def play_json_lines(path: Path, write: Callable[[str], Any], **options: Any) -> int:
    """Write every played message as a JSON line ``{"topic", "log_time", "message"}``; return the count."""
    encoder = msgspec.json.Encoder()
    n = 0
    for topic, log_time, message in play(path, **options):
        write(encoder.encode({"topic": topic, "log_time": log_time, "message": message}).decode() + "\n")
        n += 1
    return n
