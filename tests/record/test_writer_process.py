"""The recorders' episode writer (`record.writer_process`): the file it assembles — in a process of
its own — is the file `EpisodeWriter` writes, byte for byte; what it does when an episode is there
already, when its helper process dies, when the loop's process is killed."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import msgspec
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import record.writer_process as wp
import record.writer_process.client as client
from record import load_study
from record.episode.summary import summary_of_return
from record.episode.writer import EpisodeWriter, write_partial
from record.errors import RecordError
from record.run.trial import TrialContext, episode_info, trial_attachments
from tests.conftest import STUDIES
from tests.support.episodes import mixed_message

_STUDY = load_study(STUDIES / "single-fsm-vs-mdp.toml")
_ARM = _STUDY.arms[0]


def _writer(path: Path, trial: int = 0, chunk_size: int = 2048) -> EpisodeWriter:
    ctx = TrialContext(study=_STUDY.name, arm=_ARM, root_seed=_STUDY.seed)
    return EpisodeWriter(path, episode_info(ctx, trial), attachments=trial_attachments(_ARM), chunk_size=chunk_size)


def _written(path: Path, messages, trial: int = 0) -> bytes:
    """What EpisodeWriter itself writes for ``messages``."""
    with _writer(path, trial) as w:
        w.write_many(messages)
        return w.finish(summary_of_return(len(messages), -1.5)).read_bytes()


def _parts(path: Path, messages, trial: int = 0, overwrite: bool = False) -> wp.EpisodeParts:
    summary = summary_of_return(len(messages), -1.5)
    return wp.episode_parts(_writer(path, trial), messages, summary, overwrite=overwrite)


def _trial(n: int, seed: int = 0):
    return [mixed_message((k * 7 + seed) % 3 % 2, k, k * 31 + seed) for k in range(n)]


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 1), st.integers(0, 10**6)), max_size=150))
def test_assemble_writes_what_the_episode_writer_writes(tmp_path_factory, kinds):
    """Whatever the mix of topics and however many chunks (2 KiB here), and through MessagePack."""
    messages = [mixed_message(kind, t, k) for t, (kind, k) in enumerate(kinds)]
    d = tmp_path_factory.mktemp("a")
    parts = _parts(d / "a.mcap", messages)
    again = msgspec.msgpack.decode(msgspec.msgpack.encode(parts), type=wp.EpisodeParts)
    assert wp.assemble(again) == _written(d / "b.mcap", messages)


def test_assemble_refuses_parts_that_do_not_fit_together(tmp_path):
    parts = _parts(tmp_path / "a.mcap", _trial(5))
    with pytest.raises(ValueError, match="5 messages, 4 channel codes, 5 steps"):
        wp.assemble(msgspec.structs.replace(parts, codes=parts.codes[:-8]))
    with pytest.raises(ValueError, match="channel code is not one of its 2 channels"):
        wp.assemble(msgspec.structs.replace(parts, codes=(7).to_bytes(8, "little") * 5))


def _dedicated() -> wp.WriterProcess:
    """A helper of the test's own (not the process's shared one, which other tests use)."""
    return wp.WriterProcess()


def test_the_writer_process_commits_each_trial_and_answers_for_it(tmp_path):
    writer = _dedicated()
    try:
        recorded: list[Path] = []
        channel = wp.WriterChannel(recorded, writer)
        arm = tmp_path / "study" / "episodes" / "arm"
        for trial in range(4):
            channel.submit(_parts(arm / f"trial-{trial:06d}.mcap", _trial(60 + trial, trial), trial))
        channel.wait()
        assert recorded == [arm / f"trial-{trial:06d}.mcap" for trial in range(4)]
        for trial in range(4):
            expected = _written(tmp_path / "b.mcap", _trial(60 + trial, trial), trial)
            assert recorded[trial].read_bytes() == expected
        assert sorted(p.name for p in arm.iterdir()) == [f"trial-{t:06d}.mcap" for t in range(4)]  # no .partial
    finally:
        writer.close()
    assert writer.ended is not None and "it ended" in writer.ended


def test_inline_commits_the_same_file_in_the_loops_own_thread(tmp_path, monkeypatch):
    monkeypatch.setenv("GROUNDHOG_EPISODE_WRITER", "inline")
    recorded: list[Path] = []
    channel = wp.writer_channel(recorded)
    channel.submit(_parts(tmp_path / "x" / "trial-000000.mcap", _trial(30)))
    assert recorded == [tmp_path / "x" / "trial-000000.mcap"]  # at once: no helper to wait for
    channel.wait()
    assert recorded[0].read_bytes() == _written(tmp_path / "b.mcap", _trial(30))


@pytest.mark.parametrize("inline", [False, True])
def test_an_episode_already_there_is_not_replaced_and_the_error_names_it(tmp_path, inline):
    target = tmp_path / "trial-000000.mcap"
    target.write_bytes(b"theirs")
    writer = None if inline else _dedicated()
    try:
        channel = wp.WriterChannel([], writer)
        channel.submit(_parts(target, _trial(10)))  # said at the next call, as from the helper
        with pytest.raises(RecordError, match=r"trial-000000.mcap was recorded by someone else meanwhile"):
            channel.wait()
        assert target.read_bytes() == b"theirs"
        channel.submit(_parts(target, _trial(10), overwrite=True))  # unless the recorder may overwrite
        channel.wait()
        assert target.read_bytes() == _written(tmp_path / "b.mcap", _trial(10))
    finally:
        if writer is not None:
            writer.close()


def test_a_helper_killed_is_reported_with_the_trials_it_did_not_commit(tmp_path):
    writer = _dedicated()
    os.kill(writer.pid, signal.SIGKILL)
    channel = wp.WriterChannel([], writer)
    channel.submit(_parts(tmp_path / "trial-000003.mcap", _trial(10)))
    with pytest.raises(RecordError, match=r"trial-000003.mcap was not recorded: the episode writer process \(pid "):
        channel.wait()
    assert writer.ended is not None and "exit code -9" in writer.ended
    assert not (tmp_path / "trial-000003.mcap").exists()
    assert writer.alive() is not writer  # the next trial goes to a new helper


def test_a_helper_of_another_version_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(client, "CODE_VERSION", "0.0.0-test")  # this process's side only
    writer = _dedicated()
    channel = wp.WriterChannel([], writer)
    channel.submit(_parts(tmp_path / "trial-000000.mcap", _trial(5)))
    with pytest.raises(RecordError, match=r"it runs Groundhog .+, this process 0\.0\.0-test"):
        channel.wait()


def test_a_full_backlog_makes_the_loop_wait_not_lose(tmp_path, monkeypatch):
    monkeypatch.setattr(client, "MAX_BACKLOG", 1)  # every trial waits until the pipe took it
    writer = _dedicated()
    try:
        recorded: list[Path] = []
        channel = wp.WriterChannel(recorded, writer)
        for trial in range(20):
            channel.submit(_parts(tmp_path / f"trial-{trial:06d}.mcap", _trial(200, trial), trial))
        channel.wait()
        assert len(recorded) == 20
    finally:
        writer.close()


_KILLED_LOOP = textwrap.dedent(
    """
    import os, signal, sys
    import gymnasium
    import envs  # registers the environments
    from envs import RecordEpisodes

    env = RecordEpisodes(gymnasium.make("groundhog/Forage-v0", arm="fsm-T0"), sys.argv[1])
    for trial in range(3):
        env.reset(seed=0, options={"trial": trial})
        done = False
        while not done:
            *_rest, terminated, truncated, _info = env.step(trial % 11)
            done = terminated or truncated
    os.kill(os.getpid(), signal.SIGKILL)  # no flush, no close
    """
)


def test_killing_the_loops_process_loses_no_trial_it_had_sent(tmp_path):
    """The helper commits what it was sent, then ends on its own (its input closed by the kill)."""
    from record.episode import check_episode

    done = subprocess.run([sys.executable, "-c", _KILLED_LOOP, str(tmp_path)], check=False, timeout=300)
    assert done.returncode == -signal.SIGKILL
    arm = tmp_path / "single-fsm-vs-mdp" / "episodes" / "fsm-T0"
    expected = [f"trial-{t:06d}.mcap" for t in range(3)]
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and (not arm.is_dir() or sorted(p.name for p in arm.iterdir()) != expected):
        time.sleep(0.1)
    assert sorted(p.name for p in arm.iterdir()) == expected
    for name in expected:
        assert check_episode(arm / name).summary is not None


def _partials(folder: Path, n: int) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    return [write_partial(folder / f"trial-{k:06d}.mcap", b"x" * (k + 1)) for k in range(n)]


def test_a_batch_is_committed_by_syncing_its_file_system_before_and_after_the_renames(tmp_path, monkeypatch):
    import record.episode.writer as writer

    real = writer._syncfs()
    if real is None:
        pytest.skip("no syncfs on this system: every batch is committed file by file")
    calls: list[list[str]] = []

    def counted(fd: int) -> int:
        calls.append(sorted(p.name for p in (tmp_path / "a").iterdir()))
        return real(fd)

    monkeypatch.setattr(writer, "_SYNCFS", [counted])
    done = writer.commit_episodes(_partials(tmp_path / "a", writer.SYNCFS_BATCH))
    names = [f"trial-{k:06d}.mcap" for k in range(writer.SYNCFS_BATCH)]
    assert [p.name for p in done] == names
    assert calls == [sorted(n + ".partial" for n in names), names]  # the data first, then the names
    writer.commit_episodes(_partials(tmp_path / "b", writer.SYNCFS_BATCH - 1))  # smaller: fsync per file
    assert len(calls) == 2


def test_a_failed_syncfs_commits_nothing_and_says_why(tmp_path, monkeypatch):
    import ctypes

    import record.episode.writer as writer

    def failing(fd: int) -> int:
        ctypes.set_errno(5)
        return -1

    monkeypatch.setattr(writer, "_SYNCFS", [failing])
    partials = _partials(tmp_path, 6)
    with pytest.raises(OSError, match="syncfs: Input/output error"):
        writer.commit_episodes(partials)
    assert all(p.exists() for p in partials)  # still .partial: a resumed run commits them


def test_the_same_trial_twice_in_one_batch_leaves_the_later_file(tmp_path):
    path = tmp_path / "trial-000000.mcap"
    first, second = _parts(path, _trial(10), overwrite=True), _parts(path, _trial(12, 1), overwrite=True)
    replies = wp.commit_parts([(1, first), (2, second)])
    assert sorted(replies) == [("done", 1, str(path)), ("done", 2, str(path))]
    assert path.read_bytes() == wp.assemble(second)
    assert [p.name for p in tmp_path.iterdir()] == ["trial-000000.mcap"]


def test_a_wait_makes_the_helper_commit_at_once_instead_of_gathering(tmp_path):
    """The helper gathers trials that arrive together before committing them (two file-system
    syncs a batch) — but not while the loop waits for them."""
    writer = wp.WriterProcess(gather=60.0)  # would hold every batch a minute
    try:
        recorded: list[Path] = []
        channel = wp.WriterChannel(recorded, writer)
        started = time.monotonic()
        for trial in range(2):
            channel.submit(_parts(tmp_path / f"trial-{trial:06d}.mcap", _trial(20, trial), trial))
            channel.wait()
            assert len(recorded) == trial + 1
        assert time.monotonic() - started < 30.0
    finally:
        writer.close()
