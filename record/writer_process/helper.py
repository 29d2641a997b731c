"""The helper process: reads finished trials from standard input, commits them, answers on
standard output (``python -m record.writer_process``)."""

from __future__ import annotations

import os
import select
import signal
import sys
import time
from collections.abc import Sequence

import msgspec

from ..version import CODE_VERSION
from .frames import HURRY, Frames, frame
from .parts import Batch, EpisodeParts

__all__ = ["GATHER_SECONDS", "main"]


class _Answers:
    """The helper's answers to the loop's process — until nobody reads them (the process is gone:
    the trials it sent are committed all the same)."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        self.unread = False

    def send(self, replies: Sequence[object]) -> None:
        if self.unread:
            return
        view = memoryview(b"".join(frame(reply) for reply in replies))
        try:
            while view:
                view = view[os.write(self.fd, view) :]
        except BrokenPipeError:
            self.unread = True


#: How long the helper waits, after a trial arrives, for more to commit with it — unless the loop's
#: side waits for them (:data:`~record.writer_process.frames.HURRY`). A batch commits with two file
#: system syncs, whatever its size: committing as they come, a few trials at a time, the syncs and
#: the kernel's work behind them slowed the loop itself (BENCHMARKS.md).
GATHER_SECONDS = 0.05


def main(gather: float = GATHER_SECONDS) -> None:
    """The helper: read trials from standard input, commit them, answer on standard output."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the loop's process decides when to stop
    inp, out = sys.stdin.fileno(), sys.stdout.fileno()
    decode = msgspec.msgpack.Decoder(tuple[int, EpisodeParts]).decode
    answers = _Answers(out)
    answers.send([("ready", os.getpid(), CODE_VERSION)])
    frames = Frames(inp)
    batch = Batch()  # written as they come (the helper stays busy), committed at the gather's end
    deadline: float | None = None
    more = True
    while more:
        timeout = None if deadline is None else max(0.0, deadline - time.monotonic())
        hurry = False
        if select.select([inp], [], [], timeout)[0]:
            more = frames.read(block=False)
            for raw in frames.take():
                if raw == HURRY:
                    hurry = True
                    continue
                try:
                    seq, parts = decode(raw)
                except msgspec.DecodeError as exc:  # not from a recorder of this version: say so, go on
                    answers.send([("failed", -1, f"a frame the writer cannot read: {exc}")])
                    continue
                batch.write(seq, parts)
                if deadline is None:
                    deadline = time.monotonic() + gather
        if batch and (hurry or not more or (deadline is not None and time.monotonic() >= deadline)):
            answers.send(batch.commit())
            deadline = None
    # the loop's process closed the pipe (or died): whatever came whole is committed
