"""Text maps (record.maps): decoding, round trips and errors."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from record.config import parse_map
from record.errors import MapError
from tests.conftest import MAPS


def test_5x5_maps_match_the_spec():
    """Food order, clusters, home and start cell of the 5x5 maps (spec §2.3)."""
    headings = {"5x5-t0": (1, 1), "5x5-t1": (3, 1), "5x5-t2": (5, 1)}
    for name, (west, east) in headings.items():
        m = parse_map((MAPS / f"{name}.txt").read_text())
        assert [(x, y) for x, y, _ in m.food] == [(0, 3), (0, 4), (1, 4), (3, 4), (4, 3), (4, 4)]
        assert [m.food_cluster(x) for x, _, _ in m.food] == [1, 1, 1, 0, 0, 0]
        assert [h for *_, h in m.food] == [west] * 3 + [east] * 3
        assert m.home == ((1, 0),) and m.home_pos == (1, 0)
        assert m.robots == ((0, 0),)
        assert (m.width, m.height) == (5, 5)


cells = st.sampled_from(list(".H#12345678"))


@st.composite
def maps(draw):
    w = draw(st.integers(1, 9))
    h = draw(st.integers(1, 7))
    grid = [[draw(cells) for _ in range(w)] for _ in range(h)]
    n_robots = draw(st.integers(0, min(4, w * h)))
    free = [(x, y) for y in range(h) for x in range(w)]
    spots = draw(st.permutations(free))[:n_robots]
    for i, (x, y) in enumerate(spots):
        grid[y][x] = chr(ord("a") + i)
    return "\n".join("".join(row) for row in grid) + "\n"


@given(maps())
def test_text_round_trip(text):
    """parse → to_text gives the same text (comments aside)."""
    assert parse_map(text).to_text() == text


def test_comments_and_blank_lines_are_ignored():
    assert parse_map("; a comment\n\n.H\na.\n").robots == ((0, 0),)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("..\n...\n", "line 2: expected 2 cells"),
        (".X\n", "unknown cell 'X'"),
        ("a.\n.a\n", "robot 'a' appears twice"),
        ("b.\n..\n", "without gaps"),
        ("", "no rows"),
    ],
)
def test_malformed_maps_are_rejected(text, message):
    with pytest.raises(MapError, match=message):
        parse_map(text, name="bad")
