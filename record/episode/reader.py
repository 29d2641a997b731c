"""Strict reading and salvage of episode files (their validation: :mod:`record.episode.validation`).

Every function here makes one linear pass over the file (:mod:`record.episode.container.mcap_scan`:
every CRC the file carries is checked — chunks, attachments, data section, summary), so it reads a
file from a dataset, a pipe or a crashed recording the same way:

* :func:`read_episode` — the episode's records, typed, refusing unknown format or schema versions
  and reporting a file without ``summary`` as incomplete;
* :func:`salvage_episode` — the complete steps of a truncated ``.partial`` file.
"""

from __future__ import annotations

import mmap
import os
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from types import GenericAlias
from typing import Any, NamedTuple

import msgspec
import numpy as np
from mcap.records import Attachment, Channel, Metadata, Schema

from ..errors import DatasetPathError, EpisodeError, IncompleteEpisodeError, UnsupportedFormatError
from .confine import regular_file
from .container import ScanResult, scan
from .container.message_list import MessageList
from .gym_spaces import REFINED_SCHEMAS, check_gym_schema
from .metadata import decode_metadata
from .schema import (
    EPISODE_FORMAT,
    NS_PER_STEP,
    SCHEMAS,
    SUMMARY_FORMAT,
    TOPICS,
    EpisodeInfo,
    EpisodeSummary,
    Step,
    json_schema,
)

__all__ = [
    "Episode",
    "RawMessage",
    "Salvage",
    "read_episode",
    "salvage_episode",
]

#: The topic with one message per step, for worlds whose steps are not ``/step``.
STEP_TOPICS = {"traffic": "/traffic/step", "gymnasium": "/gym/step"}
_DECODERS: dict[str, msgspec.json.Decoder[Any]] = {name: msgspec.json.Decoder(typ) for name, typ in SCHEMAS.items()}
_LIST_DECODERS: dict[str, msgspec.json.Decoder[Any]] = {
    name: msgspec.json.Decoder(GenericAlias(list, (typ,))) for name, typ in SCHEMAS.items()
}


class RawMessage(NamedTuple):
    """An undecoded message: topic, log time (ns) and JSON bytes."""

    topic: str
    log_time: int
    data: bytes


