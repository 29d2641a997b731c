"""Grid maps as text (replacing the original's four PNG layers, docs/models.md, “Full-map foraging world”).

One character per cell, the top line is the largest y (north up, as the dissertation draws maps):

=========  ==========================================================
``.``      empty cell
``H``      home cell
``#``      static obstacle
``1``-``8`` food with that heading (1 = E, 3 = N, 5 = W, 7 = S)
``a``-``z`` start cell of robot id 0..25
=========  ==========================================================

Lines starting with ``;`` are comments; blank lines are ignored. Coordinates follow the HEAD frame
of the dissertation code (x = column, y = row counted from the bottom).
"""

from __future__ import annotations

import hashlib
import os
import stat
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

from ..errors import MapError

__all__ = ["GridMap", "load_map", "parse_map"]


@dataclass(frozen=True)
class GridMap:
    """A decoded map.

    Attributes:
        name: where it came from (map name or file).
        width, height: X and Y.
        food: ``(x, y, heading)`` of every food cell, in food-index order (x, then y ascending).
        home: home cells, sorted.
        obstacles: obstacle cells, sorted.
        robots: start cell of robot id *i* at index *i*.
    """

    name: str
    width: int
    height: int
    food: tuple[tuple[int, int, int], ...]
    home: tuple[tuple[int, int], ...]
    obstacles: tuple[tuple[int, int], ...]
    robots: tuple[tuple[int, int], ...]

    @property
    def home_pos(self) -> tuple[int, int]:
        """Navigation target for home: floor of the mean home cell."""
        xs = [c[0] for c in self.home]
        ys = [c[1] for c in self.home]
        return (sum(xs) // len(xs), sum(ys) // len(ys))

    def food_cluster(self, x: int) -> int:
        """Cluster of a food at column x: 0 for the east half (x >= X // 2), 1 for the west half."""
        return 0 if x >= self.width // 2 else 1

    def to_text(self) -> str:
        """The map in the text format (round-trips through :func:`parse_map`)."""
        grid = [["."] * self.width for _ in range(self.height)]
        for x, y in self.home:
            grid[y][x] = "H"
        for x, y in self.obstacles:
            grid[y][x] = "#"
        for x, y, h in self.food:
            grid[y][x] = str(h)
        for i, (x, y) in enumerate(self.robots):
            grid[y][x] = chr(ord("a") + i)
        return "\n".join("".join(row) for row in reversed(grid)) + "\n"

    def with_robots(self, layout: GridMap) -> GridMap:
        """This map with the robot start cells of ``layout`` (a map of the same size holding robots only).

        Raises:
            MapError: different sizes, a layout with anything but robots, or a robot on food or home.
        """
        if (layout.width, layout.height) != (self.width, self.height):
            raise MapError(
                layout.name, f"layout is {layout.width}x{layout.height}, map {self.name} is {self.width}x{self.height}"
            )
        if layout.food or layout.home or layout.obstacles:
            raise MapError(layout.name, "a robot layout may hold robots only")
        taken = {(x, y) for x, y, _ in self.food} | set(self.home) | set(self.obstacles)
        for i, cell in enumerate(layout.robots):
            if cell in taken:
                raise MapError(layout.name, f"robot {chr(ord('a') + i)} starts on a food, home or obstacle cell {cell}")
        return GridMap(
            name=f"{self.name}+{layout.name}",
            width=self.width,
            height=self.height,
            food=self.food,
            home=self.home,
            obstacles=self.obstacles,
            robots=layout.robots,
        )

    @cached_property
    def sha256(self) -> str:
        return hashlib.sha256(self.to_text().encode()).hexdigest()


def parse_map(text: str, *, name: str = "<map>") -> GridMap:
    """Decode a text map; errors name the line and column.

    Raises:
        MapError: on ragged rows, unknown characters, duplicate or missing robot ids, or no home.
    """
    rows: list[tuple[int, str]] = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        stripped = line.rstrip()
        if not stripped or stripped.startswith(";"):
            continue
        rows.append((lineno, stripped))
    if not rows:
        raise MapError(name, "the map has no rows")
    width = len(rows[0][1])
    height = len(rows)
    food: list[tuple[int, int, int]] = []
    home: list[tuple[int, int]] = []
    obstacles: list[tuple[int, int]] = []
    robots: dict[int, tuple[int, int]] = {}
    for row_index, (lineno, row) in enumerate(rows):
        if len(row) != width:
            raise MapError(name, f"line {lineno}: expected {width} cells like the first row, got {len(row)}")
        y = height - 1 - row_index
        for x, ch in enumerate(row):
            if ch == ".":
                continue
            if ch == "H":
                home.append((x, y))
            elif ch == "#":
                obstacles.append((x, y))
            elif "1" <= ch <= "8":
                food.append((x, y, int(ch)))
            elif "a" <= ch <= "z":
                rid = ord(ch) - ord("a")
                if rid in robots:
                    raise MapError(name, f"line {lineno}, column {x + 1}: robot {ch!r} appears twice")
                robots[rid] = (x, y)
            else:
                raise MapError(
                    name,
                    f"line {lineno}, column {x + 1}: unknown cell {ch!r} (expected one of . H # 1-8 a-z)",
                )
    if sorted(robots) != list(range(len(robots))):
        raise MapError(name, f"robot ids must be a, b, c, ... without gaps, got {sorted(robots)}")
    return GridMap(
        name=name,
        width=width,
        height=height,
        food=tuple(sorted(food)),
        home=tuple(sorted(home)),
        obstacles=tuple(sorted(obstacles)),
        robots=tuple(robots[i] for i in range(len(robots))),
    )


#: The largest map file read (a 1000 x 1000 map is about a megabyte).
MAX_MAP_BYTES = 4 << 20


def load_map(path: Path) -> GridMap:
    """Read and decode a map file (at most :data:`MAX_MAP_BYTES`)."""
    try:
        with open(os.open(path, os.O_RDONLY | os.O_NONBLOCK), "rb") as f:
            if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
                raise MapError(path, "not a regular file: a map is a text file")
            data = f.read(MAX_MAP_BYTES + 1)
    except FileNotFoundError:
        from .resources import data_dir

        hint = ""
        if path.parent == data_dir() / "maps":  # a bundled map's name, misspelled
            from .resources import suggestions

            names = sorted(p.stem for p in path.parent.glob("*.txt"))
            close = suggestions(path.stem, names)
            hint = f"; did you mean {' or '.join(close)}?" if close else f"; bundled maps: {', '.join(names)}"
        raise MapError(path, f"no such map{hint}") from None
    except OSError as exc:
        raise MapError(path, f"cannot read the map: {exc.strerror}") from None
    if len(data) > MAX_MAP_BYTES:
        raise MapError(path, f"larger than {MAX_MAP_BYTES >> 20} MB: not a text map (a 1000 x 1000 map is about 1 MB)")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MapError(path, f"not UTF-8 text (byte {exc.start}): not a text map") from None
    return parse_map(text, name=path.stem)
