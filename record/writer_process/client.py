"""The loop's side of the writer: the helper process of this process, the pipes to it, and each
recorder's share of it (or, without a helper, a share that commits each file at once)."""

from __future__ import annotations

import atexit
import os
import select
import subprocess
import sys
import threading
from collections import deque
from pathlib import Path
from typing import ClassVar

import msgspec

from ..errors import RecordError
from ..version import CODE_VERSION
from .frames import HURRY, LENGTH, Frames
from .helper import GATHER_SECONDS
from .parts import EpisodeParts, commit_parts

__all__ = ["MAX_BACKLOG", "WriterChannel", "WriterProcess", "writer_channel"]

#: Bytes of finished trials the loop's side holds while the helper catches up; beyond them the loop
#: waits for the pipe (the memory a fast loop takes stays bounded).
MAX_BACKLOG = 64 * 1024 * 1024
_ENVIRONMENT = "GROUNDHOG_EPISODE_WRITER"
#: The helper's program: this very package (its folder put first on the path only where the
#: interpreter would not find it — never in front of the standard library otherwise), then
#: ``python -m record.writer_process``'s main. A helper of another version is refused at its
#: first answer.
_ROOT = str(Path(__file__).resolve().parent.parent.parent)
_HELPER = (
    f"import sys\nif {_ROOT!r} not in sys.path: sys.path.insert(0, {_ROOT!r})\n"
    "from record.writer_process.helper import main\nmain(float(sys.argv[1]))\n"
)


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
        """Send a finished trial to be written and committed (returns at once). A trial that could
        not be committed is raised by the next :meth:`submit` or :meth:`wait` — also when the
        channel commits in this thread, so a recorder behaves alike either way."""
        self._raise()
        writer = self._writer = self._writer.alive() if self._writer is not None else None
        if writer is None:
            for kind, _seq, detail in commit_parts([(0, parts)]):
                self.answer(kind, detail)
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

    def __init__(self, gather: float = GATHER_SECONDS) -> None:
        self._process = subprocess.Popen(
            [sys.executable, "-c", _HELPER, repr(float(gather))],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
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
        self._replies = Frames(self._from)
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
            frame = memoryview(LENGTH.pack(len(payload)) + payload)
            self._backlog.append(frame)
            self._backlog_bytes += len(frame)
            self._pump()
            while self._backlog_bytes > MAX_BACKLOG and self.ended is None:
                self._await()

    def wait(self, channel: WriterChannel) -> None:
        """Until every trial ``channel`` sent is answered (or the helper is gone); the helper is
        told to commit at once instead of gathering more."""
        with self._lock:
            if channel.pending and self.ended is None:
                hurry = memoryview(LENGTH.pack(len(HURRY)) + HURRY)
                self._backlog.append(hurry)
                self._backlog_bytes += len(hurry)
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
