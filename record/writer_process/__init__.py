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
  (:func:`assemble` — the same bytes; the tests compare them) and writes it as ``.partial`` as soon
  as it arrives, commits what arrived within 50 ms of the first together
  (:func:`~record.episode.writer.commit_episodes`: two file-system syncs for a batch, or an
  ``fsync`` per file for a few) — at once when the loop's side waits (:meth:`WriterChannel.wait`)
  — and answers for each trial: committed, or why not.

Frames, both ways, are a little-endian u32 length and a MessagePack array: ``[seq, parts]`` to the
helper (an empty frame: commit now); ``["ready", pid, version]``, ``["done", seq, path]`` and
``["failed", seq, message]`` back.

Kills: the helper ignores SIGINT (Ctrl-C reaches the whole process group: the loop's process closes
its recorders, and the helper commits what it was sent) and ends at the end of its input — when the
loop's process dies, every trial it had sent whole is still committed and a frame cut short is
dropped: never half a file under an episode's name. When the helper dies, the recorders waiting for
it raise, naming the trials it did not commit. ``GROUNDHOG_EPISODE_WRITER=inline`` makes and commits
every file in the loop's own thread instead (no helper process; slower).
"""

from __future__ import annotations

from .client import MAX_BACKLOG, WriterChannel, WriterProcess, writer_channel
from .parts import EpisodeParts, assemble, commit_parts, episode_parts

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
