"""Strict reading, validation and salvage of episode files.

Every function here makes one linear pass over the file with ``mcap.stream_reader.StreamReader``
(CRCs of chunks and of the data section checked), so it reads a file from a dataset, a pipe or a
crashed recording the same way:

* :func:`read_episode` — the episode's records, typed, refusing unknown format or schema versions
  and reporting a file without ``summary`` as incomplete;
* :func:`check_episode` — everything :func:`read_episode` checks plus the summary CRC, every
  message decoded against its type, contiguous steps and consistent agents;
* :func:`salvage_episode` — the complete steps of a truncated ``.partial`` file.
"""

from __future__ import annotations

import io
import struct
import zlib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgspec
from mcap.exceptions import McapError
from mcap.records import Attachment, Channel, Chunk, DataEnd, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import CRCValidationError, StreamReader

from .errors import EpisodeError, IncompleteEpisodeError, UnsupportedFormatError
from .metadata import decode_metadata
from .schema import (
    EPISODE_FORMAT,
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
    "check_episode",
    "read_episode",
    "salvage_episode",
]

NS_PER_STEP = 1_000_000_000
_DECODERS: dict[str, msgspec.json.Decoder[Any]] = {
    name: msgspec.json.Decoder(typ) for name, typ in SCHEMAS.items()
}
_EXPECTED_SCHEMAS: dict[str, bytes] = {
    name: json_schema(typ, title=name) for name, typ in SCHEMAS.items()
}


