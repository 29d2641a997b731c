"""The verdict on episode files: ``groundhog datasets validate``, the catalog's status and what
``merge`` and ``split`` accept all come from here, so they cannot disagree.

A complete file is ``ok`` when :func:`check_episode` accepts it — structure, CRCs,
every message against its type, and the content checks of :mod:`record.episode.checks` — and no
earlier file (in path order) holds the same episode id; otherwise ``invalid`` with a one-line
reason. A ``.partial`` file, or one without a summary, is ``incomplete``.

:func:`check_episode` is everything :func:`record.episode.read_episode` checks plus CRCs present,
every message decoded against its type, contiguous steps, consistent agents, and the content checks
of :mod:`record.episode.checks` (identity, the summary recomputed, the rules every trial obeys).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from functools import partial
from operator import attrgetter
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import EpisodeError, IncompleteEpisodeError
from ..workers import worker_context
from .checks import TABLE_FIELDS, TASK_CODES, check_content, step_arrays
from .confine import NOT_IN_DATASET, is_link
from .container.message_list import on_channels
from .layout import PARTIAL_SUFFIX
from .reader import STEP_TOPICS, Episode, read_episode
from .schema import CONTENTS, NS_PER_STEP, EpisodeInfo, EpisodeSummary, Step

__all__ = [
    "Verdict",
    "check_episode",
    "checked_episode",
    "mark_duplicates",
    "trusted_episode",
    "validate_files",
    "verdict",
    "verdicts",
]


@dataclass(frozen=True)
class Verdict:
    """What validation says of one file.

    Attributes:
        path: the file.
        status: ``ok``, ``invalid`` or ``incomplete``.
        reason: why it is not ``ok`` (one line), else None.
        info, summary: its records, when they could be read.
    """

    path: Path
    status: str
    reason: str | None = None
    info: EpisodeInfo | None = None
    summary: EpisodeSummary | None = None

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def check_episode(path: Path, *, compiled: bool = False) -> Episode:
    """Validate an episode completely (the check behind ``groundhog datasets validate``).

    ``compiled`` reads ``/step`` with the compiled parser when the file is in Groundhog's own
    encoding (same verdict, a few milliseconds less per episode; worth its start-up of about a
    second only for many files).

    Raises:
        EpisodeError: the first defect found, naming the topic, time and field where one applies.
    """
    return checked_episode(path, compiled=compiled)[0]


def checked_episode(path: Path, *, compiled: bool = False) -> tuple[Episode, Any]:
    """:func:`check_episode`, and the compiled parse of its ``/step`` messages when it made one
    (None otherwise): what :mod:`analyze` converts, so that it uses exactly the episodes validation
    accepts and parses their steps once."""
    path = Path(path)
    episode = read_episode(path, compiled=compiled)
    info = episode.info
    if info.content not in CONTENTS:
        raise EpisodeError(path, f"metadata 'episode' key 'content': {info.content!r} is not one of {list(CONTENTS)}")
    step_topic = STEP_TOPICS.get(info.world, "/step")
    ids: list[int] | None = None
    # Every message decoded strictly, one batch per topic (naming the first bad one if any); with
    # ``compiled``, /step in Groundhog's own encoding, every value in range, is parsed instead — a
    # parse that accepts only what the strict decoder accepts, and reads the same values.
    parsed = _parsed_steps(episode) if compiled and step_topic == "/step" else None
    decoded = {topic: episode.decode_all(topic) for topic in episode.topics if parsed is None or topic != "/step"}
    channels, log_times = episode._messages.channels(), episode._messages.log_times()
    off_step = np.flatnonzero(log_times % np.uint64(NS_PER_STEP))
    if off_step.size:
        k = int(off_step[0])
        topic_name = episode._channel_topics[int(channels[k])]
        raise EpisodeError(path, "log time is not a whole step", topic=topic_name, log_time=int(log_times[k]))
    times_of = {topic: log_times[on_channels(channels, episode._channels(topic))] for topic in episode.topics}
    events = list(zip(times_of.get("/events", np.zeros(0)).tolist(), decoded.get("/events", []), strict=True))
    if step_topic != "/step" and decoded.get("/step") and decoded.get(step_topic):
        raise EpisodeError(path, f"holds both /step and {step_topic} messages", topic="/step")
    topic = step_topic if decoded.get(step_topic) else "/step"
    steps = decoded.get(topic, [])
    times = times_of.get(topic, np.zeros(0, dtype=np.uint64))
    if parsed is not None:
        numbers = parsed.message_steps
    else:
        numbers = np.fromiter((m.step for m in steps), dtype=np.int64, count=len(steps))
    wrong = np.flatnonzero(
        (numbers != np.arange(len(numbers))) | (times != numbers.astype(np.uint64) * np.uint64(NS_PER_STEP))
    )
    if wrong.size:
        k = int(wrong[0])
        raise EpisodeError(
            path,
            f"steps are not contiguous: expected step {k}, found step {int(numbers[k])}",
            topic=topic,
            log_time=int(times[k]),
        )
    expected_step = len(numbers)
    table = None
    if topic == "/step":
        table = _agent_table(steps) if parsed is None else _parsed_table(parsed)
        if table is None:  # not every step holds as many agents as the first
            counts = [len(m.agents) for m in steps]
            k = next(k for k, c in enumerate(counts) if c != counts[0])
            found = [a.id for a in steps[k].agents]
            raise EpisodeError(
                path,
                f"agents changed: expected ids {[a.id for a in steps[0].agents]}, found {found}",
                topic=topic,
                log_time=int(times[k]),
            )
        id_table = table["id"]
        ids = [int(i) for i in id_table[0]] if len(id_table) else None
        real = int((table["virtual"][0] == 0).sum()) if len(id_table) else info.agents
        if real != info.agents:
            raise EpisodeError(
                path,
                f"episode declares {info.agents} agents, step 0 holds {real} real agents",
                topic=topic,
                log_time=int(times[0]),
            )
        changed = np.flatnonzero((id_table != id_table[:1]).any(axis=1))
        if changed.size:
            k = int(changed[0])
            raise EpisodeError(
                path,
                f"agents changed: expected ids {ids}, found {[int(i) for i in id_table[k]]}",
                topic=topic,
                log_time=int(times[k]),
            )
    assert episode.summary is not None
    if info.content == "summary-only":
        check_content(episode, None, events)
        if expected_step:
            raise EpisodeError(path, f"a 'summary-only' episode holds {expected_step} /step messages")
        if episode.summary.steps_run != info.steps:
            raise EpisodeError(path, f"episode declares {info.steps} steps; summary says {episode.summary.steps_run}")
        if len(episode.summary.agents) != info.agents:
            raise EpisodeError(
                path, f"episode declares {info.agents} agents; summary holds {len(episode.summary.agents)}"
            )
        return episode, parsed
    if info.world == "gymnasium":  # an environment may end a trial before its most steps
        if expected_step > info.steps or episode.summary.steps_run != expected_step:
            raise EpisodeError(
                path,
                f"episode declares at most {info.steps} steps; {topic} holds {expected_step}, "
                f"summary says {episode.summary.steps_run}",
            )
    elif expected_step != info.steps or episode.summary.steps_run != info.steps:
        raise EpisodeError(
            path,
            f"episode declares {info.steps} steps; /step holds {expected_step}, "
            f"summary says {episode.summary.steps_run}",
        )
    if ids is not None and [a.id for a in episode.summary.agents] != ids[: info.agents]:
        raise EpisodeError(path, "summary agents do not match the agents of /step")
    arrays = None
    if info.world != "traffic" and table is not None:
        arrays = step_arrays(table, info.agents)
        if info.content == "full" and arrays.action.size and arrays.action.min() < 0:
            t = int(np.argwhere(arrays.action < 0)[0][0])
            raise EpisodeError(
                path,
                "field agents[].action: -1 (not recorded) in an episode whose content is 'full'",
                topic="/step",
                log_time=t * NS_PER_STEP,
            )
    check_content(episode, arrays, events)
    return episode, parsed


_NUMBERS = tuple(f for f in TABLE_FIELDS if f != "task")


def _agent_table(steps: list[Step]) -> dict[str, np.ndarray] | None:
    """Every field the checks use of every agent of every step, as ``(steps, agents)`` arrays — or
    None when the steps do not all hold the same number of agents."""
    width = len(steps[0].agents) if steps else 0
    if any(len(s.agents) != width for s in steps):
        return None
    agents = [a for s in steps for a in s.agents]
    table = {
        name: np.fromiter(map(attrgetter(name), agents), dtype=np.int64, count=len(agents)).reshape(len(steps), width)
        for name in _NUMBERS
    }
    codes = (TASK_CODES.get(a.task or "", 0) for a in agents)
    table["task"] = np.fromiter(codes, dtype=np.int64, count=len(agents)).reshape(len(steps), width)
    return table


def trusted_episode(path: Path, *, topics: Iterable[str] | None = None) -> tuple[Episode, Any]:
    """An episode this user's own ``record`` wrote or already checked in full (the caller knows it
    by its sealed file identity): read — every CRC still checked, the chunks walked by compiled
    code — and its ``/step`` messages parsed, as :func:`checked_episode` returns it, without the
    content checks again. ``topics``: keep only these topics' messages (:func:`read_episode`).

    Raises:
        EpisodeError: the file does not read (it is then not the file that was checked).
    """
    episode = read_episode(Path(path), topics=topics, compiled=True)
    step_topic = STEP_TOPICS.get(episode.info.world, "/step")
    return episode, _parsed_steps(episode) if step_topic == "/step" else None


def _parsed_steps(episode: Episode) -> Any:
    """The ``/step`` messages by the compiled parser, if they are in Groundhog's own encoding, every
    value in its declared range and every step of as many agents as the first (else None: the
    strict decoder then reads them and names what is wrong)."""
    from .compiled.step_columns import parse_spans

    parsed = parse_spans(*episode.payload_spans("/step"))
    if parsed is None or not parsed.within_declared_ranges():
        return None
    if parsed.message_rows.size and (parsed.message_rows != parsed.message_rows[0]).any():
        return None
    return parsed


def _parsed_table(parsed: Any) -> dict[str, np.ndarray]:
    steps = parsed.message_rows.size
    width = int(parsed.message_rows[0]) if steps else 0
    return parsed_table(parsed.columns, parsed.tasks, steps, width)


def parsed_table(columns: np.ndarray, tasks: list[str | None], steps: int, width: int) -> dict[str, np.ndarray]:
    """The checks' table (:data:`record.episode.checks.foraging.TABLE_FIELDS`) from the compiled
    parser's columns (``tasks``: the names its task codes stand for)."""
    from .compiled.step_columns import COLUMNS

    table = {name: columns[COLUMNS.index("agent" if name == "id" else name)].reshape(steps, width) for name in _NUMBERS}
    ours = np.array([TASK_CODES.get(t or "", 0) for t in tasks] + [0], dtype=np.int64)  # −1 (null) → the last
    table["task"] = ours[columns[COLUMNS.index("task")]].reshape(steps, width)
    return table


