"""Writing a finished world step of a foraging trial (its events, the optional Foxglove topics,
``/step``), the ``/arbitration`` message every world's multi-model decision-maker writes, and the
``/ate`` and ``/interactions`` messages of an AT&E robot's notes."""

from __future__ import annotations

from collections.abc import Sequence

from policies import Arbitration
from policies.swarm import ApproachMPM, ApproachSampled, GoalSampled, Heard, Note, SearchMPM
from policies.traffic import TrafficArbitration

from ...config.maps import GridMap
from ...episode import schema
from ...episode.foxglove import grid_message, scene_message
from ...episode.schema import AgentStep, ArbitrationMsg, ATERecord, Event, Interaction, Step
from ...episode.writer import EpisodeWriter

__all__ = ["FoxgloveTopics", "arbitration_message", "note_message", "write_step"]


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


def note_message(t: int, i: int, note: Note) -> tuple[str, ATERecord | Interaction]:
    """The topic and message of a note robot ``i`` made deciding step ``t`` (the messages the
    compiled swarm loop encodes: :mod:`record.episode.compiled.swarm_json`)."""
    if isinstance(note, Heard):
        return "/interactions", Interaction(
            step=t, listener=i, speaker=note.speaker, speaker_virtual=note.virtual, heard=note.memory
        )
    record: ATERecord
    if isinstance(note, GoalSampled):
        record = schema.GoalSampled(step=t, agent=i, x=note.x, y=note.y)
    elif isinstance(note, ApproachSampled):
        record = schema.ApproachSampled(step=t, agent=i, direction=note.direction, weights=list(note.weights))
    elif isinstance(note, SearchMPM):
        record = schema.SearchMPM(step=t, agent=i, empty_goals=note.empty_goals)
    elif isinstance(note, ApproachMPM):
        record = schema.ApproachMPM(step=t, agent=i, x=note.x, y=note.y)
    else:
        raise TypeError(f"not an AT&E note: {note!r}")
    return "/ate", record
