"""Rewrite an episode with the `mcap` library, changing what a forger would change; and rewrite a
solved-policy cache file the same way.

The result is a well-formed file with correct CRCs (and, resealed, a correct sha256): only its
content lies.
"""

from __future__ import annotations

import io
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import msgspec
import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from record.episode import EpisodeInfo, EpisodeSummary, decode_metadata, encode_metadata
from record.run import policy_cache
from record.seal import seal_file

#: A change of one message: ``(topic, log time, payload)`` → the new payload, or None to drop it.
Payload = Callable[[str, int, bytes], bytes | None]


def _same(topic: str, log_time: int, data: bytes) -> bytes | None:
    return data


def forge(
    src: Path,
    dst: Path,
    *,
    info: Callable[[EpisodeInfo], EpisodeInfo] | None = None,
    summary: Callable[[EpisodeSummary], EpisodeSummary] | None = None,
    payload: Payload = _same,
    attachments: Callable[[str, bytes], bytes] | None = None,
    extra_attachments: tuple[tuple[str, str, bytes], ...] = (),
    schemas: Callable[[str, bytes], bytes] | None = None,
    publish_offset: int = 0,
    resummarize: bool = False,
    compression: CompressionType = CompressionType.ZSTD,
    chunk_size: int = 1 << 20,
    summary_first: bool = False,
    chunked: bool = True,
) -> Path:
    """Copy ``src`` to ``dst`` through the `mcap` library's writer, passing the episode and summary
    records, every message payload, every attachment and embedded schema through the given changes.

    ``extra_attachments`` are written before the file's own (a forged copy first); ``publish_offset``
    moves every message's publish time off its log time; ``resummarize`` makes the summary again
    from the forged steps and events with Groundhog's own function, as a careful forger would (the
    final state kept, or as ``summary`` changed it)."""
    with open(src, "rb") as f:
        reader = make_reader(f)
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        files = [(a.name, a.media_type, a.data) for a in reader.iter_attachments()]
        messages = list(reader.iter_messages(log_time_order=False))
    episode = decode_metadata(EpisodeInfo, metadata["episode"], record_name="episode")
    closing = decode_metadata(EpisodeSummary, metadata["summary"], record_name="summary")
    if info is not None:
        episode = info(episode)
    if summary is not None:
        closing = summary(closing)
    out = io.BytesIO()
    writer = Writer(out, compression=compression, chunk_size=chunk_size, use_chunking=chunked)
    writer.start(profile="", library="forged with the mcap library")
    writer.add_metadata("episode", encode_metadata(episode))
    for name, media, data in extra_attachments:
        writer.add_attachment(create_time=0, log_time=0, name=name, media_type=media, data=data)
    kept_files = []
    for name, media, data in files:
        data = attachments(name, data) if attachments is not None else data
        kept_files.append((name, data))
        writer.add_attachment(create_time=0, log_time=0, name=name, media_type=media, data=data)
    forged: list[tuple[str, int, bytes]] = []
    schema_ids: dict[int, int] = {}
    channels: dict[int, int] = {}
    body = []
    for schema, channel, message in messages:
        if schema.id not in schema_ids:
            text = schemas(schema.name, schema.data) if schemas is not None else schema.data
            schema_ids[schema.id] = writer.register_schema(schema.name, schema.encoding, text)
        if channel.id not in channels:
            channels[channel.id] = writer.register_channel(
                channel.topic, channel.message_encoding, schema_ids[schema.id], dict(channel.metadata)
            )
        data = payload(channel.topic, message.log_time, message.data)
        if data is not None:
            body.append((channels[channel.id], message, data))
            forged.append((channel.topic, message.log_time, data))
    if resummarize:
        closing = _summary_of(forged, closing, dict(kept_files))
    if summary_first:
        writer.add_metadata("summary", encode_metadata(closing))
    for channel_id, message, data in body:
        writer.add_message(channel_id, message.log_time, data, message.publish_time + publish_offset, message.sequence)
    if not summary_first:
        writer.add_metadata("summary", encode_metadata(closing))
    writer.finish()
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.write_bytes(out.getvalue())
    return dst


def _summary_of(messages: list[tuple[str, int, bytes]], old: EpisodeSummary, files: dict[str, bytes]) -> EpisodeSummary:
    """The summary Groundhog's own function makes of the (forged) steps and events."""
    from policies import HomeArea
    from record.config import parse_map
    from record.episode import Event, Step, summarize

    steps = [msgspec.json.decode(d, type=Step) for t, _lt, d in messages if t == "/step"]
    events = [msgspec.json.decode(d, type=Event) for t, _lt, d in messages if t == "/events"]
    if not steps or "map.txt" not in files:
        return old
    final = [(a.final_x, a.final_y, a.final_has_food, a.final_battery) for a in old.agents]
    home = HomeArea(parse_map(files["map.txt"].decode()).home)
    return summarize(steps, events, final, home, salvaged=old.salvaged)  # type: ignore[arg-type]


def replace(struct: Any, **changes: Any) -> Any:
    """A copy of a frozen record with ``changes``."""
    return msgspec.structs.replace(struct, **changes)


def at_step(topic: str, step: int, change: Callable[[dict], dict]) -> Payload:
    """A payload change: the message of ``topic`` at ``step``, as JSON, through ``change``."""

    def edit(t: str, log_time: int, data: bytes) -> bytes | None:
        if t != topic or log_time != step * 1_000_000_000:
            return data
        return msgspec.json.encode(change(msgspec.json.decode(data)))

    return edit


def rewrite_cache_file(path, change, *, reseal: bool, seal: bool = False) -> None:
    """Change the arrays of a cache file; ``reseal`` also recomputes the manifest's sha256 (a forger
    who knows the format); ``seal`` also seals it with this user's key (what only the user can do: a
    damaged file of their own, which the checks behind the seal must still catch)."""
    with np.load(path, allow_pickle=False) as f:
        arrays = {name: f[name].copy() for name in f.files}
    change(arrays)
    if reseal:
        manifest = json.loads(str(arrays["manifest"][()]))
        manifest["sha256"] = policy_cache._digest({k: v for k, v in arrays.items() if k != "manifest"})
        arrays["manifest"] = np.array(json.dumps(manifest))
    np.savez(path, **arrays)
    if seal:
        seal_file(path)
