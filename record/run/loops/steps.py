"""Writing a finished world step of a foraging trial (its events, the optional Foxglove topics,
``/step``), and the ``/arbitration`` message every world's multi-model decision-maker writes."""

from __future__ import annotations

from collections.abc import Sequence

from policies import Arbitration
from policies.traffic import TrafficArbitration

from ...config.maps import GridMap
from ...episode.foxglove import grid_message, scene_message
from ...episode.schema import AgentStep, ArbitrationMsg, Event, Step
from ...episode.writer import EpisodeWriter

__all__ = ["FoxgloveTopics", "arbitration_message", "write_step"]


class FoxgloveTopics:
    """Writes the optional Foxglove topics of a step (the state at its start)."""

    def __init__(self, writer: EpisodeWriter, grid: GridMap) -> None:
        self.writer = writer
        self.grid = grid

    def step(self, t: int, food: dict[tuple[int, int], int], agents: Sequence[AgentStep]) -> None:
        g = self.grid
        self.writer.write("/foxglove/grid", grid_message(t, g.width, g.height, g.home, g.obstacles, food), t)
        self.writer.write("/foxglove/scene", scene_message(t, agents), t)


def write_step(
    writer: EpisodeWriter,
    t: int,
    agents: list[AgentStep],
    events: Sequence[Event],
    viz: FoxgloveTopics | None,
    food_at_start: dict[tuple[int, int], int] | None,
    steps: list[Step],
    all_events: list[Event],
) -> None:
    """Write a finished world step: its events, the optional Foxglove topics, then ``/step``; keep
    the step and its events for the summary."""
    for e in events:
        writer.write("/events", e, t)
    if viz is not None:
        assert food_at_start is not None
        viz.step(t, food_at_start, agents)
    step = Step(step=t, agents=agents)
    writer.write("/step", step, t)
    writer.end_step()
    steps.append(step)
    all_events.extend(events)


def arbitration_message(
    t: int,
    i: int,
    models: list[str],
    arb: Arbitration | TrafficArbitration,
    *,
    beliefs: list[list[float]] | None = None,
) -> ArbitrationMsg:
    """The ``/arbitration`` message of a multi-model decision (``beliefs``: the traffic models' own
    queue beliefs, see :class:`~record.episode.schema.ArbitrationMsg`)."""
    return ArbitrationMsg(
        step=t,
        agent=i,
        method=arb.method,
        models=models,
        votes=list(arb.votes),
        weights=list(arb.weights),
        scores=list(arb.scores),
        chosen=arb.chosen,
        beliefs=beliefs,
    )
