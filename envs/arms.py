"""Which study arm an environment simulates: a study (bundled name, path or loaded) and one arm of it.

An environment is always one arm of a study: the arm's resolved scenario is the ambiguity condition
(map and true model, headings, grab table, perception range, traffic T/O model), its index keys the
random streams, and its name and hash go into every recorded episode — so an episode recorded
through an environment is an episode of that study, checked and analysed with the rest of it.
``scenario={...}`` replaces some of the arm's scenario keys (checked as a study file's are): the
same arm and streams under another condition, whose own scenario and hash its episodes carry (an
analysis against the study file tells them from the arm's).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np

from record.config import Arm, Study, arm_with, load_study, resolve_study
from record.episode.schema import EpisodeInfo
from record.run.trial import TrialContext, episode_info, trial_attachments

from .errors import EnvError

__all__ = ["next_trial", "study_arm", "study_episode_header"]


def study_arm(
    study: str | Path | Study, arm: str | None, world: type, env: str, scenario: Mapping[str, Any] | None = None
) -> tuple[Study, Arm]:
    """The study and its arm ``arm`` (None: the study's first arm of the ``world`` scenario type),
    with the scenario keys ``scenario`` replaced (:func:`record.config.arm_with`).

    Raises:
        EnvError: an arm the study does not have, or an arm of another world than ``env`` simulates.
        ConfigError: the study file cannot be read; an override that is not one of the world's keys
            or not of its type.
    """
    loaded = study if isinstance(study, Study) else load_study(resolve_study(str(study)))
    names = [a.name for a in loaded.arms if isinstance(a.scenario, world)]
    if not names:
        raise EnvError(f"study {loaded.name} has no arm of the world {env} simulates")
    name = names[0] if arm is None else arm
    try:
        chosen = loaded.arm(name)
    except KeyError:
        raise EnvError(f"study {loaded.name} has no arm {name!r}; its arms for {env}: {', '.join(names)}") from None
    if not isinstance(chosen.scenario, world):
        raise EnvError(f"arm {name} of study {loaded.name} is not of the world {env} simulates")
    if scenario:
        if not isinstance(scenario, Mapping):
            raise EnvError(f"scenario must be a mapping of scenario keys to values, got {type(scenario).__name__}")
        chosen = arm_with(loaded, chosen, scenario)
    return loaded, chosen


def next_trial(
    seed: int | None, options: dict[str, Any], root: int | None, trial: int, study_seed: int
) -> tuple[int, int]:
    """The root seed and trial a ``reset`` starts: ``seed`` restarts at ``options["trial"]`` (default
    0); no seed goes on to the next trial (the first unseeded reset takes the study's seed).

    Raises:
        EnvError: a ``trial`` option that is not a non-negative integer.
    """
    if seed is not None:
        root, trial = int(seed), -1
    elif root is None:
        root = study_seed
    chosen = options.get("trial", trial + 1)
    if not isinstance(chosen, int | np.integer) or isinstance(chosen, bool) or chosen < 0:
        raise EnvError(f"reset option trial must be a non-negative integer, got {chosen!r}")
    return root, int(chosen)


def study_episode_header(
    study: Study, arm: Arm, root: int | None, trial: int, started: bool, replayed: list[str] | None = None
) -> tuple[str, str, EpisodeInfo, dict[str, tuple[str, bytes]]]:
    """The study, arm, ``episode`` record and attachments of trial ``trial`` of an arm, as
    ``groundhog record`` writes them (``started``: a ``reset`` has begun it; ``replayed``: the
    episodes its virtual agents replay)."""
    if root is None or not started:
        raise gymnasium.error.ResetNeeded("call reset() before recording")
    ctx = TrialContext(study=study.name, arm=arm, root_seed=root)
    return study.name, arm.name, episode_info(ctx, trial, replayed), trial_attachments(arm)
