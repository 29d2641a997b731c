"""Seals on derived files: a cache is trusted only if this user wrote it on this machine.

The solved policies of the user's cache (:mod:`record.run.policy_cache`) are sealed the same way:
a policy file is a pure function of its model, but the checks a stored solution can pass do not
pin it down (value iteration stops loosely: an action can be moved among near-tied values and every
check still holds), so a file this user did not seal is solved again.

The catalog (``ROOT/.groundhog/catalog.parquet``) and the table manifests
(``OUT/<study>/tables/_manifests/<arm>.json``) let a command skip work: a catalog row says an
episode file of this size and modification time was validated ``ok``, a manifest says these tables
were converted from these episode files. Both live *inside* a dataset, so a dataset received from
elsewhere can carry forged ones — a catalog that calls a forged episode ``ok`` (sizes and
modification times survive ``tar`` and ``rsync -a``), tables that hold other numbers than the
episodes beside them.

So every such file is sealed when it is written: ``<file>.seal`` holds the HMAC-SHA256 of the
file's bytes under a key that never leaves this machine (``derived-files.key`` in the Groundhog
cache folder, :func:`record.user_cache.default_cache_dir`, created on first use with mode 0600). A file
whose seal is missing or wrong — every derived file of a received dataset — is ignored and rebuilt
from the episodes (and sealed then). Without a usable key (an unwritable cache folder) nothing is
sealed and every derived file is rebuilt on every run: slower, never wrong.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
from pathlib import Path

from .replacing import replacing
from .user_cache import default_cache_dir

__all__ = ["is_sealed", "seal_file", "seal_path"]

_KEY_FILE = "derived-files.key"
_KEYS: dict[Path, bytes | None] = {}


def _key() -> bytes | None:
    """This user's sealing key (created on first use), or None when it cannot be read or made."""
    path = default_cache_dir() / _KEY_FILE
    if path in _KEYS:
        return _KEYS[path]
    key: bytes | None = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except FileExistsError:
            pass
        else:
            with os.fdopen(fd, "wb") as f:
                f.write(secrets.token_bytes(32))
        data = path.read_bytes()
        key = data if len(data) == 32 else None
    except OSError:
        key = None
    _KEYS[path] = key
    return key


def seal_path(path: Path) -> Path:
    """The seal of ``path``: ``<path>.seal`` beside it."""
    return path.with_name(path.name + ".seal")


def _mac(key: bytes, data: bytes) -> str:
    return hmac.new(key, data, hashlib.sha256).hexdigest()


def seal_file(path: Path) -> None:
    """Seal ``path`` as it is now (atomically; a stale seal is removed when no key is available)."""
    key, seal = _key(), seal_path(path)
    if key is None:
        seal.unlink(missing_ok=True)
        return
    mac = _mac(key, path.read_bytes())
    with replacing(seal) as tmp:
        tmp.write_text(mac + "\n")


def is_sealed(path: Path, data: bytes | None = None) -> bool:
    """Whether ``path`` (or ``data``, its bytes already read) carries this user's valid seal."""
    key = _key()
    if key is None:
        return False
    try:
        expected = seal_path(path).read_text().strip()
        body = path.read_bytes() if data is None else data
    except (OSError, UnicodeDecodeError):
        return False
    return hmac.compare_digest(expected, _mac(key, body))
