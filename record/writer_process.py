"""Episode files made and committed in a process of their own — the recorders' writer.

A recorder (:mod:`envs.recorder`) lives inside someone's agent loop, on the loop's thread: what it
spends per trial is taken from the loop. Encoding a trial's messages has to happen there (they are
the environment's objects), but building the MCAP file around them (framing, zstd, indexes,
summary) and putting it on disk (create, write, ``fsync``, rename) need only bytes. Done on a thread
of the same process, that work waited for the interpreter lock after every call into the kernel and
so ran almost only when the loop stopped (BENCHMARKS.md, "the recorder's writer process"). It runs
here instead, in a helper process — ``python -m record.writer_process`` — fed through a pipe:

* the loop's side, :class:`WriterProcess` (one per process, shared by every recorder in it, started
  with the first), sends each finished trial as :class:`EpisodeParts` — the ``episode`` and
  ``summary`` metadata, the attachments, each channel's schema, the messages' JSON text, their
  channels and steps — without waiting for the helper (what the pipe does not take yet waits in
  memory, up to :data:`MAX_BACKLOG` bytes; then the loop waits);
* the helper builds each file exactly as :class:`~record.episode.writer.EpisodeWriter` writes it
  (:func:`assemble` — the same bytes; the tests compare them), writes it as ``.partial``, commits
  what arrived together (:func:`~record.episode.writer.commit_episodes`: ``fsync`` each file,
  rename, ``fsync`` the folder) and answers for each trial: committed, or why not.

Frames, both ways, are a little-endian u32 length and a MessagePack array: ``[seq, parts]`` to the
helper; ``["ready", pid, version]``, ``["done", seq, path]`` and ``["failed", seq, message]`` back.

Kills: the helper ignores SIGINT (Ctrl-C reaches the whole process group: the loop's process closes
its recorders, and the helper commits what it was sent) and ends at the end of its input — when the
loop's process dies, every trial it had sent whole is still committed and a frame cut short is
dropped: never half a file under an episode's name. When the helper dies, the recorders waiting for
it raise, naming the trials it did not commit. ``GROUNDHOG_EPISODE_WRITER=inline`` makes and commits
every file in the loop's own thread instead (no helper process; slower).
"""

from __future__ import annotations

import atexit
import io
import os
import select
import signal
import struct
import subprocess
import sys
import threading
from collections import deque
from collections.abc import Sequence
from itertools import pairwise
from pathlib import Path
from typing import ClassVar

import msgspec
import numpy as np
from mcap.well_known import MessageEncoding, SchemaEncoding

from .episode.container import McapFile
from .episode.metadata import encode_metadata
from .episode.schema import NS_PER_STEP, EpisodeSummary
from .episode.writer import EpisodeWriter, commit_episodes, message_bounds, write_partial
from .errors import RecordError
from .version import CODE_VERSION

__all__ = [
    "MAX_BACKLOG",
    "EpisodeParts",
    "WriterChannel",
    "WriterProcess",
    "assemble",
    "commit_parts",
    "episode_parts",
    "writer_channel",
]

#: Bytes of finished trials the loop's side holds while the helper catches up; beyond them the loop
#: waits for the pipe (the memory a fast loop takes stays bounded).
MAX_BACKLOG = 64 * 1024 * 1024
_LENGTH = struct.Struct("<I")
_ENVIRONMENT = "GROUNDHOG_EPISODE_WRITER"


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
    # a channel is registered at its first message, as EpisodeWriter does: the messages go in runs
    # between first appearances, each run packed at once (by NumPy: the helper loads no compiler)
    firsts = np.unique(codes, return_index=True)[1] if codes.size else np.zeros(0, dtype=np.int64)
    bounds = [*sorted(firsts.tolist()), int(codes.size)]
    channel_of = np.zeros(len(parts.channels), dtype=np.int64)
    for a, b in pairwise(bounds):
        topic, name, schema = parts.channels[int(codes[a])]
        schema_id = mcap.register_schema(name=name, encoding=SchemaEncoding.JSONSchema, data=schema)
        channel_of[int(codes[a])] = mcap.register_channel(
            topic=topic, message_encoding=MessageEncoding.JSON, schema_id=schema_id
        )
        mcap.add_messages(
            channel_of[codes[a:b]], steps[a:b] * NS_PER_STEP, lines, starts[a:b], ends[a:b], compiled=False
        )
    mcap.add_metadata("summary", parts.summary)  # closes the open chunk
    mcap.finish()
    return stream.getvalue()


