"""What an episode may be, by what made it: its claims — imported, summary-only, states-only, a
real trial — must agree with its provenance record and its scenario, so that no claim a file
makes about itself can switch a check off.

* **Simulated** (no ``source``): a world Groundhog simulates (full-map, swarm, traffic, any Gymnasium
  environment), content
  ``full``; or a **live real trial** (``foraging-real``), which records the robot's tracked pose
  and each step's outcome (``/real/pose``, ``/real/outcome``).
* **Imported** (``source`` set): an ``import.json`` note naming the same source, from one of the
  importers — a ROS 2 bag (``ros2-bag:…``: ``foraging-real``, content ``full``, the poses
  recorded) or the original simulator's files (``legacy-npz:…``: a results file becomes
  ``summary-only`` episodes, a Groundhog Day recording ``states-only`` swarm episodes) or a Minari
  dataset (``minari:…``) or an agent loop Groundhog did not run (``gym-loop:…``, the recorder around
  any Gymnasium environment): ``gymnasium`` episodes, content ``full``.
* **The scenario** decides the world (a real trial runs a swarm scenario), the policy named and
  the true model; a simulated trial runs exactly its scenario's steps.

Only a ``summary-only`` episode carries numbers no check can recompute; :mod:`analyze` counts
such episodes and says so.
"""

from __future__ import annotations

from pathlib import Path

from ...config.scenario import Scenario, policy_name
from ...errors import EpisodeError
from ..schema import EpisodeInfo
from .attachments import import_note

__all__ = ["SIMULATED_WORLDS", "check_provenance", "unverifiable"]

#: Worlds Groundhog simulates step by step.
SIMULATED_WORLDS = ("foraging-fullmap", "foraging-swarm", "traffic", "gymnasium")
#: Each importer's source prefix: the (world, content) pairs it writes.
_IMPORTERS = {
    "ros2-bag:": {("foraging-real", "full")},
    "legacy-npz:": {("foraging-swarm", "states-only")} | {(w, "summary-only") for w in SIMULATED_WORLDS[:3]},
    "minari:": {("gymnasium", "full")},
    "gym-loop:": {("gymnasium", "full")},
}


def unverifiable(info: EpisodeInfo) -> bool:
    """Whether an episode's outcome rests on numbers no check can recompute (a ``summary-only``
    import of the original's results)."""
    return info.content == "summary-only"


def _fail(path: Path, detail: str) -> EpisodeError:
    return EpisodeError(path, f"metadata 'episode' {detail}")


def _check_import(path: Path, info: EpisodeInfo, attachments: dict[str, bytes]) -> None:
    prefix = next((p for p in _IMPORTERS if info.source.startswith(p)), None)
    if prefix is None:
        raise _fail(path, f"field source: {info.source!r} is no importer's ({', '.join(_IMPORTERS)})")
    if (info.world, info.content) not in _IMPORTERS[prefix]:
        raise _fail(
            path,
            f"fields world/content: {info.world!r}/{info.content!r}, but the {prefix[:-1]} importer writes "
            f"{' or '.join(f'{w}/{c}' for w, c in sorted(_IMPORTERS[prefix]))}",
        )
    note = import_note(path, attachments)
    if note is None:
        raise EpisodeError(path, "an imported episode (source set) carries no 'import.json' note of its import")
    if note.get("source") != info.source:
        raise EpisodeError(
            path, f"attachment 'import.json' names the source {note.get('source')!r}, the episode {info.source!r}"
        )


def _check_made_here(path: Path, info: EpisodeInfo, topics: dict[str, str], n_poses: int) -> None:
    if info.content != "full":
        raise _fail(path, f"field content: {info.content!r}, but only an imported episode (source set) lacks steps")
    if info.world == "foraging-real":
        for topic in ("/real/pose", "/real/outcome"):
            if topic not in topics:
                raise _fail(path, f"field world: 'foraging-real', but a live real trial records {topic}; this has none")
        if n_poses != info.steps:
            raise EpisodeError(path, f"a live real trial records a pose per step: {n_poses} for {info.steps} steps")
    elif info.world not in SIMULATED_WORLDS:
        raise _fail(path, f"field world: {info.world!r} is no world of this format")


def check_provenance(
    path: Path,
    info: EpisodeInfo,
    scenario: Scenario | None,
    topics: dict[str, str],
    attachments: dict[str, bytes],
    n_poses: int,
    *,
    salvaged: bool = False,
) -> None:
    """The episode's claims about what made it agree with its provenance and scenario (module doc);
    ``n_poses`` is how many ``/real/pose`` messages it holds, ``salvaged`` whether its summary was
    rebuilt from a crashed recording (which ran fewer steps than its scenario)."""
    if info.source:
        _check_import(path, info, attachments)
    else:
        _check_made_here(path, info, topics, n_poses)
    if scenario is None:
        if info.content != "summary-only":
            raise EpisodeError(path, "attachment 'scenario.toml' is missing")
        return
    tag = str(type(scenario).__struct_config__.tag)
    world = "foraging-swarm" if info.world == "foraging-real" else info.world  # a real trial runs a swarm scenario
    if tag != world:
        raise _fail(path, f"field world: {info.world!r}, but its scenario is a {tag!r} scenario")
    if info.true_model != scenario.true_model:
        raise _fail(path, f"field true_model: {info.true_model!r}, but its scenario says {scenario.true_model!r}")
    if not info.source.startswith("legacy-npz:") and info.policy != policy_name(scenario):
        raise _fail(
            path, f"field policy: {info.policy!r}, but its scenario's decision-maker is {policy_name(scenario)!r}"
        )
    short = salvaged and info.steps < scenario.steps
    if not info.source and info.world in SIMULATED_WORLDS and info.steps != scenario.steps and not short:
        raise _fail(path, f"field steps: {info.steps}, but its scenario runs {scenario.steps} steps")
