"""The colours ``replay render`` draws a foraging world in: the dissertation's, or a colour-blind-safe set.

* ``dissertation`` (the default) — the original figures' colours, shared with the Foxglove scene
  topic (:mod:`record.episode.foxglove`): robots red (heading E), blue (N), purple (W), food in four
  greens by heading, home and obstacles both black. Its food headings differ only in lightness
  (about 25 CIELAB units between neighbours) and home and obstacle cannot be told apart at all:
  right for matching the dissertation's pictures, not for a reader with a colour-vision deficiency.
* ``accessible`` — Okabe and Ito's colour-blind-safe categorical colours: robots vermillion (E),
  blue (N), reddish purple (W), orange (other); food bluish green (E), yellow (N), sky blue (W),
  pale brown (S); home light grey; obstacles black; an empty battery dark grey; replayed robots a
  lighter version of their colour. Every pair a reader must tell apart differs by at least 15 CIELAB
  units for normal vision and under simulated protanopia, deuteranopia and tritanopia (Machado,
  Oliveira and Fernandes 2009, full severity); a test holds it to that (:func:`separation`).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from record.episode import BLACK, food_color, robot_color

__all__ = ["PALETTES", "Palette", "separation"]

Color = tuple[float, float, float]


@dataclass(frozen=True)
class Palette:
    """How each thing of a foraging world is coloured."""

    name: str
    robot: Callable[[int, int, bool], Color]  # (heading, battery, virtual) → colour
    food: Callable[[int], Color]  # heading → colour
    home: Color
    obstacle: Color

    def distinct(self) -> dict[str, Color]:
        """Everything a reader must tell apart in a picture, by name."""
        return {
            "empty cell": (1.0, 1.0, 1.0),
            "robot E": self.robot(1, 1, False),
            "robot N": self.robot(3, 1, False),
            "robot W": self.robot(5, 1, False),
            "robot, battery empty": self.robot(1, 0, False),
            "food E": self.food(1),
            "food N": self.food(3),
            "food W": self.food(5),
            "home": self.home,
            "obstacle": self.obstacle,
        }


def _hex(code: str) -> Color:
    return tuple(int(code[k : k + 2], 16) / 255 for k in (1, 3, 5))  # type: ignore[return-value]


def _lighter(c: Color) -> Color:
    return tuple(0.45 * v + 0.55 for v in c)  # type: ignore[return-value]


_OI = {  # Okabe & Ito (2008), "Color Universal Design"
    "orange": _hex("#E69F00"),
    "sky blue": _hex("#56B4E9"),
    "bluish green": _hex("#009E73"),
    "yellow": _hex("#F0E442"),
    "blue": _hex("#0072B2"),
    "vermillion": _hex("#D55E00"),
    "reddish purple": _hex("#CC79A7"),
}
_ACCESSIBLE_ROBOT = {0: _OI["vermillion"], 1: _OI["vermillion"], 3: _OI["blue"], 5: _OI["reddish purple"]}
_ACCESSIBLE_FOOD = {1: _OI["bluish green"], 3: _OI["yellow"], 5: _OI["sky blue"], 7: _hex("#C8A67A")}
_EMPTY_BATTERY = (0.33, 0.33, 0.33)


def _accessible_robot(heading: int, battery: int, virtual: bool) -> Color:
    base = _EMPTY_BATTERY if battery == 0 else _ACCESSIBLE_ROBOT.get(heading, _OI["orange"])
    return _lighter(base) if virtual else base


PALETTES: Mapping[str, Palette] = {
    "dissertation": Palette("dissertation", robot_color, food_color, BLACK, BLACK),
    "accessible": Palette(
        "accessible",
        _accessible_robot,
        lambda heading: _ACCESSIBLE_FOOD.get(heading, _OI["bluish green"]),
        (0.78, 0.78, 0.78),
        BLACK,
    ),
}

# -- how far apart colours look ----------------------------------------------------------------------
#: Machado, Oliveira & Fernandes (2009): linear-RGB simulation of each dichromacy at severity 1.0.
_DICHROMACY = {
    "protanopia": np.array(
        [[0.152286, 1.052583, -0.204868], [0.114503, 0.786281, 0.099216], [-0.003882, -0.048116, 1.051998]]
    ),
    "deuteranopia": np.array(
        [[0.367322, 0.860646, -0.227968], [0.280085, 0.672501, 0.047413], [-0.011820, 0.042940, 0.968881]]
    ),
    "tritanopia": np.array(
        [[1.255528, -0.076749, -0.178779], [-0.078411, 0.930809, 0.147602], [0.004733, 0.691367, 0.303900]]
    ),
}


def _linear(c: np.ndarray) -> np.ndarray:
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _lab(linear: np.ndarray) -> np.ndarray:
    xyz = linear @ np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]]).T
    xyz = xyz / np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > (6 / 29) ** 3, np.cbrt(xyz), xyz / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.stack([116 * f[..., 1] - 16, 500 * (f[..., 0] - f[..., 1]), 200 * (f[..., 1] - f[..., 2])], axis=-1)


def separation(palette: Palette) -> dict[str, tuple[float, str, str]]:
    """For normal vision and each simulated dichromacy, the smallest CIELAB distance (ΔE*ab)
    between two of the things a reader must tell apart, and which two they are."""
    named = palette.distinct()
    names = list(named)
    linear = _linear(np.array([named[n] for n in names], dtype=float))
    out: dict[str, tuple[float, str, str]] = {}
    for vision, matrix in {"normal": np.eye(3), **_DICHROMACY}.items():
        lab = _lab(np.clip(linear @ matrix.T, 0.0, 1.0))
        out[vision] = min(
            (float(np.linalg.norm(lab[i] - lab[j])), names[i], names[j])
            for i, j in itertools.combinations(range(len(names)), 2)
        )
    return out
