"""Per-agent trial metrics (docs/episode-format.md, “/summary”), computed from the episode's own records.

Every path that writes an episode — the trial loops, the live recorder, the importers and the
salvage path — calls :func:`summarize` (or, with the steps already as arrays,
:func:`summarize_arrays`), so a summary always agrees with the ``/step`` and ``/events`` messages
of its file:

* U: the sum of the agent's rewards;
* distance: steps in which its cell changed (the cell after the last step included);
* home visits: entries into home from outside (the "at home" test of :class:`policies.HomeArea`);
* food delivered, failed grabs, battery died: counted from the events.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from policies import HomeArea

from .schema import (
    SUMMARY_FORMAT,
    AgentSummary,
    BatteryDiedEvent,
    DeliveryEvent,
    EpisodeSummary,
    Event,
    GrabEvent,
    Step,
)

__all__ = ["FinalState", "summarize", "summarize_arrays", "summarize_states", "summary_of_return"]

FinalState = tuple[int, int, bool, int]  # x, y, has_food, battery


def summarize(
    steps: Sequence[Step],
    events: Sequence[Event],
    final: Sequence[FinalState],
    home: HomeArea,
    *,
    salvaged: bool = False,
) -> EpisodeSummary:
    """Build the ``summary`` record.

    Args:
        steps: the ``/step`` messages, in order (pre-step states, actions, rewards).
        events: the ``/events`` messages.
        final: each real agent's state after the last step, in id order.
        home: the world's home region.
        salvaged: mark a summary rebuilt from a crashed recording.
    """
    ids = [a.id for a in steps[0].agents if not a.virtual] if steps else list(range(len(final)))
    n = len(ids)
    # the real agents come first in every step; replayed ones after them are not scored
    scored = [a for s in steps for a in s.agents[:n]]  # one pass over the steps, then a column each
    shape = (len(steps), n)
    x = np.array([a.x for a in scored], dtype=np.int64).reshape(shape)
    y = np.array([a.y for a in scored], dtype=np.int64).reshape(shape)
    reward = np.array([a.reward for a in scored], dtype=np.int64).reshape(shape)
    return summarize_arrays(ids, x, y, reward, events, final, home, salvaged=salvaged)


def summarize_arrays(
    ids: Sequence[int],
    x: np.ndarray,
    y: np.ndarray,
    reward: np.ndarray,
    events: Sequence[Event],
    final: Sequence[FinalState],
    home: HomeArea,
    *,
    salvaged: bool = False,
) -> EpisodeSummary:
    """:func:`summarize` with the real agents' cells and rewards as ``(steps, agents)`` arrays."""
    n = len(ids)
    index = {agent_id: k for k, agent_id in enumerate(ids)}
    delivered = [0] * n
    failed = [0] * n
    died = [False] * n
    for e in events:
        if isinstance(e, GrabEvent):
            if not e.success:
                failed[index[e.agent]] += 1
        elif isinstance(e, DeliveryEvent):
            delivered[index[e.agent]] += 1
        elif isinstance(e, BatteryDiedEvent):
            died[index[e.agent]] = True
    U = reward.sum(axis=0).tolist() if len(reward) else [0] * n
    # every agent at once: its cells, then the cell after the last step (none without steps)
    if len(x):
        xs = np.empty((len(x) + 1, n), dtype=x.dtype)
        ys = np.empty((len(y) + 1, n), dtype=y.dtype)
        xs[:-1], ys[:-1] = x, y
        xs[-1] = [f[0] for f in final]
        ys[-1] = [f[1] for f in final]
    else:
        xs, ys = x, y
    moved = (xs[1:] != xs[:-1]) | (ys[1:] != ys[:-1])
    at_home = home.contains_all(xs, ys)
    distances = moved.sum(axis=0).tolist()
    visits = (moved & at_home[1:] & ~at_home[:-1]).sum(axis=0).tolist()
    agents = []
    for k in range(n):
        agents.append(
            AgentSummary(
                id=ids[k],
                U=float(U[k]),
                food_delivered=delivered[k],
                failed_grabs=failed[k],
                battery_died=died[k],
                home_visits=int(visits[k]),
                distance=int(distances[k]),
                final_x=final[k][0],
                final_y=final[k][1],
                final_has_food=final[k][2],
                final_battery=final[k][3],
            )
        )
    return EpisodeSummary(
        format=SUMMARY_FORMAT,
        steps_run=len(x),
        agents=agents,
        U_total=float(sum(U)),
        food_delivered_total=sum(delivered),
        salvaged=salvaged,
    )


def summarize_states(
    ids: Sequence[int],
    x: np.ndarray,
    y: np.ndarray,
    has_food: np.ndarray,
    battery: np.ndarray,
    home: HomeArea,
) -> EpisodeSummary:
    """The summary of a recording that kept states only (the original simulator's Groundhog Day
    recordings): what the states determine — deliveries (food carried at home, gone the next step),
    cells moved, home visits, a battery at 0 — and no U, no failed grabs."""
    n = len(ids)
    steps = len(x)
    agents = []
    for k in range(n):
        xs, ys, food = x[:, k], y[:, k], has_food[:, k].astype(bool)
        at_home = home.contains_all(xs, ys)
        moved = (xs[1:] != xs[:-1]) | (ys[1:] != ys[:-1])
        delivered = int((food[:-1] & ~food[1:] & at_home[:-1]).sum())
        visits = int((at_home[1:] & ~at_home[:-1]).sum())
        agents.append(
            AgentSummary(
                id=ids[k],
                U=None,
                food_delivered=delivered,
                failed_grabs=None,
                battery_died=bool((battery[:, k] == 0).any()),
                home_visits=visits,
                distance=int(moved.sum()),
                final_x=int(xs[-1]) if steps else None,
                final_y=int(ys[-1]) if steps else None,
                final_has_food=bool(food[-1]) if steps else None,
                final_battery=int(battery[-1, k]) if steps else None,
            )
        )
    return EpisodeSummary(
        format=SUMMARY_FORMAT,
        steps_run=steps,
        agents=agents,
        U_total=None,
        food_delivered_total=sum(a.food_delivered for a in agents),
    )


def summary_of_return(steps: int, total: float) -> EpisodeSummary:
    """The summary of a one-agent episode whose outcome is its return (traffic, Gymnasium): ``U``
    the sum of its rewards over ``steps`` steps, no foraging counts."""
    agent = AgentSummary(
        id=0,
        U=float(total),
        food_delivered=0,
        failed_grabs=None,
        battery_died=False,
        home_visits=0,
        distance=0,
        final_x=None,
        final_y=None,
        final_has_food=None,
        final_battery=None,
    )
    return EpisodeSummary(
        format=SUMMARY_FORMAT, steps_run=steps, agents=[agent], U_total=float(total), food_delivered_total=0
    )
