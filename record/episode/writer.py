"""Write one episode (one trial) as an MCAP file, atomically.

The records are built by Groundhog's own lean MCAP writer (:class:`record.episode.container.McapFile`,
checked in the tests against the ``mcap`` library's reader and the TypeScript ``@mcap/core`` one):
chunked, zstd-compressed, CRCs on (chunks, data section and summary), with message, chunk,
attachment and metadata indexes and a summary section. Record
order in the file: header, metadata ``episode``, attachments (``scenario.toml``, ``map.txt``),
chunks of messages, metadata ``summary`` — so the summary is the last record of the data section.

The file is written as ``NAME.mcap.partial``; :meth:`EpisodeWriter.finish` flushes, fsyncs and
renames it to ``NAME.mcap``, so a file under its final name is always complete. A crash leaves the
``.partial`` file, whose complete chunks :func:`record.episode.salvage_episode` can recover.
"""

from __future__ import annotations

import ctypes
import io
import os
import sys
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any, BinaryIO

import msgspec
import numpy as np
from mcap.well_known import MessageEncoding, SchemaEncoding

from ..version import CODE_VERSION
from .confine import open_new_file
from .container import CHUNK_SIZE, McapFile
from .gym_spaces import REFINED_SCHEMAS, gym_note_of, step_schema
from .layout import final_path, partial_path
from .metadata import encode_metadata
from .schema import NS_PER_STEP, TOPICS, EpisodeInfo, EpisodeSummary, Step, json_schema

__all__ = ["EpisodeWriter", "commit_episodes", "first_message_runs", "message_bounds", "write_partial"]

#: The most messages a ``batch`` writer holds before writing them (a long trial's memory stays small).
BATCH_MESSAGES = 4096


def _allowed_types(typ: Any) -> tuple[type, ...]:
    args = typing.get_args(typ)
    return tuple(args) if args else (typ,)


