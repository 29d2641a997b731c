"""Groundhog Day training stages: the prior trials an arm replays, recorded before the arm itself.

An arm with ``replay_mode = "individual"`` replays ``replay_count`` independent trials of its own
scenario without replay; with ``"recursive"``, training trial k replays trials 0..k−1. Training
trials are the trials of a training arm (``<arm>.training``, the scenario with ``replay_mode =
"none"``) drawn from streams of their own (arm index + :data:`TRAINING_STREAM`), recorded under
``OUT/<study>/training/``, one after another (a recursive trial needs the earlier ones). Training
set *r* of an arm (``training_sets``, :mod:`record.config.streams`) draws from arm index +
:data:`TRAINING_STREAM` × (r + 1).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import msgspec

from policies.errors import parameter

from ..config.arms import Arm
from ..config.scenario import SwarmScenario, scenario_sha256, scenario_toml
from ..episode.layout import TRAINING_STREAM, StudyLayout, partial_path, training_arm_name
from ..errors import RecordError
from .groundhog_day import VirtualAgentsLoader
from .plan import existing_status
from .resources import Resources
from .trial import TrialContext, run_trial

__all__ = ["record_training", "training_arm"]


def training_arm(arm: Arm) -> Arm:
    """The arm whose trials are the training episodes of Groundhog Day arm ``arm`` (no replay of its own)."""
    scenario = msgspec.structs.replace(arm.scenario, replay_mode="none")
    text = scenario_toml(scenario)
    return dataclasses.replace(
        arm,
        name=training_arm_name(arm.name),
        scenario=scenario,
        scenario_toml=text,
        scenario_sha256=scenario_sha256(text),
    )


def record_training(
    study: str,
    arm: Arm,
    layout: StudyLayout,
    root_seed: int,
    resources: Resources,
    loader: VirtualAgentsLoader,
    *,
    force: bool = False,
) -> tuple[list[Path], int]:
    """Record the missing training episodes of ``arm``; return all their paths, in order, and how
    many were recorded now.

    Raises:
        RecordError: a training episode of another seed or scenario exists and ``force`` is off.
    """
    sc = arm.scenario
    assert isinstance(sc, SwarmScenario)
    train = training_arm(arm)
    paths: list[Path] = []
    recorded = 0
    stream = TRAINING_STREAM * (1 + arm.training_set)  # every training set draws streams of its own
    layout.derived(layout.arm_dir(train.name))  # a real folder, no links in it
    for k in range(sc.replay_count):
        prior = tuple(paths) if sc.replay_mode == "recursive" else ()
        ctx = TrialContext(study, train, root_seed, False, prior, loader if prior else None, stream)
        path = layout.episode(train.name, k)
        status = existing_status(path, ctx, k) if path.exists() else "missing"
        if status == "foreign" and not force:
            raise RecordError(
                f"training episode {path} was recorded with another seed or scenario; use another {parameter('out')}, "
                f"or {parameter('force')}"
            )
        if status != "valid":
            partial_path(path).unlink(missing_ok=True)
            run_trial(ctx, k, path, resources)
            recorded += 1
        paths.append(path)
    return paths, recorded
