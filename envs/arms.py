"""Which study arm an environment simulates: a study (bundled name, path or loaded) and one arm of it.

An environment is always one arm of a study: the arm's resolved scenario is the ambiguity condition
(map and true model, headings, grab table, perception range, traffic T/O model), its index keys the
random streams, and its name and hash go into every recorded episode — so an episode recorded
through an environment is an episode of that study, checked and analysed with the rest of it.
"""

from __future__ import annotations

from pathlib import Path

from record.config import Arm, Study, load_study, resolve_study

from .errors import EnvError

__all__ = ["study_arm"]


def study_arm(study: str | Path | Study, arm: str | None, world: type, env: str) -> tuple[Study, Arm]:
    """The study and its arm ``arm`` (None: the study's first arm of the ``world`` scenario type).

    Raises:
        EnvError: an arm the study does not have, or an arm of another world than ``env`` simulates.
        ConfigError: the study file cannot be read.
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
    return loaded, chosen