def commit_parts(batch: Sequence[tuple[int, EpisodeParts]]) -> list[tuple[str, int, str]]:
    """Write and commit the episodes of ``batch`` (``(seq, parts)``) together; a reply for each:
    ``("done", seq, path)`` or ``("failed", seq, why)``."""
    replies: list[tuple[str, int, str]] = []
    partials: list[tuple[int, Path]] = []
    for seq, parts in batch:
        try:
            path = Path(parts.path)
            if not parts.overwrite and path.exists():
                raise RecordError(f"{path} was recorded by someone else meanwhile: not replaced")
            partials.append((seq, write_partial(path, assemble(parts))))
        except (OSError, ValueError, RecordError) as exc:
            replies.append(("failed", seq, _why(exc)))
    if partials:
        try:
            done = commit_episodes([partial for _seq, partial in partials])
        except OSError as exc:
            replies.extend(("failed", seq, _why(exc)) for seq, _partial in partials)
        else:
            replies.extend(("done", seq, str(path)) for (seq, _partial), path in zip(partials, done, strict=True))
    return replies


def _why(exc: BaseException) -> str:
    return str(exc) if isinstance(exc, RecordError) else f"{type(exc).__name__}: {exc}"


# -- the helper's side ------------------------------------------------------------------------------
class _Frames:
    """Length-prefixed frames read from a file descriptor."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        self.buffer = bytearray()
        self.ended = False

    def read(self, *, block: bool) -> bool:
        """Read what has arrived (with ``block``, wait for something first); False at end of input."""
        if block:
            chunk = os.read(self.fd, 1 << 20)
            if not chunk:
                self.ended = True
                return False
            self.buffer += chunk
        while not self.ended and select.select([self.fd], [], [], 0)[0]:
            chunk = os.read(self.fd, 1 << 20)
            if not chunk:
                self.ended = True
            self.buffer += chunk
        return not self.ended

    def take(self) -> list[bytes]:
        """The whole frames in the buffer (a frame cut short stays for the next read)."""
        frames, buffer, at = [], self.buffer, 0
        while len(buffer) - at >= _LENGTH.size:
            (n,) = _LENGTH.unpack_from(buffer, at)
            if len(buffer) - at - _LENGTH.size < n:
                break
            frames.append(bytes(buffer[at + _LENGTH.size : at + _LENGTH.size + n]))
            at += _LENGTH.size + n
        del buffer[:at]
        return frames


def _frame(message: object) -> bytes:
    payload = msgspec.msgpack.encode(message)
    return _LENGTH.pack(len(payload)) + payload


class _Answers:
    """The helper's answers to the loop's process — until nobody reads them (the process is gone:
    the trials it sent are committed all the same)."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        self.unread = False

    def send(self, replies: Sequence[object]) -> None:
        if self.unread:
            return
        view = memoryview(b"".join(_frame(reply) for reply in replies))
        try:
            while view:
                view = view[os.write(self.fd, view) :]
        except BrokenPipeError:
            self.unread = True


