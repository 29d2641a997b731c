"""The dissertation's colour conventions for drawing foraging worlds (spec ``foraging.md`` §12).

Shared by the picture renderer (:mod:`replay.render`) and the Foxglove scene topic.
"""

from __future__ import annotations

__all__ = ["BLACK", "FOOD_COLORS", "food_color", "robot_color"]

BLACK = (0.0, 0.0, 0.0)
_ROBOT = {0: (1.0, 0.0, 0.0), 1: (1.0, 0.0, 0.0), 3: (0.0, 0.0, 1.0), 5: (0.5, 0.0, 0.5)}
_ROBOT_LIGHT = {0: (1.0, 0.6, 0.6), 1: (1.0, 0.6, 0.6), 3: (0.6, 0.6, 1.0), 5: (0.8, 0.6, 0.8)}
_OTHER, _OTHER_LIGHT = (1.0, 0.5, 0.0), (1.0, 0.8, 0.6)
_DEAD, _DEAD_LIGHT = (0.25, 0.25, 0.25), (0.8, 0.8, 0.8)
#: Food green by heading: E bright, N medium-bright, W medium-dark, S dark.
FOOD_COLORS = {1: (0.0, 1.0, 0.0), 3: (0.0, 0.8, 0.0), 5: (0.0, 0.6, 0.0), 7: (0.0, 0.4, 0.0)}
_FOOD_OTHER = (0.0, 0.7, 0.0)


def robot_color(heading: int, battery: int, virtual: bool) -> tuple[float, float, float]:
    """Red (E or unset), blue (N), purple (W), grey when dead; light versions for virtual agents.

    Other headings, which the original never draws, are orange.
    """
    if battery == 0:
        return _DEAD_LIGHT if virtual else _DEAD
    if virtual:
        return _ROBOT_LIGHT.get(heading, _OTHER_LIGHT)
    return _ROBOT.get(heading, _OTHER)


def food_color(heading: int) -> tuple[float, float, float]:
    return FOOD_COLORS.get(heading, _FOOD_OTHER)