@dataclass(frozen=True)
class RawMessage:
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
        raw: every message in file order, undecoded.
    """

    path: Path
    library: str
    info: EpisodeInfo
    summary: EpisodeSummary | None
    attachments: dict[str, bytes]
    topics: dict[str, str]
    raw: list[RawMessage] = field(repr=False)

    @property
    def complete(self) -> bool:
        return self.summary is not None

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

    def steps(self) -> list[Step]:
        """Every ``/step`` message, decoded, in time order."""
        return [msg for _, _, msg in self.messages(("/step",))]

    def scenario_text(self) -> str:
        return self.attachments["scenario.toml"].decode("utf-8")

    def map_text(self) -> str:
        return self.attachments["map.txt"].decode("utf-8")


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


@dataclass
class _Scan:
    header: Header | None = None
    records: list[Any] = field(default_factory=list)
    footer: Footer | None = None
    error: str | None = None


def _scan(data: bytes, *, stop_on_error: bool) -> _Scan:
    scan = _Scan()
    reader = StreamReader(io.BytesIO(data), validate_crcs=True, emit_chunks=False)
    try:
        for record in reader.records:
            if isinstance(record, Header):
                scan.header = record
            elif isinstance(record, Footer):
                scan.footer = record
            else:
                scan.records.append(record)
    except CRCValidationError as exc:
        scan.error = f"CRC mismatch: {exc}"
    except (McapError, EOFError, struct.error, ValueError, zlib.error, OverflowError) as exc:
        scan.error = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    except Exception as exc:  # zstd errors and the like surface as library-specific types
        scan.error = f"{type(exc).__name__}: {exc}"
    if scan.error is not None and not stop_on_error:
        return scan
    return scan


def _read_bytes(path: Path) -> bytes:
    try:
        return Path(path).read_bytes()
    except OSError as exc:
        raise EpisodeError(path, f"cannot read the file: {exc.strerror}") from None


def _describe_scan_error(error: str, data: bytes) -> str:
    if error.startswith("CRC mismatch"):
        return f"corrupted data: {error}"
    if not data.startswith(b"\x89MCAP0\r\n"):
        return "not an MCAP file (bad magic)"
    return f"truncated or corrupted file ({error}); run `groundhog datasets validate --salvage` to recover complete steps"


def _episode_info(path: Path, record: Any) -> EpisodeInfo:
    if not isinstance(record, Metadata) or record.name != "episode":
        found = (
            f"metadata {record.name!r}" if isinstance(record, Metadata) else type(record).__name__
        )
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
    if schema.data != _EXPECTED_SCHEMAS[schema.name]:
        raise EpisodeError(
            path, f"embedded schema {schema.name!r} differs from the one this reader declares"
        )


def _collect(path: Path, scan: _Scan, *, partial: bool) -> tuple[
    EpisodeInfo, dict[str, bytes], dict[str, str], list[RawMessage], EpisodeSummary | None
]:
    if scan.header is None or not scan.records:
        raise EpisodeError(path, "the file holds no records after the header")
    info = _episode_info(path, scan.records[0])
    schemas: dict[int, Schema] = {}
    channels: dict[int, tuple[str, str]] = {}
    attachments: dict[str, bytes] = {}
    messages: list[RawMessage] = []
    summary_record: Metadata | None = None
    for record in scan.records[1:]:
        if isinstance(record, DataEnd):
            break  # what follows is the summary section (repeated schemas, indexes)
        if summary_record is not None:
            raise EpisodeError(
                path, f"metadata 'summary' must be the last record, found {type(record).__name__} after it"
            )
        if isinstance(record, Schema):
            _check_schema(path, record)
            schemas[record.id] = record
        elif isinstance(record, Channel):
            schema = schemas.get(record.schema_id)
            if schema is None:
                raise EpisodeError(path, f"channel {record.topic} refers to unknown schema {record.schema_id}")
            expected = TOPICS.get(record.topic, (None,))[0]
            if expected != schema.name:
                raise EpisodeError(
                    path, f"topic {record.topic} carries schema {schema.name!r}, expected {expected!r}"
                )
            if record.message_encoding != "json":
                raise EpisodeError(path, f"topic {record.topic} has encoding {record.message_encoding!r}, expected 'json'")
            channels[record.id] = (record.topic, schema.name)
        elif isinstance(record, Message):
            try:
                topic = channels[record.channel_id][0]
            except KeyError:
                raise EpisodeError(path, f"message on unknown channel {record.channel_id}") from None
            messages.append(RawMessage(topic, record.log_time, record.data))
        elif isinstance(record, Attachment):
            attachments[record.name] = record.data
        elif isinstance(record, Metadata):
            if record.name != "summary":
                raise EpisodeError(path, f"unexpected metadata record {record.name!r}")
            summary_record = record
        elif isinstance(record, Chunk):
            pass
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
    if not partial:
        for name in ("scenario.toml", "map.txt"):
            if name not in attachments:
                raise EpisodeError(path, f"attachment {name!r} is missing")
    topics = {topic: name for topic, name in channels.values()}
    return info, attachments, topics, messages, summary


def read_episode(path: Path, *, allow_incomplete: bool = False) -> Episode:
    """Read an episode file strictly.

    Args:
        path: the ``.mcap`` file.
        allow_incomplete: return an episode without ``summary`` instead of raising.

    Raises:
        UnsupportedFormatError: unknown episode, summary or schema version.
        IncompleteEpisodeError: no ``summary`` record (unless ``allow_incomplete``).
        EpisodeError: any other structural defect (bad CRC, truncation, record order).
    """
    path = Path(path)
    data = _read_bytes(path)
    scan = _scan(data, stop_on_error=True)
    if scan.error is not None:
        # A readable prefix may still tell us the format version: refuse that first.
        if scan.records:
            _episode_info(path, scan.records[0])
        raise EpisodeError(path, _describe_scan_error(scan.error, data))
    info, attachments, topics, messages, summary = _collect(path, scan, partial=False)
    if summary is None and not allow_incomplete:
        raise IncompleteEpisodeError(
            path, "the episode is incomplete: it has no 'summary' record (the trial did not finish)"
        )
    library = scan.header.library if scan.header is not None else ""
    return Episode(path, library, info, summary, attachments, topics, messages)


def _check_summary_crc(path: Path, data: bytes, footer: Footer) -> None:
    if footer.summary_crc == 0 or footer.summary_start == 0:
        return
    end = len(data) - 8 - 4  # magic and the CRC field itself
    computed = zlib.crc32(data[footer.summary_start : end])
    if computed != footer.summary_crc:
        raise EpisodeError(
            path, f"corrupted summary section: CRC {computed:#010x} != recorded {footer.summary_crc:#010x}"
        )


def check_episode(path: Path) -> Episode:
    """Validate an episode completely (the check behind ``groundhog datasets validate``).

    Raises:
        EpisodeError: the first defect found, naming the topic, time and field where one applies.
    """
    path = Path(path)
    episode = read_episode(path)
    data = _read_bytes(path)
    scan_footer = _scan(data, stop_on_error=True).footer
    if scan_footer is not None:
        _check_summary_crc(path, data, scan_footer)
    info = episode.info
    expected_step = 0
    ids: list[int] | None = None
    for m in episode.raw:
        msg = episode.decode(m)
        if m.log_time % NS_PER_STEP:
            raise EpisodeError(path, "log time is not a whole step", topic=m.topic, log_time=m.log_time)
        if m.topic == "/step":
            if msg.step != expected_step or m.log_time != msg.step * NS_PER_STEP:
                raise EpisodeError(
                    path,
                    f"steps are not contiguous: expected step {expected_step}, found step {msg.step}",
                    topic=m.topic,
                    log_time=m.log_time,
                )
            step_ids = [a.id for a in msg.agents]
            if ids is None:
                ids = step_ids
                if len(ids) != info.agents:
                    raise EpisodeError(
                        path,
                        f"episode declares {info.agents} agents, step 0 holds {len(ids)}",
                        topic=m.topic,
                        log_time=m.log_time,
                    )
            elif step_ids != ids:
                raise EpisodeError(
                    path, f"agents changed: expected ids {ids}, found {step_ids}", topic=m.topic, log_time=m.log_time
                )
            expected_step += 1
    assert episode.summary is not None
    if expected_step != info.steps or episode.summary.steps_run != info.steps:
        raise EpisodeError(
            path,
            f"episode declares {info.steps} steps; /step holds {expected_step}, "
            f"summary says {episode.summary.steps_run}",
        )
    if ids is not None and [a.id for a in episode.summary.agents] != ids:
        raise EpisodeError(path, "summary agents do not match the agents of /step")
    return episode


def salvage_episode(path: Path) -> Salvage:
    """Recover the complete steps of an unfinished (``.partial``) recording by a linear scan.

    Raises:
        EpisodeError: when not even the ``episode`` record can be read.
    """
    path = Path(path)
    data = _read_bytes(path)
    scan = _scan(data, stop_on_error=False)
    detail = scan.error or "the file is complete"
    info, attachments, topics, messages, _summary = _collect(path, scan, partial=True)
    step_times = [m.log_time for m in messages if m.topic == "/step"]
    # Steps 0..n-1 have /step messages; step k's outcome is known once step k+1 was recorded.
    n = 0
    for t in step_times:
        if t != n * NS_PER_STEP:
            break
        n += 1
    complete = max(n - 1, 0) if _summary is None else n
    limit = complete * NS_PER_STEP
    kept = [m for m in messages if m.log_time < limit or (m.topic == "/step" and m.log_time == limit)]
    return Salvage(path, info, attachments, topics, kept, complete, detail)
