"""A finished trial's episode file in parts, and the file built from them — by the helper, or by the
loop's own thread when there is no helper. The parts are what the loop's process must compute (it
holds the messages); everything else about the file is :func:`assemble`'s."""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import msgspec
import numpy as np
from mcap.well_known import MessageEncoding, SchemaEncoding

from ..episode.container import McapFile
from ..episode.metadata import encode_metadata
from ..episode.schema import NS_PER_STEP, EpisodeSummary
from ..episode.writer import EpisodeWriter, commit_episodes, first_message_runs, message_bounds, write_partial
from ..errors import RecordError
from ..version import CODE_VERSION

__all__ = ["Batch", "EpisodeParts", "assemble", "commit_parts", "episode_parts"]


class EpisodeParts(msgspec.Struct, array_like=True, frozen=True, forbid_unknown_fields=True):
    """A finished trial's episode file in parts — what :func:`assemble` needs to write it."""

    path: str  #: the episode's final path
    overwrite: bool  #: whether an episode already there may be replaced
    library: str  #: the MCAP header's library string
    chunk_size: int
    episode: dict[str, str]  #: the ``episode`` metadata record
    attachments: list[tuple[str, str, bytes]]  #: name, media type, bytes — in file order
    channels: list[tuple[str, str, bytes]]  #: topic, schema name, JSON Schema — in first-message order
    codes: bytes  #: each message's channel (index into ``channels``), int64 little-endian
    steps: bytes  #: each message's step, int64 little-endian
    text: bytes  #: the messages' JSON, each ended by a newline
    summary: dict[str, str]  #: the ``summary`` metadata record


def episode_parts(
    writer: EpisodeWriter,
    messages: Sequence[tuple[str, msgspec.Struct, int]],
    summary: EpisodeSummary,
    *,
    overwrite: bool,
) -> EpisodeParts:
    """The parts of the file ``writer`` (not opened) would write for ``messages`` and ``summary``
    — the messages checked against their topics and encoded here, in the caller's process.

    Raises:
        ValueError: an unknown topic.
        TypeError: a message type is not its topic's type.
    """
    topics, codes, steps, text = writer.encode(messages)
    return EpisodeParts(
        path=str(writer.path),
        overwrite=overwrite,
        library=CODE_VERSION,
        chunk_size=writer.chunk_size,
        episode=encode_metadata(writer.info),
        attachments=[(name, media, data) for name, (media, data) in writer.attachments.items()],
        channels=[(topic, *writer.schema(topic)) for topic in topics],
        codes=codes.astype("<i8", copy=False).tobytes(),
        steps=steps.astype("<i8", copy=False).tobytes(),
        text=text,
        summary=encode_metadata(summary),
    )


def assemble(parts: EpisodeParts) -> bytes:
    """The episode file of ``parts`` — byte for byte what :class:`EpisodeWriter` writes for the
    same messages (channels registered at their first message, messages in order).

    Raises:
        ValueError: the parts do not fit together (counts of codes, steps and messages; a code
            naming no channel).
    """
    lines, ends, starts = message_bounds(parts.text)
    codes = np.frombuffer(parts.codes, dtype="<i8")
    steps = np.frombuffer(parts.steps, dtype="<i8")
    if not (codes.size == steps.size == ends.size):
        raise ValueError(f"{parts.path}: {ends.size} messages, {codes.size} channel codes, {steps.size} steps")
    if codes.size and (int(codes.min()) < 0 or int(codes.max()) >= len(parts.channels)):
        raise ValueError(f"{parts.path}: a message's channel code is not one of its {len(parts.channels)} channels")
    stream = io.BytesIO()
    mcap = McapFile(stream, library=parts.library, chunk_size=parts.chunk_size)
    mcap.start(profile="")
    mcap.add_metadata("episode", parts.episode)
    for name, media_type, data in parts.attachments:
        mcap.add_attachment(name, media_type, data)
    # a channel is registered at its first message, as EpisodeWriter does; each run packed at once
    channel_of = np.zeros(len(parts.channels), dtype=np.int64)
    for a, b, code in first_message_runs(codes):
        topic, name, schema = parts.channels[code]
        schema_id = mcap.register_schema(name=name, encoding=SchemaEncoding.JSONSchema, data=schema)
        channel_of[code] = mcap.register_channel(
            topic=topic, message_encoding=MessageEncoding.JSON, schema_id=schema_id
        )
        mcap.add_messages(channel_of[codes[a:b]], steps[a:b] * NS_PER_STEP, lines, starts[a:b], ends[a:b])
    mcap.add_metadata("summary", parts.summary)  # closes the open chunk
    mcap.finish()
    return stream.getvalue()


class Batch:
    """Trials written as ``.partial`` files as they come, then committed together (two file-system
    syncs for the lot: :func:`~record.episode.writer.commit_episodes`)."""

    def __init__(self) -> None:
        self._written: dict[str, tuple[list[int], Path]] = {}  # final path → its trials' seqs, its partial
        self._replies: list[tuple[str, int, str]] = []

    def __len__(self) -> int:
        return len(self._written) + len(self._replies)

    def write(self, seq: int, parts: EpisodeParts) -> None:
        """Build and write trial ``seq``'s file as ``.partial`` (a trial written again before the
        commit replaces the earlier file: the path holds the later one)."""
        again = self._written.pop(parts.path, None)
        seqs = [*again[0], seq] if again is not None else [seq]
        try:
            path = Path(parts.path)
            if not parts.overwrite and path.exists():
                raise RecordError(f"{path} was recorded by someone else meanwhile: not replaced")
            self._written[parts.path] = (seqs, write_partial(path, assemble(parts)))
        except (OSError, ValueError, RecordError) as exc:
            if again is not None:  # its partial may be half rewritten: neither copy is committed
                again[1].unlink(missing_ok=True)
            self._replies.extend(("failed", s, _why(exc)) for s in seqs)

    def commit(self) -> list[tuple[str, int, str]]:
        """Commit what was written; a reply for each trial: ``("done", seq, path)`` or
        ``("failed", seq, why)``."""
        replies, self._replies = self._replies, []
        written, self._written = list(self._written.items()), {}
        if written:
            try:
                done = commit_episodes([partial for _path, (_seqs, partial) in written])
            except OSError as exc:
                replies.extend(("failed", s, _why(exc)) for _path, (seqs, _partial) in written for s in seqs)
            else:
                for (_path, (seqs, _partial)), final in zip(written, done, strict=True):
                    replies.extend(("done", s, str(final)) for s in seqs)
        return replies


def commit_parts(batch: Sequence[tuple[int, EpisodeParts]]) -> list[tuple[str, int, str]]:
    """Write and commit the episodes of ``batch`` (``(seq, parts)``) together (:class:`Batch`)."""
    written = Batch()
    for seq, parts in batch:
        written.write(seq, parts)
    return written.commit()


def _why(exc: BaseException) -> str:
    return str(exc) if isinstance(exc, RecordError) else f"{type(exc).__name__}: {exc}"