class EpisodeWriter:
    """Typed, atomic writer of one episode.

    Args:
        path: final path of the episode (``.mcap``).
        info: the ``episode`` metadata record.
        attachments: name → (media type, bytes), written in the given order.
        chunk_size: uncompressed bytes of messages after which a chunk is closed.
        flush_every_step: close a chunk after every step, so a crash loses at most the
            unfinished step (for live recording; costs compression).
        partial: where to write until the episode is complete (default ``NAME.mcap.partial``).
        batch: keep the messages of :meth:`write` and encode and frame them together
            (:meth:`write_many`) every :data:`BATCH_MESSAGES` messages, before anything else is
            written and when the episode finishes — the same file, with less work per message
            (not with ``flush_every_step``, whose point is to write each step at once).
    """

    def __init__(
        self,
        path: Path,
        info: EpisodeInfo,
        *,
        attachments: Mapping[str, tuple[str, bytes]],
        chunk_size: int = CHUNK_SIZE,
        flush_every_step: bool = False,
        partial: Path | None = None,
        batch: bool = False,
    ) -> None:
        if batch and flush_every_step:
            raise ValueError("batch and flush_every_step exclude each other: a batch is written when it is full")
        self.path = Path(path)
        self.partial = Path(partial) if partial is not None else partial_path(self.path)
        self.info = info
        self._attachments = dict(attachments)
        self._chunk_size = chunk_size
        self._flush_every_step = flush_every_step
        self._stream: BinaryIO | None = None
        self._writer: McapFile | None = None
        self._channels: dict[str, int] = {}
        self._types: dict[str, tuple[type, ...]] = {}
        self._encoder = msgspec.json.Encoder()
        self._finished = False
        self._pending: list[tuple[str, msgspec.Struct, int]] | None = [] if batch else None

    # -- lifecycle ---------------------------------------------------------------------------
    def __enter__(self) -> EpisodeWriter:
        self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if not self._finished:
            self.abort()

    def open(self, *, in_memory: bool = False) -> None:
        """Create the ``.partial`` file and write the header, ``episode`` and attachments; with
        ``in_memory`` write them to memory instead (:meth:`finish_bytes` returns the file)."""
        if in_memory:
            self._stream = io.BytesIO()
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            # never through a link a dataset brought (record.episode.confine)
            self._stream = os.fdopen(open_new_file(self.partial), "wb")
        writer = McapFile(self._stream, library=CODE_VERSION, chunk_size=self._chunk_size)
        writer.start(profile="")
        writer.add_metadata("episode", encode_metadata(self.info))
        for name, (media_type, data) in self._attachments.items():
            writer.add_attachment(name, media_type, data)
        self._writer = writer

    def abort(self) -> None:
        """Close the file without finishing it; the ``.partial`` file stays for salvage."""
        if self._stream is not None and not self._stream.closed:
            self._stream.close()

    # -- messages ----------------------------------------------------------------------------
    def _channel(self, topic: str, message: Any) -> int:
        channel_id = self._channels.get(topic)
        if channel_id is not None:
            return channel_id
        try:
            name, typ = TOPICS[topic]
        except KeyError:
            raise ValueError(f"unknown topic {topic!r}; known topics: {', '.join(TOPICS)}") from None
        if not isinstance(message, _allowed_types(typ)):
            raise TypeError(f"topic {topic} carries {name}, got a {type(message).__name__} message")
        return self._register(topic)

    def schema(self, topic: str) -> tuple[str, bytes]:
        """The name and JSON Schema of ``topic``'s channel in this episode (a Gymnasium episode's
        own spaces refine its step schema).

        Raises:
            ValueError: unknown topic.
        """
        try:
            name, typ = TOPICS[topic]
        except KeyError:
            raise ValueError(f"unknown topic {topic!r}; known topics: {', '.join(TOPICS)}") from None
        if name in REFINED_SCHEMAS:  # the episode's own spaces refine it (record.episode.gym_spaces)
            note = gym_note_of(self.path, {k: v for k, (_media, v) in self._attachments.items()})
            return name, step_schema(note["observation_space"], note["action_space"])
        return name, json_schema(typ, title=name)

    def _register(self, topic: str) -> int:
        """Register the schema and channel of ``topic`` (at its first message)."""
        name, data = self.schema(topic)
        typ = TOPICS[topic][1]
        assert self._writer is not None, "open() the writer first"
        schema_id = self._writer.register_schema(name=name, encoding=SchemaEncoding.JSONSchema, data=data)
        channel_id = self._writer.register_channel(
            topic=topic, message_encoding=MessageEncoding.JSON, schema_id=schema_id
        )
        self._channels[topic] = channel_id
        self._types[topic] = _allowed_types(typ)
        return channel_id

    @property
    def attachments(self) -> dict[str, tuple[str, bytes]]:
        """The episode's attachments: name → (media type, bytes), in the order they are written."""
        return self._attachments

    @property
    def chunk_size(self) -> int:
        """Uncompressed bytes of messages after which a chunk is closed."""
        return self._chunk_size

    @property
    def flushes_every_step(self) -> bool:
        """Whether :meth:`end_step` closes a chunk (``flush_every_step``)."""
        return self._flush_every_step

    def write(self, topic: str, message: msgspec.Struct, step: int) -> None:
        """Log ``message`` on ``topic`` at simulated time ``step`` seconds.

        Raises:
            ValueError: unknown topic.
            TypeError: the message type is not the topic's type.
        """
        pending = self._pending
        if pending is not None:  # refused at once, as without a batch; written with the batch
            types = self._types.get(topic)
            if types is None:
                if topic not in TOPICS:
                    raise ValueError(f"unknown topic {topic!r}; known topics: {', '.join(TOPICS)}")
                types = self._types[topic] = _allowed_types(TOPICS[topic][1])
            if not isinstance(message, types):
                raise TypeError(f"topic {topic} carries {TOPICS[topic][0]}, got a {type(message).__name__} message")
            pending.append((topic, message, step))
            if len(pending) >= BATCH_MESSAGES:
                self._write_pending()
            return
        channel_id = self._channel(topic, message)
        if not isinstance(message, self._types[topic]):
            raise TypeError(f"topic {topic} carries {TOPICS[topic][0]}, got a {type(message).__name__} message")
        t = step * NS_PER_STEP
        assert self._writer is not None
        self._writer.add_message(channel_id, t, self._encoder.encode(message))

    def _write_pending(self) -> None:
        """Write the messages a ``batch`` writer holds (before anything else goes into the file)."""
        pending = self._pending
        if pending:
            self._pending = []
            self.write_many(pending)

    def write_many(self, messages: Sequence[tuple[str, msgspec.Struct, int]]) -> None:
        """Log ``(topic, message, step)`` messages in order, encoded in one pass; the file is the same
        as from :meth:`write` for each in turn.

        Raises:
            ValueError: unknown topic.
            TypeError: a message type is not its topic's type.
        """
        if not messages:
            return
        if self._pending:
            self._write_pending()
        topics, codes, steps, text = self.encode(messages)
        lines, ends, starts = message_bounds(text)
        self.write_encoded_many(topics, codes, steps, lines, ends, starts=starts)

    def encode(
        self, messages: Sequence[tuple[str, msgspec.Struct, int]]
    ) -> tuple[list[str], np.ndarray, np.ndarray, bytes]:
        """``(topic, message, step)`` messages checked and encoded in one pass, as
        :meth:`write_many` writes them: the topics in the order they first appear, each message's
        topic code and step, and the JSON text, each message ended by a newline
        (:func:`message_bounds`).

        Raises:
            ValueError: an unknown topic.
            TypeError: a message type is not its topic's type.
        """
        if not messages:
            return [], np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), b""
        names, structs, steps = zip(*messages, strict=True)  # three columns, at C speed
        code_of = {topic: code for code, topic in enumerate(dict.fromkeys(names))}  # first-appearance order
        for topic, kind in dict.fromkeys(zip(names, map(type, structs), strict=True)):  # each topic's types, once
            declared = TOPICS.get(topic)
            if declared is None:
                raise ValueError(f"unknown topic {topic!r}; known topics: {', '.join(TOPICS)}")
            if not issubclass(kind, _allowed_types(declared[1])):
                raise TypeError(f"topic {topic} carries {declared[0]}, got a {kind.__name__} message")
        codes = np.fromiter(map(code_of.__getitem__, names), dtype=np.int64, count=len(names))
        text = self._encoder.encode_lines(structs)
        return list(code_of), codes, np.array(steps, dtype=np.int64), text

    def write_encoded(self, topic: str, data: bytes, step: int) -> None:
        """Log a message of ``topic`` already encoded as JSON (by compiled code that writes exactly
        what the topic's type encodes; :mod:`record.episode.compiled.swarm_json`)."""
        self._write_pending()
        channel_id = self._channels.get(topic)
        if channel_id is None:
            channel_id = self._register(topic)
        assert self._writer is not None
        self._writer.add_message(channel_id, step * NS_PER_STEP, data)

    def write_encoded_many(
        self,
        topics: Sequence[str],
        topic_codes: np.ndarray,
        steps: np.ndarray,
        data: np.ndarray,
        ends: np.ndarray,
        *,
        starts: np.ndarray | None = None,
    ) -> None:
        """Log many messages already encoded as JSON, in order: message m is
        ``data[ends[m - 1]:ends[m]]`` (from 0 for the first) — or ``data[starts[m]:ends[m]]`` — on topic
        ``topics[topic_codes[m]]``, at step ``steps[m]``. The file is the same as from
        :meth:`write_encoded` for each in turn."""
        if self._flush_every_step:
            raise ValueError("write_encoded_many cannot close a chunk after every step")
        self._write_pending()
        assert self._writer is not None
        if starts is None:
            starts = np.concatenate(([0], ends[:-1])).astype(np.int64)
        channel_of = np.zeros(len(topics), dtype=np.int64)
        for a, b, code in first_message_runs(topic_codes):
            topic = topics[code]
            channel = self._channels.get(topic)
            channel_of[code] = channel if channel is not None else self._register(topic)
            channels = channel_of[topic_codes[a:b]]
            self._writer.add_messages(channels, steps[a:b] * NS_PER_STEP, data, starts[a:b], ends[a:b])

    def write_step(self, step: Step, t: int, more_agents_json: bytes = b"") -> None:
        """Log a ``/step`` message whose agent list continues with pre-encoded entries.

        ``more_agents_json`` is comma-separated JSON of further :class:`AgentStep` entries (the
        replayed agents of Groundhog Day, encoded once per frame); the bytes written are exactly
        those of encoding the Step with every agent.
        """
        if not more_agents_json:
            self.write("/step", step, t)
            return
        self._write_pending()
        channel_id = self._channel("/step", step)
        if not isinstance(step, Step) or not step.agents:
            raise TypeError("write_step needs a Step with at least one agent")
        data = self._encoder.encode(step)
        assert data.endswith(b"]}") and self._writer is not None
        self._writer.add_message(channel_id, t * NS_PER_STEP, data[:-2] + b"," + more_agents_json + b"]}")

    def end_step(self) -> None:
        """Mark the end of a world step (closes the chunk when ``flush_every_step``)."""
        if self._flush_every_step and self._writer is not None and self._stream is not None:
            self._writer.flush()
            self._stream.flush()  # Python's buffer to the OS, then the OS's to the disk
            os.fsync(self._stream.fileno())

    def finish(self, summary: EpisodeSummary, *, defer_commit: bool = False) -> Path:
        """Write ``summary`` last and close the file.

        By default the file is fsynced and renamed to its final name, which is returned. With
        ``defer_commit`` it stays ``.partial`` and that path is returned: pass a batch of them to
        :func:`commit_episodes`, which fsyncs each, renames them and fsyncs their folders (a crash
        before that leaves ``.partial`` files, never a half episode under a real name).
        """
        assert self._writer is not None and self._stream is not None, "open() the writer first"
        self._write_pending()
        self._writer.add_metadata("summary", encode_metadata(summary))  # closes the open chunk
        self._writer.finish()
        self._stream.flush()
        if not defer_commit:
            os.fsync(self._stream.fileno())
        self._stream.close()
        self._finished = True
        if defer_commit:
            return self.partial
        os.replace(self.partial, self.path)
        return self.path

    def finish_bytes(self, summary: EpisodeSummary) -> bytes:
        """Write ``summary`` last and return the whole file (a writer opened ``in_memory``); for
        :func:`write_partial` to put on disk."""
        stream = self._stream
        assert self._writer is not None and isinstance(stream, io.BytesIO), "open(in_memory=True) the writer first"
        self._write_pending()
        self._writer.add_metadata("summary", encode_metadata(summary))  # closes the open chunk
        self._writer.finish()
        self._finished = True
        return stream.getvalue()


