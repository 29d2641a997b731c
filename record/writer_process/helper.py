"""The helper process: reads finished trials from standard input, commits them, answers on
standard output (``python -m record.writer_process``)."""

from __future__ import annotations

import os
import signal
import sys
from collections.abc import Sequence

import msgspec

from ..version import CODE_VERSION
from .frames import Frames, frame
from .parts import EpisodeParts, commit_parts

__all__ = ["main"]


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


def main() -> None:
    """The helper: read trials from standard input, commit them, answer on standard output."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the loop's process decides when to stop
    inp, out = sys.stdin.fileno(), sys.stdout.fileno()
    decode = msgspec.msgpack.Decoder(tuple[int, EpisodeParts]).decode
    answers = _Answers(out)
    answers.send([("ready", os.getpid(), CODE_VERSION)])
    frames = Frames(inp)
    while True:
        more = frames.read(block=True)  # a trial, and whatever else has arrived meanwhile: one batch
        batch = []
        for raw in frames.take():
            try:
                batch.append(decode(raw))
            except msgspec.DecodeError as exc:  # not from a recorder of this version: say so, go on
                answers.send([("failed", -1, f"a frame the writer cannot read: {exc}")])
        if batch:
            answers.send(commit_parts(batch))
        if not more:
            return  # the loop's process closed the pipe (or died): whatever came whole is committed
