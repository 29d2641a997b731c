"""What a study changes from the original experiment, read from its study file.

Three sources, in the order :func:`study_differences` lists them:

* the fixes every study of a world carries — documented corrections of the original code or of the
  dissertation's printed tables that Groundhog always applies (docs/models.md);
* every scenario key an arm sets away from the original code at HEAD (the defaults are that code,
  so a non-default switch is a departure: an era variant, the dissertation's text where it differs
  from the code, or a setting the dissertation never ran), naming the arms that set it;
* the study file's own ``differences`` — departures no scenario key expresses (how its arms are
  arranged, a simulated stand-in for a physical experiment).

``groundhog reproduce`` prints them per study in its index, so a reader sees what was reproduced
as it was and what was changed.
"""

from __future__ import annotations

from collections.abc import Mapping

import msgspec

from .arms import Study
from .scenario import FullMapScenario, SwarmScenario, TrafficScenario

__all__ = ["WORLD_FIXES", "study_differences"]

#: Corrections every study of a world carries, in a sentence each (Groundhog Day's only where an arm replays).
WORLD_FIXES: Mapping[str, tuple[str, ...]] = {
    "foraging-fullmap": (),
    "foraging-swarm": (),
    "groundhog-day": (
        "Groundhog Day's virtual agents are kept apart from the occupancy grid: they block no cell and "
        "take no food (the original let replayed robots overwrite the shared map layers).",
    ),
    "traffic": (
        "The dissertation's code for this study is not public: the world and decision-makers follow "
        "its Appendix A text and tables.",
        "Printed table defects resolved: the T4 entry 0.04 read as 0.40 (as printed the table sums to "
        "0.64), observation rows normalised to sum to 1, the category '> 5' read as '≥ 5'.",
    ),
}

#: Scenario keys that are switches of the original code (their defaults are the code at HEAD), per
#: world; other keys (maps, steps, robots…) are the experiment's own parameters.
_SWITCHES: Mapping[type, tuple[str, ...]] = {
    FullMapScenario: ("reward_fallthrough",),
    SwarmScenario: (
        "heading_change",
        "out_of_map",
        "food_respawn",
        "terminal",
        "theta_g",
        "search_mpm",
        "listen_rule",
        "after_drop",
        "reached_latch",
        "avoidance",
        "footprint",
        "battery_rule",
        "reward_fallthrough",
        "replay_allow_short",
    ),
    TrafficScenario: ("boundary", "t4", "initial_belief"),
}


_WORLD: Mapping[type, str] = {
    FullMapScenario: "foraging-fullmap",
    SwarmScenario: "foraging-swarm",
    TrafficScenario: "traffic",
}


def _toml(value: object) -> str:
    """A value as a study file writes it."""
    return msgspec.toml.encode({"v": value}).decode().split("=", 1)[1].strip()


def _defaults(kind: type) -> dict[str, object]:
    return {f.name: f.default for f in msgspec.structs.fields(kind) if f.default is not msgspec.NODEFAULT}


def study_differences(study: Study) -> list[str]:
    """The departures of ``study`` from the original experiment, one sentence each (see the module doc)."""
    out: list[str] = []
    worlds = [_WORLD[type(a.scenario)] for a in study.arms]
    if any(isinstance(a.scenario, SwarmScenario) and a.scenario.replay_mode != "none" for a in study.arms):
        worlds.append("groundhog-day")
    for world in dict.fromkeys(worlds):
        out += WORLD_FIXES.get(world, ())
    seen: dict[tuple[str, str], list[str]] = {}
    for arm in study.arms:
        kind = type(arm.scenario)
        defaults = _defaults(kind)
        for key in _SWITCHES.get(kind, ()):
            value = getattr(arm.scenario, key)
            if key in defaults and value != defaults[key]:
                seen.setdefault((key, _toml(value)), []).append(arm.name)
    for (key, value), arms in seen.items():
        default = _toml(_defaults(type(study.arm(arms[0]).scenario))[key])
        which = "every arm" if len(arms) == len(study.arms) else ", ".join(arms)
        out.append(f"`{key} = {value}` (the original code at HEAD: {default}) in {which}; see docs/studies.md.")
    out += study.differences
    return out
