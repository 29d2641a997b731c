"""File systems that refuse to be written: a read-only mount, a folder without write permission,
a full disk. Each command ends in one line (exit 3, docs/cli.md) naming the place and the fix, and
leaves nothing behind; the policy cache, which only saves time, warns and lets the run finish.

The conditions are real, not simulated: a read-only or size-limited tmpfs mounted in a private
mount namespace (``unshare -m``, which needs root or user namespaces), and a folder of mode 0555 —
for root, who may write anywhere, with the capability to override permissions dropped
(``setpriv``). Each test skips with the reason where the machine cannot set its condition up.
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from groundhog.cli import main
from tests.conftest import REPO

PYTHON = [sys.executable, "-m", "groundhog"]
ENV = {**os.environ, "PYTHONPATH": str(REPO)}

# Each starts the CLI in a child process (2 s or more): the quick loop keeps `record`.
_SLOW_COMMANDS = [pytest.param(c, marks=pytest.mark.slow) for c in ("analyze", "demo", "replay render")]


def _can(argv: list[str]) -> bool:
    try:
        return subprocess.run(argv, capture_output=True, timeout=30).returncode == 0
    except (OSError, subprocess.SubprocessError):
        return False


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> Path:
    """A small recorded study (two FSM trials) to analyse and render."""
    out = tmp_path_factory.mktemp("recorded")
    argv = ["record", "single-fsm-vs-mdp", "--arms", "fsm-T0", "--trials", "2", "--workers", "1", "--no-progress"]
    assert main([*argv, "--out", str(out)]) == 0
    return out


def _commands(out: Path, recorded: Path) -> dict[str, list[str]]:
    """Commands that write under ``out`` (``recorded``'s episodes are copied there for analyze)."""
    episode = next(recorded.rglob("*.mcap"))
    return {
        "record": [
            "record",
            "single-fsm-vs-mdp",
            "--arms",
            "fsm-T0",
            "--trials",
            "1",
            "--workers",
            "1",
            "--no-progress",
            "--out",
            str(out / "o"),
        ],
        "analyze": ["analyze", "single-fsm-vs-mdp", "--out", str(out)],
        "demo": ["demo", "--trials", "2", "--out", str(out / "demo")],
        "replay render": ["replay", "render", str(episode), "--out", str(out / "x.gif")],
    }


def _one_line(proc: subprocess.CompletedProcess, phrase: str) -> None:
    err = proc.stderr
    assert proc.returncode == 3, (proc.returncode, err)
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert phrase in err, (phrase, err)


def _tree(path: Path) -> list[tuple[str, int]]:
    return sorted((str(p.relative_to(path)), p.stat().st_size if p.is_file() else -1) for p in path.rglob("*"))


UNSHARE = shutil.which("unshare")
needs_namespace = pytest.mark.skipif(
    UNSHARE is None or not _can([UNSHARE, "-m", "sh", "-c", "mount -t tmpfs none /mnt || mount -t tmpfs none /tmp"]),
    reason="mounting a private read-only or size-limited file system needs `unshare -m` with root rights",
)


def _shell(script: str) -> subprocess.CompletedProcess:
    """Run the shell ``script`` in a private mount namespace (its mounts vanish with it)."""
    assert UNSHARE is not None
    return subprocess.run([UNSHARE, "-m", "sh", "-c", script], env=ENV, capture_output=True, text=True, timeout=300)


def _groundhog(argv: list[str]) -> str:
    return shlex.join([*PYTHON, *argv])


@needs_namespace
@pytest.mark.parametrize("command", ["record", *_SLOW_COMMANDS])
def test_a_read_only_out_is_one_line(tmp_path, recorded, command):
    out = tmp_path / "ro"
    shutil.copytree(recorded, out)
    before = _tree(out)
    mounts = f"mount --bind {out} {out} && mount -o remount,ro,bind {out}"
    proc = _shell(f"{mounts} && exec {_groundhog(_commands(out, recorded)[command])}")
    _one_line(proc, "the file system is read-only: choose another --out")
    assert _tree(out) == before


def _unwritable(argv: list[str]) -> subprocess.CompletedProcess:
    if os.geteuid() != 0:
        return subprocess.run([*PYTHON, *argv], env=ENV, capture_output=True, text=True, timeout=300)
    drop = "-dac_override,-dac_read_search"
    setpriv = ["setpriv", f"--bounding-set={drop}", f"--inh-caps={drop}", "--"]
    return subprocess.run([*setpriv, *PYTHON, *argv], env=ENV, capture_output=True, text=True, timeout=300)


needs_permissions = pytest.mark.skipif(
    os.geteuid() == 0 and not _can(["setpriv", "--bounding-set=-dac_override", "--", "true"]),
    reason="root writes anywhere; dropping that right needs `setpriv` (util-linux)",
)


@needs_permissions
@pytest.mark.parametrize("command", ["record", *_SLOW_COMMANDS])
def test_an_unwritable_out_is_one_line(tmp_path, recorded, command):
    out = tmp_path / "locked"
    shutil.copytree(recorded, out)
    folders = [out, *(p for p in out.rglob("*") if p.is_dir())]
    for p in folders:
        p.chmod(0o555)
    try:
        before = _tree(out)
        proc = _unwritable(_commands(out, recorded)[command])
        _one_line(proc, "permission denied: choose a folder you can write (--out) or fix its permissions")
        assert _tree(out) == before
    finally:
        for p in folders:
            p.chmod(0o755)


def _full(disk: Path, payload: Path | None = None) -> str:
    """Shell commands mounting a 2 MB tmpfs on ``disk``, copying ``payload`` in, then filling it."""
    copy = f" && cp -r {payload}/. {disk}/" if payload is not None else ""
    return f"mount -t tmpfs -o size=2m none {disk}{copy} && (dd if=/dev/zero of={disk}/filler bs=4k 2>/dev/null; true)"


@needs_namespace
@pytest.mark.parametrize("command", ["datasets ls", *_SLOW_COMMANDS[:1]])
def test_a_full_disk_is_one_line_and_leaves_nothing(tmp_path, recorded, command):
    disk = tmp_path / "disk"
    disk.mkdir()
    argv = {"datasets ls": ["datasets", "ls", str(disk)], "analyze": _commands(disk, recorded)["analyze"]}[command]
    had, left = tmp_path / "had.txt", tmp_path / "left.txt"
    listing = f"find {disk} -mindepth 1 ! -name filler | sort"
    proc = _shell(
        f"{_full(disk, recorded)} && rm -rf {disk}/.groundhog && {listing} > {had}; "
        f"{_groundhog(argv)}; code=$?; {listing} > {left}; exit $code"
    )
    _one_line(proc, f"writing under {disk}: no space left on its device")
    assert left.read_text() == had.read_text(), "a failed command left files behind"


@needs_namespace
@pytest.mark.slow
def test_a_full_policy_cache_warns_and_the_run_finishes(tmp_path):
    cache, out = tmp_path / "cache", tmp_path / "out"
    cache.mkdir()
    argv = [
        "record",
        "single-fsm-vs-mdp",
        "--arms",
        "mdp-T0",
        "--trials",
        "1",
        "--workers",
        "1",
        "--no-progress",
        "--out",
        str(out),
    ]
    left = tmp_path / "left.txt"
    proc = _shell(
        f"export GROUNDHOG_CACHE={cache} && {_full(cache)} && {_groundhog(argv)} && "
        f"find {cache} -mindepth 1 ! -name filler ! -name '*.key' -type f > {left}"
    )
    assert proc.returncode == 0, proc.stderr
    assert "groundhog: warning:" in proc.stderr and "the solved policy could not be saved" in proc.stderr, proc.stderr
    assert proc.stderr.count("\n") == 1, proc.stderr
    assert left.read_text() == "", "a temporary file was left in the cache"
    assert len(list(out.rglob("*.mcap"))) == 1


@needs_namespace
def test_a_read_only_dataset_is_listed_and_split(tmp_path, recorded):
    """Acceptance of `datasets ls` on a read-only copy: listed, split, the catalog kept in the cache."""
    root, cache = tmp_path / "copy", tmp_path / "cache"
    shutil.copytree(recorded, root)
    shutil.rmtree(root / ".groundhog", ignore_errors=True)
    before = _tree(root)
    mounts = f"export GROUNDHOG_CACHE={cache} && mount --bind {root} {root} && mount -o remount,ro,bind {root}"
    proc = _shell(
        f"{mounts} && {_groundhog(['datasets', 'ls', str(root)])} && "
        f"{_groundhog(['datasets', 'split', str(root), '--seed', '1'])}"
    )
    assert proc.returncode == 0, proc.stderr
    assert "is read-only: its catalog is kept in" in proc.stderr and str(cache) in proc.stderr
    assert "2 episode(s)" in proc.stdout
    assert _tree(root) == before
    assert list((cache / "catalogs").glob("*/splits/split.parquet"))
