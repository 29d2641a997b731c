"""What a study is once decoded: its arms (one scenario each) and the comparisons between them.

These are the types only; :mod:`.study` reads a study file into them, :mod:`.streams` derives arms
that borrow random streams or replay further training sets.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgspec

from .maps import GridMap
from .scenario import Scenario

__all__ = ["SET_SUFFIX", "Arm", "Comparison", "Study", "StudyFile"]

#: How the arm of a further Groundhog Day training set is named: ``<arm>.set<r>``.
SET_SUFFIX = ".set"


class Comparison(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """One percent-change table: ``methods`` against ``baseline`` in every column."""

    baseline: str
    methods: list[str]
    name: str = ""


class StudyFile(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """The top level of a study file, as written."""

    reproduces: str
    title: str
    seed: int
    defaults: dict[str, Any]
    columns: dict[str, dict[str, Any]]
    groups: dict[str, dict[str, Any]]
    comparisons: list[Comparison]
    description: str = ""
    trials: int = 1000
    #: How the study departs from the original experiment beyond what its scenario keys say (a
    #: different arrangement of arms, a simulated stand-in); listed in the reproduction's index.
    differences: list[str] = msgspec.field(default_factory=list)
    #: Arms that draw another arm's random streams: ``"<arm>" = "<study>/<arm>"`` (:mod:`.streams`).
    streams: dict[str, str] = msgspec.field(default_factory=dict)
    #: Groundhog Day: how many independently drawn training sets each replaying arm is evaluated
    #: against (1: the dissertation's design; :mod:`.streams`).
    training_sets: int = 1


@dataclass(frozen=True)
class Arm:
    """One scenario of a study: a (group, column) pair.

    Attributes:
        name: ``<group>-<column>`` (the directory of its episodes).
        index: position in the study's arm order (group-major); part of every trial's seed.
        group, column: the names; ``group_label``, ``column_label`` as printed in tables.
        scenario: the fully resolved scenario; ``scenario_toml`` its attachment text and
            ``scenario_sha256`` that text's hash.
        grid: the decoded map (None for a world without one: traffic).
        draws: the arm index its trials' random streams are keyed by (``index`` unless the study's
            ``streams`` table borrows another arm's); ``seed``: the root seed of the study it borrows
            from (None: this study's); ``borrows``: ``<study>/<arm>`` it borrows from, or "".
        training_set: Groundhog Day — which of the arm's independently drawn training sets it
            replays (0 for the study's own arm; 1 … R − 1 for the arms ``<arm>.set<r>`` that
            ``training_sets = R`` adds).
    """

    name: str
    index: int
    group: str
    column: str
    group_label: str
    column_label: str
    scenario: Scenario
    scenario_toml: str
    scenario_sha256: str
    grid: GridMap | None
    draws: int = -1
    seed: int | None = None
    borrows: str = ""
    training_set: int = 0

    @property
    def stream_index(self) -> int:
        """The arm index in every trial's spawn key."""
        return self.index if self.draws < 0 else self.draws

    @property
    def base(self) -> str:
        """The study arm this arm is a training set of (its own name for set 0)."""
        return self.name if self.training_set == 0 else self.name.rsplit(SET_SUFFIX, 1)[0]


@dataclass(frozen=True)
class Study:
    """A decoded, validated study."""

    name: str
    path: Path
    reproduces: str
    title: str
    description: str
    seed: int
    trials: int
    group_labels: dict[str, str]
    column_labels: dict[str, str]
    comparisons: tuple[Comparison, ...]
    arms: tuple[Arm, ...]
    sha256: str
    differences: tuple[str, ...] = ()
    training_sets: int = 1

    def arm(self, name: str) -> Arm:
        for arm in self.arms:
            if arm.name == name:
                return arm
        raise KeyError(name)

    def arm_for(self, group: str, column: str) -> Arm:
        return self.arm(f"{group}-{column}")
