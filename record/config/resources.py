"""Where the bundled maps and studies are.

In a source checkout they are ``data/`` beside the packages; an installed wheel carries a copy as
``record/_data``. ``GROUNDHOG_DATA`` overrides both.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import ConfigError, RecordError

__all__ = ["data_dir", "resolve_map", "resolve_study"]


def data_dir() -> Path:
    env = os.environ.get("GROUNDHOG_DATA")
    if env:
        return Path(env)
    package = Path(__file__).resolve().parents[1]  # record/
    for candidate in (package.parent / "data", package / "_data"):
        if (candidate / "studies").is_dir():
            return candidate
    raise RecordError("cannot find the groundhog data directory (maps and studies); set GROUNDHOG_DATA")


def resolve_map(name: str, *, relative_to: Path | None = None) -> Path:
    """A map given by name (``data/maps/<name>.txt``) or by path.

    With ``relative_to`` (a study file's folder) a path is relative to it and must stay inside it —
    no ``..`` above it, no absolute path elsewhere — so a study received from elsewhere cannot make Groundhog
    read any other file (``/etc/passwd``, a device). Without it (a map the user named on the command
    line) any path is taken as given.

    Raises:
        ConfigError: a study's map path leaves the study's folder.
    """
    if name.endswith(".txt") or "/" in name or "\\" in name:
        path = Path(name)
        if relative_to is None:
            return path
        base = os.path.abspath(relative_to)
        target = os.path.abspath(os.path.join(base, name))
        if "\\" in name or os.path.commonpath([base, target]) != base:
            raise ConfigError(
                name,
                "a study's map is a bundled map's name or a path inside the study's folder "
                f"({relative_to}); copy the map there",
            )
        return Path(target)
    return data_dir() / "maps" / f"{name}.txt"


def resolve_study(name_or_path: str) -> Path:
    """A study given by path, or by name (``data/studies/<name>.toml``)."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.exists():
            raise ConfigError(path, "no such study file")
        return path
    candidate = data_dir() / "studies" / f"{name_or_path}.toml"
    if not candidate.exists():
        names = sorted(p.stem for p in (data_dir() / "studies").glob("*.toml"))
        close = suggestions(name_or_path, names)
        hint = f"did you mean {' or '.join(close)}?" if close else "`groundhog studies` lists them"
        raise ConfigError(name_or_path, f"no study file and no bundled study of that name; {hint}")
    return candidate


def suggestions(name: str, choices: list[str], n: int = 3) -> list[str]:
    """The choices ``name`` most likely meant: one that differs only in case first, then the closest
    spellings (compared without case: ``Single-FSM-vs-MDP`` finds ``single-fsm-vs-mdp``)."""
    import difflib

    folded = {c.casefold(): c for c in choices}
    if name.casefold() in folded:
        return [folded[name.casefold()]]
    return [folded[c] for c in difflib.get_close_matches(name.casefold(), list(folded), n=n)]