def message_bounds(text: bytes) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Messages encoded one per line (:meth:`EpisodeWriter.encode`): the text as bytes, and where
    each message ends (its newline) and starts — they are read where they lie, between the newlines."""
    lines = np.frombuffer(text, dtype=np.uint8)
    ends = np.flatnonzero(lines == 10)  # JSON text never holds a raw newline: one ends each message
    starts = np.empty_like(ends)
    if ends.size:
        starts[0] = 0
        starts[1:] = ends[:-1] + 1
    return lines, ends, starts


def first_message_runs(codes: np.ndarray) -> list[tuple[int, int, int]]:
    """Messages (by their topic codes) in runs that each begin at a code's first message — where
    its channel is registered, as :meth:`EpisodeWriter.write` does — as ``(start, stop, code)``."""
    if not codes.size:
        return []
    values, firsts = np.unique(codes, return_index=True)
    order = np.argsort(firsts)
    cuts = firsts[order].tolist()
    return list(zip(cuts, [*cuts[1:], int(codes.size)], values[order].tolist(), strict=True))


def write_partial(path: Path, data: bytes) -> Path:
    """Write a finished episode's bytes as ``path``'s ``.partial`` file (never through a link), for
    :func:`commit_episodes`; returns the ``.partial`` path."""
    partial = partial_path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with os.fdopen(open_new_file(partial), "wb") as stream:
        stream.write(data)
    return partial


def commit_episodes(partials: list[Path]) -> list[Path]:
    """Make finished ``.partial`` episodes durable, then rename each to its final name and make the
    renames durable.

    Each file is ``fsync``-ed, then renamed, then each folder ``fsync``-ed — or, for a batch of at
    least :data:`SYNCFS_BATCH` files on one Linux file system, the whole file system is synced
    once before the renames and once after (``syncfs``, which reports write-back errors since Linux
    5.8): on ext4 a third of the cost per file from a batch of five (BENCHMARKS.md)."""
    if not partials:
        return []
    folders = list(dict.fromkeys(p.parent for p in partials))
    syncfs = _syncfs() if len(partials) >= SYNCFS_BATCH else None
    if syncfs is not None and len({os.stat(folder).st_dev for folder in folders}) == 1:
        fd = os.open(folders[0], os.O_RDONLY)
        try:
            _check(syncfs(fd))  # every file's data and size on disk, then the names
            done = _rename(partials)
            _check(syncfs(fd))
        finally:
            os.close(fd)
        return done
    for partial in partials:
        fd = os.open(partial, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    done = _rename(partials)
    for folder in folders:
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    return done


#: The smallest batch :func:`commit_episodes` syncs as a whole file system (below it, a ``fsync``
#: per file costs less: measured on ext4, 844 µs against 1,056 µs for one file, 477 against 222 µs
#: a file for five).
SYNCFS_BATCH = 4
_SYNCFS: list = []


def _syncfs() -> Any:
    """libc's ``syncfs`` (Linux), or None."""
    if not _SYNCFS:
        function = None
        if sys.platform.startswith("linux"):
            try:
                function = ctypes.CDLL(None, use_errno=True).syncfs
                function.argtypes = [ctypes.c_int]
                function.restype = ctypes.c_int
            except (OSError, AttributeError):
                function = None
        _SYNCFS.append(function)
    return _SYNCFS[0]


def _check(result: int) -> None:
    if result != 0:
        error = ctypes.get_errno()
        raise OSError(error, f"syncfs: {os.strerror(error)}")


def _rename(partials: list[Path]) -> list[Path]:
    done = []
    for partial in partials:
        final = final_path(partial)
        os.replace(partial, final)
        done.append(final)
    return done
