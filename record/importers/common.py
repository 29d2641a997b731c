"""What every importer shares: the report of an import and the writing of an imported episode.

Importers (:mod:`record.importers.ros2_bag`, :mod:`record.importers.legacy_npz`) turn files made elsewhere into
episodes of the same format as simulated ones. Each counts everything it could not carry over
(:class:`ImportReport`) — nothing is dropped silently — and marks its episodes with ``source``
(the file's name and sha256) and ``content`` (``full``, ``states-only`` or ``summary-only``).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import msgspec

from ..episode.layout import StudyLayout
from ..episode.schema import EpisodeInfo, EpisodeSummary
from ..episode.writer import EpisodeWriter
from ..errors import ImportSourceError, RecordError

__all__ = ["ImportReport", "new_episode_path", "write_imported_episode"]


@dataclass
class ImportReport:
    """What an import produced and everything it counted (drops included)."""

    source: Path
    sha256: str
    episodes: list[Path] = field(default_factory=list)
    counts: Counter[str] = field(default_factory=Counter)

    def lines(self) -> list[str]:
        out = [f"{self.source}: {len(self.episodes)} episode(s)"]
        out += [f"  {key}: {value}" for key, value in sorted(self.counts.items())]
        return out


def new_episode_path(source: Path, out: Path, study: str, arm: str, trial: int) -> Path:
    """Where an imported trial goes (``OUT/<study>/episodes/<arm>/``); an existing episode is never overwritten.

    Raises:
        ImportSourceError: the episode exists, or the study or arm name is not one safe folder name.
    """
    try:
        path = StudyLayout.of(out, study).episode(arm, trial)
    except RecordError as exc:
        raise ImportSourceError(source, str(exc)) from None
    if path.exists():
        raise ImportSourceError(source, f"{path} exists; import into another arm or from another first trial")
    return path


def write_imported_episode(
    path: Path,
    info: EpisodeInfo,
    attachments: Mapping[str, tuple[str, bytes]],
    steps: Sequence[Iterable[tuple[str, msgspec.Struct]]],
    summary: EpisodeSummary,
    note: Mapping[str, object],
) -> Path:
    """Write an imported episode atomically: per step its ``(topic, message)`` pairs, then ``summary``.

    ``note`` (options, counts, provenance) is stored as the ``import.json`` attachment.
    """
    attachments = {
        **attachments,
        "import.json": ("application/json", msgspec.json.format(msgspec.json.encode(dict(note)))),
    }
    with EpisodeWriter(path, info, attachments=attachments) as writer:
        for k, messages in enumerate(steps):
            for topic, message in messages:
                writer.write(topic, message, k)
            writer.end_step()
        return writer.finish(summary)
