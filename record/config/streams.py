"""Which random streams an arm's trials draw: borrowed from another arm, or a further training set.

Every trial draws from ``SeedSequence(seed, spawn_key=(arm index, trial, …))`` (see
:mod:`record.run.seeding`). A study file may change two things about that:

* ``[streams]`` — ``"<arm>" = "<study>/<arm>"`` (or ``"<arm>"`` of the same study): the arm draws the
  streams of the other arm — that study's seed and that arm's index — so, when the two scenarios
  agree, its trials are trial for trial the simulations of the other arm, Groundhog Day training set
  included. This is how the K-columns studies share one baseline between their columns and repeat
  the K = 8 column of the main Groundhog Day studies, as the dissertation's tables did.
* ``training_sets = R`` — every Groundhog Day arm is evaluated against ``R`` independently drawn
  training sets. Set 0 is the arm itself, unchanged; set ``r`` is the arm ``<arm>.set<r>``, whose
  evaluation trials draw the same streams as set 0 (so the sets differ only in what they replay)
  and whose training trials draw streams of their own (:data:`TRAINING_STREAM` × (r + 1)).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import msgspec

from ..errors import ConfigError
from .arms import SET_SUFFIX, Arm, Study
from .scenario import SwarmScenario

__all__ = ["MAX_TRAINING_SETS", "SET_SUFFIX", "borrow_streams", "with_training_sets"]

#: The most training sets a study may evaluate against.
MAX_TRAINING_SETS = 100


def _comparable(arm: Arm) -> dict:
    """The scenario as far as it decides the simulation (the replay count is moot without replay)."""
    fields = msgspec.structs.asdict(arm.scenario)
    if isinstance(arm.scenario, SwarmScenario) and arm.scenario.replay_mode == "none":
        fields.pop("replay_count")
    return fields


def borrow_streams(
    path: Path, arms: list[Arm], streams: dict[str, str], study: str, load: Callable[[str], Study]
) -> list[Arm]:
    """``arms`` with the ``[streams]`` table of study file ``path`` applied.

    Raises:
        ConfigError: an unknown arm on either side, or scenarios that do not agree.
    """
    by_name = {a.name: a for a in arms}
    out = {a.name: a for a in arms}
    for name, source in streams.items():
        where = f"$.streams.{name}"
        if name not in by_name:
            raise ConfigError(path, f"no arm {name!r} in this study (arms: {', '.join(by_name)}) - at `{where}`")
        other_study, _, other_arm = source.rpartition("/")
        if other_study in ("", study):
            lender, seed = by_name.get(other_arm), None
            if lender is not None and lender.borrows:
                lender, seed = None, None  # one level only: borrow from the arm the lender borrows from
        else:
            try:
                lending = load(other_study)
            except ConfigError as exc:
                raise ConfigError(path, f"study {other_study!r}: {exc} - at `{where}`") from None
            found = [a for a in lending.arms if a.name == other_arm]
            lender = found[0] if found else None
            seed = lender.seed if lender is not None and lender.seed is not None else lending.seed
        if lender is None:
            raise ConfigError(path, f"{source!r} is not an arm that draws its own streams - at `{where}`")
        mine, theirs = _comparable(by_name[name]), _comparable(lender)
        differ = [k for k in mine if mine.get(k) != theirs.get(k)]
        if differ:
            k = differ[0]
            raise ConfigError(
                path,
                f"arm {name} cannot draw the streams of {source}: their scenarios differ "
                f"({k} = {mine[k]!r} here, {theirs.get(k)!r} there) - at `{where}`",
            )
        borrowed = source if "/" in source else f"{study}/{source}"
        out[name] = dataclasses.replace(by_name[name], draws=lender.stream_index, seed=seed, borrows=borrowed)
    return [out[a.name] for a in arms]


def with_training_sets(study: Study, sets: int) -> Study:
    """``study`` with every Groundhog Day arm evaluated against ``sets`` training sets.

    Raises:
        ConfigError: ``sets`` is not in 1 … :data:`MAX_TRAINING_SETS`.
    """
    if not 1 <= sets <= MAX_TRAINING_SETS:
        raise ConfigError(study.path, f"training_sets must be between 1 and {MAX_TRAINING_SETS}, got {sets}")
    arms = [a for a in study.arms if a.training_set == 0]
    for arm in list(arms):
        if isinstance(arm.scenario, SwarmScenario) and arm.scenario.replay_mode != "none":
            first = len(arms)
            arms += [
                dataclasses.replace(
                    arm, name=f"{arm.name}{SET_SUFFIX}{r}", index=first + r - 1, draws=arm.stream_index, training_set=r
                )
                for r in range(1, sets)
            ]
    return dataclasses.replace(study, arms=tuple(arms), training_sets=sets)
