"""The summary counts what the steps show: a move whenever an agent's cell changes (the cell after
the last step included), a home visit whenever it enters home from outside, U the sum of rewards."""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from policies import HomeArea
from record.episode.schema import DeliveryEvent, GrabEvent
from record.episode.summary import summarize_arrays

HOME = HomeArea([(0, 0), (0, 1), (1, 0), (1, 1)])


def _counted(cells: list[tuple[int, int]]) -> tuple[int, int]:
    """Moves and home entries along one agent's path, one cell at a time."""
    moves = visits = 0
    for (x0, y0), (x1, y1) in itertools.pairwise(cells):
        if (x0, y0) != (x1, y1):
            moves += 1
            if HOME.contains(x1, y1) and not HOME.contains(x0, y0):
                visits += 1
    return moves, visits


_CELL_AND_REWARD = st.tuples(st.integers(0, 3), st.integers(0, 3), st.integers(-5, 5))
_CELL = st.tuples(st.integers(0, 3), st.integers(0, 3))


@given(
    st.integers(0, 3).flatmap(
        lambda n: st.tuples(
            st.just(n),
            st.lists(st.lists(_CELL_AND_REWARD, min_size=n, max_size=n), max_size=12),
            st.lists(_CELL, min_size=n, max_size=n),
        )
    )
)
def test_the_summary_counts_moves_visits_and_rewards(case) -> None:
    n, steps, final_cells = case
    x = np.array([[c[0] for c in row] for row in steps], dtype=np.int64).reshape(len(steps), n)
    y = np.array([[c[1] for c in row] for row in steps], dtype=np.int64).reshape(len(steps), n)
    reward = np.array([[c[2] for c in row] for row in steps], dtype=np.int64).reshape(len(steps), n)
    final = [(fx, fy, False, 1) for fx, fy in final_cells]
    events = [GrabEvent(step=0, agent=0, x=0, y=0, success=False, food_heading=None)] if n else []
    events += [DeliveryEvent(step=0, agent=n - 1, x=0, y=0)] if n else []
    summary = summarize_arrays(list(range(n)), x, y, reward, events, final, HOME)
    assert summary.steps_run == len(steps)
    for k, agent in enumerate(summary.agents):
        path = [(int(x[t, k]), int(y[t, k])) for t in range(len(steps))] + ([final_cells[k]] if steps else [])
        assert (agent.distance, agent.home_visits) == _counted(path)
        assert float(sum(int(reward[t, k]) for t in range(len(steps)))) == agent.U
        assert agent.failed_grabs == (1 if k == 0 else 0) and agent.food_delivered == (1 if k == n - 1 else 0)
    assert summary.U_total == sum(a.U for a in summary.agents)