def verdict(path: Path, *, compiled: bool = False) -> Verdict:
    """Validate one file (duplicates are a matter between files: :func:`mark_duplicates`);
    ``compiled``: see :func:`check_episode` (the same verdict)."""
    path = Path(path)
    if is_link(path):  # a dataset's episodes are its files; a link is never followed into one
        return Verdict(path, "invalid", NOT_IN_DATASET["link"])
    if path.name.endswith(PARTIAL_SUFFIX):
        reason = "an unfinished recording (.partial; `groundhog datasets validate --salvage` recovers it)"
        try:
            ep = read_episode(path, allow_incomplete=True)
        except EpisodeError:
            return Verdict(path, "incomplete", reason)
        return Verdict(path, "incomplete", reason, ep.info, ep.summary)
    try:
        ep = check_episode(path, compiled=compiled)
    except IncompleteEpisodeError as exc:
        return Verdict(path, "incomplete", exc.detail)
    except EpisodeError as exc:
        return Verdict(path, "invalid", str(exc).removeprefix(f"{path}: ").removeprefix(f"{path}:"))
    return Verdict(path, "ok", None, ep.info, ep.summary)


def mark_duplicates(verdicts: Iterable[Verdict]) -> Iterator[Verdict]:
    """The same verdicts, with every ``ok`` file whose episode id an earlier ``ok`` file (in
    order) already holds made ``invalid``."""
    seen: dict[str, Path] = {}
    for v in verdicts:
        if v.ok and v.info is not None:
            first = seen.setdefault(v.info.episode_id, v.path)
            if first != v.path:
                v = Verdict(
                    v.path,
                    "invalid",
                    f"duplicate episode id {v.info.episode_id!r} (also in {first})",
                    v.info,
                    v.summary,
                )
        yield v


#: From this many files on, validation runs in worker processes and reads /step compiled.
_MANY = 64


def verdicts(paths: Iterable[Path], *, workers: int | None = 1) -> Iterator[Verdict]:
    """:func:`verdict` of every file of ``paths``, in order (duplicates not marked); ``workers``
    processes (None: one per core) check the files in parallel."""
    files = [Path(p) for p in paths]
    n = (os.cpu_count() or 1) if workers is None else max(1, workers)
    check = partial(verdict, compiled=len(files) >= _MANY)  # the compiled /step parser pays off for many
    if n == 1 or len(files) < _MANY:
        yield from map(check, files)
        return
    with ProcessPoolExecutor(n, mp_context=worker_context()) as pool:
        yield from pool.map(check, files, chunksize=16)


def validate_files(paths: Iterable[Path], *, workers: int | None = 1) -> Iterator[Verdict]:
    """The verdict on every file of ``paths``, in order, duplicates marked (``datasets validate``)."""
    yield from mark_duplicates(verdicts(paths, workers=workers))
