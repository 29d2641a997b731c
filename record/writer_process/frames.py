"""The frames both sides of the pipe speak: a little-endian u32 length, then MessagePack."""

from __future__ import annotations

import os
import select
import struct

import msgspec

__all__ = ["HURRY", "LENGTH", "Frames", "frame"]

LENGTH = struct.Struct("<I")
#: An empty frame: the loop's side waits for its trials — commit what has come, gather no more.
HURRY = b""


class Frames:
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
        while len(buffer) - at >= LENGTH.size:
            (n,) = LENGTH.unpack_from(buffer, at)
            if len(buffer) - at - LENGTH.size < n:
                break
            frames.append(bytes(buffer[at + LENGTH.size : at + LENGTH.size + n]))
            at += LENGTH.size + n
        del buffer[:at]
        return frames


def frame(message: object) -> bytes:
    payload = msgspec.msgpack.encode(message)
    return LENGTH.pack(len(payload)) + payload