@dataclass
class Episode:
    """The records of one episode file.

    Attributes:
        path: the file.
        library: the writer named in the MCAP header.
        info: the ``episode`` record.
        summary: the ``summary`` record, or None for an incomplete episode.
        attachments: name → bytes (``scenario.toml``, ``map.txt``).
        topics: topic → schema name.
    """

    path: Path
    library: str
    info: EpisodeInfo
    summary: EpisodeSummary | None
    attachments: dict[str, bytes]
    topics: dict[str, str]
    _messages: MessageList = field(repr=False)
    _channel_topics: dict[int, str] = field(repr=False)
    #: Records and sections whose CRC field is 0 (not computed, so not checked).
    missing_crcs: tuple[str, ...] = ()

    @property
    def raw(self) -> list[RawMessage]:
        """Every message in file order, undecoded."""
        topic_of = self._channel_topics
        return [RawMessage(topic_of[c], t, d) for c, t, d in self._messages]

    def payloads(self, topic: str) -> list[bytes]:
        """The JSON payloads of ``topic`` in file order."""
        return self._messages.payloads(self._channels(topic))

    def payload_spans(self, topic: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The JSON payloads of ``topic`` in file order as ``(bytes as uint8, starts, ends)``: spans
        of the decompressed chunks where the compiled walk found them (no copy), else joined."""
        return self._messages.spans(self._channels(topic))

    def _channels(self, topic: str) -> set[int]:
        return {c for c, t in self._channel_topics.items() if t == topic}

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[tuple[str, int, Any]]:
        """``(topic, log_time_ns, message)`` in file order, decoded strictly."""
        wanted = None if topics is None else set(topics)
        for m in self.raw:
            if wanted is None or m.topic in wanted:
                yield m.topic, m.log_time, self.decode(m)

    def decode(self, m: RawMessage) -> Any:
        """Decode one message with the type of its topic's schema.

        Raises:
            EpisodeError: naming the topic, time and field that does not match.
        """
        try:
            return _DECODERS[self.topics[m.topic]].decode(m.data)
        except msgspec.ValidationError as exc:
            raise EpisodeError(self.path, str(exc), topic=m.topic, log_time=m.log_time) from None
        except msgspec.DecodeError as exc:
            raise EpisodeError(
                self.path, f"message is not valid JSON: {exc}", topic=m.topic, log_time=m.log_time
            ) from None

    def timed(self, topic: str) -> list[tuple[int, Any]]:
        """``(log time, message)`` of every message of ``topic``, decoded strictly in one pass."""
        times = self._messages.times(self._channels(topic)).tolist()
        return list(zip(times, self.decode_all(topic), strict=True))

    def steps(self) -> list[Step]:
        """Every ``/step`` message, decoded, in file (= time) order."""
        return self.decode_all("/step")

    def decode_all(self, topic: str) -> list[Any]:
        """Every message of ``topic``, decoded strictly in one pass (fast path for analysis)."""
        payloads = self.payloads(topic)
        if not payloads:
            return []
        name = self.topics[topic]
        try:
            return _LIST_DECODERS[name].decode(b"[" + b",".join(payloads) + b"]")
        except (msgspec.ValidationError, msgspec.DecodeError):
            # Decode one by one to name the offending message.
            return [self.decode(m) for m in self.raw if m.topic == topic]

    def scenario_text(self) -> str:
        return self.attachments["scenario.toml"].decode("utf-8")

    def map_text(self) -> str:
        """The episode's map (``map.txt``).

        Raises:
            EpisodeError: the episode has none (a traffic or Gymnasium episode: its world has no map).
        """
        data = self.attachments.get("map.txt")
        if data is None:
            raise EpisodeError(
                self.path, f"has no map: a {self.info.world} episode (what needs one draws the foraging worlds)"
            )
        return data.decode("utf-8")


@dataclass(frozen=True)
class Salvage:
    """What a linear scan recovered from an unfinished recording.

    Attributes:
        info: the ``episode`` record.
        attachments: the attachments found.
        messages: the messages of the complete steps (log time < ``steps`` seconds).
        steps: number of complete steps recovered: steps whose outcome is known because the
            ``/step`` message of the following step was written.
        detail: why the scan stopped.
    """

    path: Path
    info: EpisodeInfo
    attachments: dict[str, bytes]
    topics: dict[str, str]
    messages: list[RawMessage]
    steps: int
    detail: str


# -- scanning --------------------------------------------------------------------------------------


#: Files up to this size are read into memory; larger ones are mapped (pages read as scanned).
_MAP_FROM = 16 << 20


@contextmanager
def _contents(path: Path) -> Iterator[bytes | mmap.mmap]:
    """The bytes of a regular file, read (small) or mapped (large); anything but a regular file of
    an episode's size is refused before a byte is read (:func:`record.episode.confine.regular_file`)."""
    try:
        fd, size = regular_file(path)
    except DatasetPathError as exc:
        raise EpisodeError(path, exc.detail) from None
    except OSError as exc:
        raise EpisodeError(path, f"cannot read the file: {exc.strerror}") from None
    try:
        if size == 0:
            yield b""
        elif size < _MAP_FROM:
            chunks, left = [], size
            while left > 0:
                chunk = os.read(fd, left)
                if not chunk:
                    break
                chunks.append(chunk)
                left -= len(chunk)
            yield b"".join(chunks)
        else:
            with mmap.mmap(fd, size, access=mmap.ACCESS_READ) as mapped:
                yield mapped
    except OSError as exc:
        raise EpisodeError(path, f"cannot read the file: {exc.strerror}") from None
    finally:
        os.close(fd)


def _episode_info(path: Path, record: Any) -> EpisodeInfo:
    if not isinstance(record, Metadata) or record.name != "episode":
        if isinstance(record, Metadata):
            found = f"metadata {record.name!r}"
        elif isinstance(record, tuple):
            found = "a message"
        else:
            found = type(record).__name__
        raise EpisodeError(path, f"the first record must be metadata 'episode', found {found}")
    fmt = record.metadata.get("format")
    if fmt != EPISODE_FORMAT:
        raise UnsupportedFormatError(
            path, f"episode format {fmt!r} is not supported; this reader reads {EPISODE_FORMAT!r}"
        )
    try:
        return decode_metadata(EpisodeInfo, record.metadata, record_name="episode")
    except ValueError as exc:
        raise EpisodeError(path, str(exc)) from None


#: The attachments an episode may hold (each at most once).
ATTACHMENTS = ("scenario.toml", "map.txt", "import.json", "gym.json")
#: The attachments each world's episodes must hold (the foraging worlds: their scenario and map).
_REQUIRED = {"traffic": ("scenario.toml",), "gymnasium": ("scenario.toml", "gym.json")}
#: The most schemas and channels an episode declares (it has one per topic, and a dozen topics).
MAX_SCHEMAS = 64
MAX_CHANNELS = 256
#: The largest embedded schema read (ours are a few kB).
MAX_SCHEMA_BYTES = 1 << 20


def _without_descriptions(value: Any) -> Any:
    """A JSON Schema with every ``description`` left out (what it says, not what it allows)."""
    if isinstance(value, dict):
        return {k: _without_descriptions(v) for k, v in value.items() if k != "description"}
    if isinstance(value, list):
        return [_without_descriptions(v) for v in value]
    return value


@lru_cache(maxsize=64)
def _schema_allows(name: str, data: bytes) -> bool:
    """Whether the embedded schema ``data`` allows exactly what this format's schema ``name``
    allows (the same constraints; a docstring may have changed since)."""
    ours = json_schema(SCHEMAS[name], title=name)
    if data == ours:
        return True
    try:
        theirs = msgspec.json.decode(data)
    except (msgspec.DecodeError, RecursionError):
        return False
    return bool(_without_descriptions(theirs) == _without_descriptions(msgspec.json.decode(ours)))


def _check_schema(path: Path, schema: Schema) -> None:
    if schema.name not in SCHEMAS:
        family = schema.name.rsplit("/", 1)[0]
        known = [n for n in SCHEMAS if n.rsplit("/", 1)[0] == family]
        if known:
            raise UnsupportedFormatError(
                path, f"schema {schema.name!r} is not supported; this reader reads {known[0]!r}"
            )
        raise EpisodeError(path, f"unknown schema {schema.name!r}")
    if schema.encoding != "jsonschema":
        raise EpisodeError(path, f"schema {schema.name!r} has encoding {schema.encoding!r}, expected 'jsonschema'")
    if len(schema.data) > MAX_SCHEMA_BYTES:
        raise EpisodeError(
            path, f"embedded schema {schema.name!r} is {len(schema.data):,} bytes, beyond any schema of this format"
        )
    try:
        title = msgspec.json.decode(schema.data).get("title")
    except (msgspec.DecodeError, AttributeError, RecursionError):
        raise EpisodeError(path, f"embedded schema {schema.name!r} is not a JSON Schema object") from None
    if title != schema.name:
        raise EpisodeError(path, f"embedded schema {schema.name!r} has title {title!r}")
    if schema.name in REFINED_SCHEMAS:  # checked against the episode's own spaces (check_gym_schema)
        return
    if not _schema_allows(schema.name, bytes(schema.data)):
        raise EpisodeError(
            path,
            f"embedded schema {schema.name!r} differs from this format's: it allows other messages than "
            "the format does (a reader checking messages against it would be misled)",
        )


def _add_schema(path: Path, record: Schema, schemas: dict[int, Schema], refined: bytes | None) -> bytes | None:
    """Check and keep a schema record; the ``/gym/step`` schema seen so far (it is checked against
    the episode's own spaces once the attachments are read)."""
    if len(schemas) >= MAX_SCHEMAS and record.id not in schemas:
        raise EpisodeError(path, f"more than {MAX_SCHEMAS} schemas: an episode has one per topic")
    _check_schema(path, record)
    schemas[record.id] = record
    if record.name not in REFINED_SCHEMAS:
        return refined
    if refined is not None and refined != bytes(record.data):
        raise EpisodeError(path, f"two different schemas {record.name!r}")
    return bytes(record.data)


def _check_attachments(
    path: Path, info: EpisodeInfo, attachments: dict[str, bytes], refined: bytes | None, *, partial: bool
) -> None:
    """The attachments the episode's world needs are there; a refined schema fits its spaces."""
    if not partial and info.content != "summary-only":  # a legacy results file records no configuration
        for name in _REQUIRED.get(info.world, ("scenario.toml", "map.txt")):
            if name not in attachments:
                raise EpisodeError(path, f"attachment {name!r} is missing")
    if refined is not None:
        check_gym_schema(path, refined, attachments)


def _add_attachment(path: Path, record: Attachment, attachments: dict[str, bytes]) -> None:
    if record.name not in ATTACHMENTS:
        raise EpisodeError(path, f"an attachment named {record.name!r}: an episode holds only {', '.join(ATTACHMENTS)}")
    if record.name in attachments:
        raise EpisodeError(path, f"two attachments named {record.name!r}: which one is the episode's?")
    attachments[record.name] = record.data


def _collect(
    path: Path, scan: ScanResult, *, partial: bool
) -> tuple[
    EpisodeInfo,
    dict[str, bytes],
    dict[str, str],
    MessageList,
    dict[int, str],
    EpisodeSummary | None,
]:
    if scan.header is None or not (scan.records or scan.messages):
        raise EpisodeError(path, "the file holds no records after the header")
    if not scan.records or scan.records[0][0] != 0:
        raise EpisodeError(path, "the first record must be metadata 'episode', found a message")
    info = _episode_info(path, scan.records[0][1])
    schemas: dict[int, Schema] = {}
    channels: dict[int, str] = {}
    channel_start: dict[int, int] = {}
    topics: dict[str, str] = {}
    attachments: dict[str, bytes] = {}
    messages = scan.messages
    summary_record: Metadata | None = None
    refined: bytes | None = None  # the /gym/step schema, built from the spaces in gym.json
    for before, record in scan.records[1:]:
        if isinstance(record, Schema):
            refined = _add_schema(path, record, schemas, refined)
        elif isinstance(record, Channel):
            schema = schemas.get(record.schema_id)
            if schema is None:
                raise EpisodeError(path, f"channel {record.topic} refers to unknown schema {record.schema_id}")
            expected = TOPICS.get(record.topic, (None,))[0]
            if expected != schema.name:
                raise EpisodeError(path, f"topic {record.topic} carries schema {schema.name!r}, expected {expected!r}")
            if record.message_encoding != "json":
                raise EpisodeError(
                    path, f"topic {record.topic} has encoding {record.message_encoding!r}, expected 'json'"
                )
            if channels.get(record.id, record.topic) != record.topic:
                raise EpisodeError(
                    path, f"channel {record.id} is declared for {channels[record.id]} and again for {record.topic}"
                )
            if record.id not in channels and len(channels) >= MAX_CHANNELS:
                raise EpisodeError(path, f"more than {MAX_CHANNELS} channels: an episode has one per topic")
            channels[record.id] = record.topic
            channel_start.setdefault(record.id, before)
            topics[record.topic] = schema.name
        elif isinstance(record, Attachment):
            _add_attachment(path, record, attachments)
        elif isinstance(record, Metadata):
            if record.name != "summary":
                raise EpisodeError(path, f"unexpected metadata record {record.name!r}")
            if summary_record is not None:
                raise EpisodeError(path, "two metadata 'summary' records")
            # Groundhog writes it last, but where it sits is the container's business: a file
            # rewritten by MCAP tools (re-chunked, recovered) may hold it before its last chunk.
            summary_record = record
    # Every message must be on a channel declared before it (each channel's first message).
    first_at = messages.first_indexes()
    undeclared = [c for c, k in first_at.items() if c not in channel_start or k < channel_start[c]]
    if undeclared:
        channel_id = min(undeclared)
        raise EpisodeError(
            path, f"message on undeclared channel {channel_id}", log_time=messages[first_at[channel_id]][1]
        )
    summary = None
    if summary_record is not None:
        fmt = summary_record.metadata.get("format")
        if fmt != SUMMARY_FORMAT:
            raise UnsupportedFormatError(
                path, f"summary format {fmt!r} is not supported; this reader reads {SUMMARY_FORMAT!r}"
            )
        try:
            summary = decode_metadata(EpisodeSummary, summary_record.metadata, record_name="summary")
        except ValueError as exc:
            raise EpisodeError(path, str(exc)) from None
    _check_attachments(path, info, attachments, refined, partial=partial)
    return info, attachments, topics, messages, channels, summary


def read_episode(
    path: Path, *, allow_incomplete: bool = False, topics: Iterable[str] | None = None, compiled: bool = False
) -> Episode:
    """Read an episode file strictly.

    Args:
        path: the ``.mcap`` file.
        allow_incomplete: return an episode without ``summary`` instead of raising.
        topics: keep only the messages of these topics (the others are checked by their chunks'
            CRCs, not decoded or kept: a reader that needs two topics of a swarm episode saves
            half the work); None keeps every message.
        compiled: walk the chunks' records by compiled code (the same episode, or the same error;
            :func:`record.episode.container.scan`): worth the compiler's start-up only for many files.

    Raises:
        UnsupportedFormatError: unknown episode, summary or schema version.
        IncompleteEpisodeError: no ``summary`` record (unless ``allow_incomplete``).
        EpisodeError: any other structural defect (bad CRC, truncation, record order).
    """
    path = Path(path)
    with _contents(path) as data:
        result = scan(data, topics=None if topics is None else frozenset(topics), compiled=compiled)
    if result.error is not None:
        # A readable prefix may still tell us the format version: refuse that first.
        if result.records and result.records[0][0] == 0:
            _episode_info(path, result.records[0][1])
        hint = ""
        if not result.data_end and path.name.endswith(".partial"):
            hint = "; `groundhog datasets validate --salvage` recovers its complete steps"
        raise EpisodeError(path, result.error + hint)
    info, attachments, topics, messages, channels, summary = _collect(path, result, partial=False)
    if summary is None and not allow_incomplete:
        raise IncompleteEpisodeError(
            path, "the episode is incomplete: it has no 'summary' record (the trial did not finish)"
        )
    library = result.header.library if result.header is not None else ""
    return Episode(path, library, info, summary, attachments, topics, messages, channels, tuple(result.missing_crcs))


def salvage_episode(path: Path) -> Salvage:
    """Recover the complete steps of an unfinished (``.partial``) recording by a linear scan.

    Raises:
        EpisodeError: when not even the ``episode`` record can be read.
    """
    path = Path(path)
    with _contents(path) as data:
        result = scan(data)
    detail = result.error or "the file is complete"
    info, attachments, topics, tuples, channels, _summary = _collect(path, result, partial=True)
    messages = [RawMessage(channels[c], t, d) for c, t, d in tuples]
    step_topic = STEP_TOPICS.get(info.world, "/step")
    step_times = [m.log_time for m in messages if m.topic == step_topic]
    # Steps 0..n-1 have /step messages; step k's outcome is known once step k+1 was recorded —
    # or, in a live recording, once its /real/outcome was (written with the step itself).
    n = 0
    for t in step_times:
        if t != n * NS_PER_STEP:
            break
        n += 1
    outcomes = {m.log_time for m in messages if m.topic == "/real/outcome"}
    last_known = n > 0 and (n - 1) * NS_PER_STEP in outcomes
    complete = n if _summary is not None or last_known else max(n - 1, 0)
    limit = complete * NS_PER_STEP
    kept = [m for m in messages if m.log_time < limit or (m.topic == step_topic and m.log_time == limit)]
    return Salvage(path, info, attachments, topics, kept, complete, detail)
