"""Who an episode says it is: its id, trial, folder, arm, spawn key and scenario hash agree."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from ...config.arms import Arm
from ...config.scenario import scenario_sha256
from ...config.streams import SET_SUFFIX
from ...errors import EpisodeError
from ..layout import TRAINING_SUFFIX, episode_id
from ..schema import EpisodeInfo

__all__ = ["ArmIdentity", "check_arm", "check_identity"]

#: What may follow ``<group>-<column>`` in an arm's name: a further training set, a training stage.
_ARM_SUFFIXES = f"({re.escape(SET_SUFFIX)}[1-9][0-9]*)?({re.escape(TRAINING_SUFFIX)})?"
_TRIAL_FILE = re.compile(r"trial-(\d+)\.mcap(?:\.partial)?")


def check_identity(path: Path, info: EpisodeInfo, attachments: dict[str, bytes]) -> None:
    """The episode's id, trial, folder, spawn key and scenario hash agree with one another."""
    expected = episode_id(info.study, info.arm, info.trial)
    if info.episode_id != expected:
        raise EpisodeError(
            path,
            f"metadata 'episode' field episode_id: {info.episode_id!r}, but its study, arm and trial make {expected!r}",
        )
    if path.parent.parent.name in ("episodes", "training"):
        match = _TRIAL_FILE.fullmatch(path.name)
        if match is None or int(match.group(1)) != info.trial:
            raise EpisodeError(
                path, f"metadata 'episode' field trial: {info.trial}, but the file is named {path.name!r}"
            )
        if path.parent.name != info.arm:
            raise EpisodeError(
                path,
                f"metadata 'episode' field arm: {info.arm!r}, but the file is in the folder "
                f"of arm {path.parent.name!r}",
            )
    # <group>-<column>, a further training set of it (.set<r>), or the training stage of either
    own = re.fullmatch(re.escape(f"{info.group}-{info.column}") + _ARM_SUFFIXES, info.arm)
    if not info.source and info.world != "foraging-real" and own is None:  # live arms are named freely
        raise EpisodeError(
            path,
            f"metadata 'episode' field arm: {info.arm!r} is not the arm of its group "
            f"{info.group!r} and column {info.column!r}",
        )
    if not info.source and list(info.spawn_key[-1:]) != [info.trial]:
        raise EpisodeError(
            path, f"metadata 'episode' field spawn_key: {list(info.spawn_key)} does not end with the trial {info.trial}"
        )
    text = attachments.get("scenario.toml")
    if text is not None:
        try:
            digest = scenario_sha256(text.decode("utf-8"))
        except UnicodeDecodeError:
            raise EpisodeError(path, "attachment 'scenario.toml' is not UTF-8 text") from None
        if digest != info.scenario_sha256:
            raise EpisodeError(
                path,
                "attachment 'scenario.toml' does not match the episode's scenario_sha256 "
                f"(it hashes to {digest[:12]}…, the episode records "
                f"{info.scenario_sha256[:12]}…)",
            )


@dataclass(frozen=True)
class ArmIdentity:
    """What binds an episode to the study arm it is filed under: the arm's scenario (its sha256),
    the arm index its trials' random streams are keyed by, and its map. A consistently relabelled
    copy of another arm's episodes — folders, names and ids swapped, each file still whole — has
    the other arm's scenario or stream index; only the study can tell, so this is checked where the
    study is known (``analyze``, ``replay verify --study``)."""

    scenario_sha256: str
    stream_index: int
    map_text: str | None = None

    @classmethod
    def of(cls, arm: Arm) -> ArmIdentity:
        return cls(arm.scenario_sha256, arm.stream_index, arm.grid.to_text() if arm.grid is not None else None)


def check_arm(path: Path, info: EpisodeInfo, attachments: dict[str, bytes], arm: str, identity: ArmIdentity) -> None:
    """``path`` is an episode of the study's arm ``arm`` (an imported arm is named by its importer,
    not a study, and is not checked).

    Raises:
        EpisodeError: its scenario, stream index or map is not the arm's.
    """
    if info.source:
        return
    stream = info.spawn_key[0] if info.spawn_key else -1
    if info.scenario_sha256 != identity.scenario_sha256 or stream != identity.stream_index:
        raise EpisodeError(
            path,
            f"not an episode of this study's arm {arm}: its scenario (sha256 {info.scenario_sha256[:12]}…) and "
            f"stream index {stream} are not the arm's ({identity.scenario_sha256[:12]}…, {identity.stream_index})",
        )
    text = attachments.get("map.txt")
    if identity.map_text is not None and text is not None and text != identity.map_text.encode("utf-8"):
        raise EpisodeError(path, f"not an episode of this study's arm {arm}: its map.txt is not the arm's map")
