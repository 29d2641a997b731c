"""Per-agent trial metrics (spec ``foraging.md`` §2.12), computed from the episode's own records.

The live recorder and the salvage path both call :func:`summarize`, so a summary always agrees
with the ``/step`` and ``/events`` messages of its file.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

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

__all__ = ["FinalState", "summarize"]

FinalState = tuple[int, int, bool, int]  # x, y, has_food, battery


def summarize(
    steps: Sequence[Step],
    events: Sequence[Event],
    final: Sequence[FinalState],
    at_home: Callable[[int, int], bool],
    *,
    salvaged: bool = False,
) -> EpisodeSummary:
    """Build the ``summary`` record.

    Args:
        steps: the ``/step`` messages, in order (pre-step states, actions, rewards).
        events: the ``/events`` messages.
        final: each real agent's state after the last step, in id order.
        at_home: the world's home test.
        salvaged: mark a summary rebuilt from a crashed recording.
    """
    ids = [a.id for a in steps[0].agents if not a.virtual] if steps else list(range(len(final)))
    index = {agent_id: k for k, agent_id in enumerate(ids)}
    n = len(ids)
    U = [0] * n
    delivered = [0] * n
    failed = [0] * n
    died = [False] * n
    visits = [0] * n
    distance = [0] * n
    prev: list[tuple[int, int] | None] = [None] * n
    for step in steps:
        for k, a in enumerate(step.agents):
            if a.virtual:
                continue  # replayed agents come after the real ones and are not scored
            U[k] += a.reward
            p = prev[k]
            if p is not None:
                _move(k, p, (a.x, a.y), visits, distance, at_home)
            prev[k] = (a.x, a.y)
    for k, (x, y, _h, _b) in enumerate(final):
        p = prev[k]
        if p is not None:
            _move(k, p, (x, y), visits, distance, at_home)
    for e in events:
        if isinstance(e, GrabEvent):
            if not e.success:
                failed[index[e.agent]] += 1
        elif isinstance(e, DeliveryEvent):
            delivered[index[e.agent]] += 1
        elif isinstance(e, BatteryDiedEvent):
            died[index[e.agent]] = True
    agents = [
        AgentSummary(
            id=ids[k],
            U=float(U[k]),
            food_delivered=delivered[k],
            failed_grabs=failed[k],
            battery_died=died[k],
            home_visits=visits[k],
            distance=distance[k],
            final_x=final[k][0],
            final_y=final[k][1],
            final_has_food=final[k][2],
            final_battery=final[k][3],
        )
        for k in range(n)
    ]
    return EpisodeSummary(
        format=SUMMARY_FORMAT,
        steps_run=len(steps),
        agents=agents,
        U_total=float(sum(U)),
        food_delivered_total=sum(delivered),
        salvaged=salvaged,
    )


def _move(k, p, q, visits, distance, at_home) -> None:
    if p != q:
        distance[k] += 1
        if at_home(*q) and not at_home(*p):
            visits[k] += 1