def main() -> None:
    """The helper: read trials from standard input, commit them, answer on standard output."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the loop's process decides when to stop
    inp, out = sys.stdin.fileno(), sys.stdout.fileno()
    decode = msgspec.msgpack.Decoder(tuple[int, EpisodeParts]).decode
    answers = _Answers(out)
    answers.send([("ready", os.getpid(), CODE_VERSION)])
    frames = _Frames(inp)
    while True:
        more = frames.read(block=True)  # a trial, and whatever else has arrived meanwhile: one batch
        batch = []
        for frame in frames.take():
            try:
                batch.append(decode(frame))
            except msgspec.DecodeError as exc:  # not from a recorder of this version: say so, go on
                answers.send([("failed", -1, f"a frame the writer cannot read: {exc}")])
        if batch:
            answers.send(commit_parts(batch))
        if not more:
            return  # the loop's process closed the pipe (or died): whatever came whole is committed


# -- the loop's side --------------------------------------------------------------------------------
class WriterChannel:
    """One recorder's share of the writer: what it sent, what got committed, what failed.

    Args:
        recorded: where the committed episodes are appended.
        writer: the helper to send trials to; None: make and commit each file at once, here.
    """

    def __init__(self, recorded: list[Path], writer: WriterProcess | None) -> None:
        self.recorded = recorded
        self._writer = writer
        self.pending: dict[int, str] = {}  # seq → the episode's path
        self.failures: list[str] = []

    def submit(self, parts: EpisodeParts) -> None:
        """Send a finished trial to be written and committed (returns at once)."""
        self._raise()
        writer = self._writer = self._writer.alive() if self._writer is not None else None
        if writer is None:
            for kind, _seq, detail in commit_parts([(0, parts)]):
                self.answer(kind, detail)
            self._raise()
        else:
            writer.submit(self, parts)

    def answer(self, kind: str, detail: str) -> None:
        """What became of a trial: ``"done"`` (``detail`` is its path) or ``"failed"`` (why)."""
        if kind == "done":
            self.recorded.append(Path(detail))
        else:
            self.failures.append(detail)

    def wait(self) -> None:
        """Wait until every trial sent is committed; raise if one was not."""
        if self._writer is not None:
            self._writer.wait(self)
        self._raise()

    def _raise(self) -> None:
        if self.failures:
            failures, self.failures = self.failures, []
            more = f" (and {len(failures) - 1} more)" if len(failures) > 1 else ""
            raise RecordError(failures[0] + more)


def writer_channel(recorded: list[Path]) -> WriterChannel:
    """A recorder's share of the process's writer — or, with ``GROUNDHOG_EPISODE_WRITER=inline``
    or where no helper can be started, a channel that commits each file at once."""
    inline = os.environ.get(_ENVIRONMENT, "") == "inline"
    return WriterChannel(recorded, None if inline else WriterProcess.shared())


class WriterProcess:
    """The helper process and the pipes to it, as the loop's process sees them (see the module).

    :meth:`shared` starts the process's helper once; :func:`writer_channel` gives a recorder its
    share. Thread-safe: recorders on several threads may share it.
    """

    _shared: ClassVar[WriterProcess | None] = None
    _shared_lock: ClassVar[threading.Lock] = threading.Lock()

    def __init__(self) -> None:
        env = dict(os.environ)
        root = str(Path(__file__).resolve().parent.parent)  # the helper imports this very package
        env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH", "")) if p)
        self._process = subprocess.Popen(
            [sys.executable, "-m", "record.writer_process"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            env=env,
            close_fds=True,
        )
        stdin, stdout = self._process.stdin, self._process.stdout
        assert stdin is not None and stdout is not None
        self._stdin, self._stdout = stdin, stdout
        self._to, self._from = stdin.fileno(), stdout.fileno()
        os.set_blocking(self._to, False)
        os.set_blocking(self._from, False)
        _widen_pipe(self._to)
        self._owner = os.getpid()
        self._lock = threading.RLock()
        self._backlog: deque[memoryview] = deque()
        self._backlog_bytes = 0
        self._replies = _Frames(self._from)
        self._decode = msgspec.msgpack.Decoder(tuple[str, int, str]).decode
        self._encode = msgspec.msgpack.Encoder().encode
        self._seq = 0
        self._waiting: dict[int, WriterChannel] = {}
        self.ended: str | None = None  # why the helper is gone, once it is
        self.pid = self._process.pid

    @classmethod
    def shared(cls) -> WriterProcess | None:
        """The process's helper (started on first use, again if it ended); None if none can be
        started (an interpreter without an executable to start)."""
        with cls._shared_lock:
            writer = cls._shared
            if writer is None or writer.ended is not None or writer._owner != os.getpid():
                if not sys.executable:
                    return None
                try:
                    writer = cls._shared = cls()
                except OSError:
                    return None
                atexit.register(writer.close)
            return writer

    def alive(self) -> WriterProcess | None:
        """This helper, or the process's new one if this one has ended."""
        if self.ended is None and self._owner == os.getpid():
            return self
        return WriterProcess.shared()

    def submit(self, channel: WriterChannel, parts: EpisodeParts) -> None:
        """Send ``parts`` on behalf of ``channel``; wait only if :data:`MAX_BACKLOG` is reached."""
        with self._lock:
            self._seq += 1
            self._waiting[self._seq] = channel
            channel.pending[self._seq] = parts.path
            payload = self._encode((self._seq, parts))
            frame = memoryview(_LENGTH.pack(len(payload)) + payload)
            self._backlog.append(frame)
            self._backlog_bytes += len(frame)
            self._pump()
            while self._backlog_bytes > MAX_BACKLOG and self.ended is None:
                self._await()

    def wait(self, channel: WriterChannel) -> None:
        """Until every trial ``channel`` sent is answered (or the helper is gone)."""
        with self._lock:
            self._pump()
            while channel.pending and self.ended is None:
                self._await()

    def close(self) -> None:
        """Send what is left, end the helper's input and wait until it has answered for all."""
        with self._lock:
            if self._owner != os.getpid():
                return
            while self._backlog and self.ended is None:
                self._await()
            self._stdin.close()
            while self.ended is None:
                self._await()

    # -- the pipes -----------------------------------------------------------------------------
    def _pump(self) -> None:
        """Send what the pipe takes and read what came back, without waiting."""
        backlog = self._backlog
        while backlog and not self._stdin.closed:
            try:
                n = os.write(self._to, backlog[0])
            except BlockingIOError:
                break
            except OSError:  # a broken pipe: the helper is gone (its last answers, then its end, tell)
                self._backlog_bytes = 0
                backlog.clear()
                self._stdin.close()
                break
            self._backlog_bytes -= n
            if n < len(backlog[0]):
                backlog[0] = backlog[0][n:]
                break
            backlog.popleft()
        if self.ended is None:
            more = self._replies.read(block=False)
            self._handle(self._replies.take())
            if not more:
                code = self._process.wait()
                self._gone("it ended" if code == 0 else f"it ended with exit code {code}")

    def _await(self) -> None:
        """Wait (up to a second) until a pipe can move, then move them."""
        select.select([self._from], [self._to] if self._backlog else [], [], 1.0)
        self._pump()

    def _handle(self, frames: list[bytes]) -> None:
        for frame in frames:
            kind, seq, detail = self._decode(frame)
            if kind == "ready":
                if detail != CODE_VERSION:
                    self._process.kill()
                    self._gone(f"it runs Groundhog {detail}, this process {CODE_VERSION}")
                continue
            channel = self._waiting.pop(seq, None)
            if channel is not None:
                channel.pending.pop(seq, None)
                channel.answer(kind, detail)
            elif seq == -1:  # a frame it could not read: a bug, not a user's mistake
                self._process.kill()
                self._gone(detail)

    def _gone(self, why: str) -> None:
        """The helper is gone: every trial not answered for is reported to its recorder."""
        if self.ended is not None:
            return
        self.ended = why = f"the episode writer process (pid {self.pid}): {why}"
        for seq, channel in self._waiting.items():
            path = channel.pending.pop(seq, "a trial")
            channel.failures.append(f"{path} was not recorded: {why}")
        self._waiting.clear()
        if not self._stdin.closed:
            self._stdin.close()
        self._stdout.close()
        if self._process.poll() is None:
            self._process.wait()


def _widen_pipe(fd: int) -> None:
    """Let the pipe to the helper hold about a second's trials (Linux: 1 MiB, its default limit)."""
    try:
        import fcntl

        fcntl.fcntl(fd, fcntl.F_SETPIPE_SZ, 1 << 20)
    except (ImportError, AttributeError, OSError):  # another system, or a lower limit: the default
        pass


def _forget_in_child() -> None:
    """After ``fork``: the child's recorders start a helper of their own (the parent's stays the
    parent's: its pipe is closed here so it still sees the end of its input)."""
    writer = WriterProcess._shared
    WriterProcess._shared = None
    WriterProcess._shared_lock = threading.Lock()
    if writer is not None:
        writer.ended = "the parent process's writer (this process was forked from it)"
        writer._stdin.close()
        writer._stdout.close()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_in_child)


if __name__ == "__main__":
    main()
