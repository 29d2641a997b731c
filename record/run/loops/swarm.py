"""The trial loop of the swarm world, compiled: a whole AT&E (or baseline) trial in one call.

Each step, robots act one after another in id order (docs/models.md, “Swarm foraging world”): a robot past
the first stops acting for good once everything is delivered (``terminal = "freeze"``); otherwise
its heading may change at the start of its turn, it perceives its submap (with the virtual agents
of the step, Groundhog Day), the AT&E rules decide (:func:`policies.swarm.act`) and the world
applies the action (:mod:`record.worlds.swarm`); the memory it now shares is what later robots
perceive. After every robot, food may respawn. The loop composes those rules and keeps what it saw
as arrays — every agent's step row, the event and note logs — which
:func:`record.episode.compiled.swarm_json.encode_trial` turns into the episode's messages.

Draws come from one stream per generator (:mod:`policies.draws`): stream 0 the world's, stream
i + 1 robot i's, words drawn before the loop. If a stream, a log or the message buffer runs short,
the loop is run again from the start with more room — the trial is a pure function of its seed,
so the result is the same. ``NUMBA_DISABLE_JIT=1`` runs the same loop as plain Python.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from policies import HomeArea, njit
from policies.draws import Draws, new_streams
from policies.jit import borrowed
from policies.swarm import ENTRY_FIELDS, NoteLog, Sight, SwarmState, act
from policies.swarm.ate import EXHAUSTED, LOG_FULL, STUCK, Scratch
from policies.swarm.state import S_MEMORY, ATEArrays

from ...config.arms import Arm
from ...config.maps import GridMap
from ...config.scenario import SwarmScenario
from ...episode.compiled.swarm_json import (
    S_ACTION,
    S_BATTERY,
    S_HAS_FOOD,
    S_HEADING,
    S_PERSONALITY,
    S_REWARD,
    S_TASK,
    S_X,
    S_Y,
    STEP_FIELDS,
    TASK_CODES,
    TOPIC_NAMES,
    TOPIC_STEP,
    Messages,
    encode_trial,
)
from ...episode.compiled.swarm_json import S_MEMORY as STEP_MEMORY
from ...episode.schema import AgentStep, EpisodeSummary, SharedMemory
from ...episode.summary import summarize_arrays
from ...episode.writer import EpisodeWriter
from ...errors import RecordError
from ...worlds.swarm import (
    N_VIRTUAL,
    P_PAD,
    R_BATTERY,
    R_HAS_FOOD,
    R_HEADING,
    R_PERSONALITY,
    R_X,
    R_Y,
    EventLog,
    SwarmArrays,
    SwarmRules,
    WorldArrays,
    apply,
    begin_turn,
    end_step,
    frozen,
    heading_of,
    perceive,
)
from ..decision_makers import ate_options, swarm_knowledge
from ..groundhog_day import VirtualAgents
from ..resources import Resources
from .steps import FoxgloveTopics

__all__ = ["SwarmKit", "run_swarm"]

_FROZEN = TASK_CODES.index("FROZEN")
_OK = 0


class TrialLog(NamedTuple):
    """What a compiled trial keeps besides the events and notes: every agent's step row
    (``steps[t, k]``, columns ``S_…`` of :mod:`record.episode.compiled.swarm_json`), where the notes
    and events of each step end, and the food layer at the start of each step (``snapshots``, for
    the Foxglove topics)."""

    steps: np.ndarray
    notes_end: np.ndarray
    events_end: np.ndarray
    snapshots: np.ndarray


@njit
def _frozen_row(row: np.ndarray, r: np.ndarray, memory: np.ndarray) -> None:
    """The step row of a robot that no longer acts (the terminal quirk)."""
    row[S_X], row[S_Y], row[S_HAS_FOOD], row[S_BATTERY] = r[R_X], r[R_Y], r[R_HAS_FOOD], r[R_BATTERY]
    row[S_HEADING], row[S_TASK], row[S_ACTION], row[S_REWARD] = r[R_HEADING], _FROZEN, 0, 0
    row[S_PERSONALITY] = r[R_PERSONALITY]
    for c in range(5):
        row[STEP_MEMORY + c] = memory[c]


@njit
def _trial(
    world: WorldArrays,
    ate: ATEArrays,
    draws: Draws,
    virtual: np.ndarray,
    n_virtual: int,
    notes: NoteLog,
    events: EventLog,
    log: TrialLog,
    entries: np.ndarray,
    scratch: Scratch,
    keep_snapshots: bool,
) -> int:
    """One whole trial (see the module); 0, or the code of what ran short (EXHAUSTED, LOG_FULL) or
    went wrong (STUCK)."""
    world, ate, draws, virtual, notes, events, log, entries, scratch = borrowed(
        (world, ate, draws, virtual, notes, events, log, entries, scratch)
    )
    robots, memory, params, cells = world.robots, world.memory, world.params, world.cells
    n = robots.shape[0]
    pad = params[P_PAD]
    width, height = world.home_x.shape[0], world.home_y.shape[0]
    for t in range(log.steps.shape[0]):
        frame = virtual[t if n_virtual else 0]
        if keep_snapshots:
            for x in range(width):
                for y in range(height):
                    log.snapshots[t, x, y] = cells[x + pad, y + pad] & 15
        for i in range(n):
            row = log.steps[t, i]
            r = robots[i]
            if i > 0 and frozen(params):  # the original's terminal quirk: robot 0 keeps acting
                _frozen_row(row, r, memory[i])
                continue
            if not begin_turn(i, t, world, events):
                return LOG_FULL
            x, y, has_food, battery = r[R_X], r[R_Y], r[R_HAS_FOOD], r[R_BATTERY]
            row[S_X], row[S_Y], row[S_HAS_FOOD], row[S_BATTERY], row[S_HEADING] = x, y, has_food, battery, r[R_HEADING]
            sight = Sight(entries, perceive(i, world, frame, n_virtual, entries))
            action, task = act(i, x, y, has_food != 0, battery, sight, t, ate, draws, i + 1, notes, scratch)
            if action < 0:
                return action
            reward, status = apply(i, action, t, world, draws, events)
            if status <= 0:
                return EXHAUSTED if status == 0 else LOG_FULL
            row[S_TASK], row[S_ACTION], row[S_REWARD] = task, action, reward
            row[S_PERSONALITY] = r[R_PERSONALITY]
            for c in range(5):
                memory[i, c] = ate.state[i, S_MEMORY + c]
                row[STEP_MEMORY + c] = memory[i, c]
        if not end_step(world, draws):
            return EXHAUSTED
        log.notes_end[t] = notes.used[0]
        log.events_end[t] = events.used[0]
    return _OK


class SwarmKit:
    """Everything one process needs to run the trials of one swarm arm, allocated once: the world's
    and the robots' arrays, the logs, the scratch rows and the output buffers (grown when short).

    Args:
        sc: the arm's scenario (robot counts resolved).
        grid: its map.
        virtual: how many virtual agents every step holds (Groundhog Day).
    """

    def __init__(self, sc: SwarmScenario, grid: GridMap, virtual: int = 0) -> None:
        personalities = sc.personalities
        n = len(personalities)
        self.steps_n = sc.steps
        self.world = SwarmArrays(grid, personalities, [heading_of(p) for p in personalities], SwarmRules.of(sc))
        self.robots = SwarmState(
            [swarm_knowledge(sc, grid, i) for i in range(n)], [ate_options(sc, p) for p in personalities], n + virtual
        )
        side = 2 * sc.perception_range + 1
        self.entries = np.zeros((side * side * (5 + virtual), ENTRY_FIELDS), dtype=np.int64)
        self.scratch = Scratch.empty(self.entries.shape[0])
        self.notes = NoteLog.empty(n * sc.steps + 256)
        self.events = EventLog.empty(3 * n * sc.steps + 64)
        no_snapshots = np.zeros((1, 1, 1), dtype=np.int64)
        steps = np.zeros((sc.steps, n, STEP_FIELDS), dtype=np.int64)
        self.log = TrialLog(steps, np.zeros(sc.steps, dtype=np.int64), np.zeros(sc.steps, dtype=np.int64), no_snapshots)
        self.words_per_stream = sc.steps + 64
        self.messages = Messages.empty(sc.steps * (260 * n + 256) + 65536, sc.steps * 4 + 1024)
        self.ids = np.arange(n, dtype=np.int64)
        self.home = HomeArea(grid.home)

    @property
    def steps(self) -> np.ndarray:
        """Every agent's step row of the last trial (``steps[t, k]``)."""
        return self.log.steps

    def run(self, generators: Sequence[np.random.Generator], virtual: VirtualAgents | None, foxglove: bool) -> None:
        """Run one trial from the generators' current (fresh) states, growing whatever ran short."""
        saved = [g.bit_generator.state for g in generators]
        if virtual is not None:
            rows = virtual.rows()
            n_virtual = len(virtual.sources)
        else:
            rows = np.zeros((1, 1, N_VIRTUAL), dtype=np.int64)
            n_virtual = 0
        if foxglove and self.log.snapshots.shape[0] != self.steps_n:
            size = self.world.grid.width, self.world.grid.height
            self.log = self.log._replace(snapshots=np.zeros((self.steps_n, *size), dtype=np.int64))
        for _attempt in range(40):
            for g, s in zip(generators, saved, strict=True):
                g.bit_generator.state = s
            draws = new_streams(list(generators), self.words_per_stream)
            self.world.reset()
            self.robots.reset()
            self.notes.clear()
            self.events.clear()
            status = _trial(
                self.world.packed,
                self.robots.packed,
                draws,
                rows,
                n_virtual,
                self.notes,
                self.events,
                self.log,
                self.entries,
                self.scratch,
                foxglove,
            )
            if status == _OK:
                return
            if status == EXHAUSTED:
                self.words_per_stream *= 4
            elif status == LOG_FULL:
                self.notes = NoteLog.empty(self.notes.rows.shape[0] * 4)
                self.events = EventLog.empty(self.events.rows.shape[0] * 4)
            elif status == STUCK:
                raise RecordError("the AT&E FSM did not emit an action in 64 state changes")
            else:
                raise RecordError(f"the swarm trial loop failed (status {status})")
        raise RecordError("the swarm trial loop ran short of room forty times")

    def encode(self, virtual: VirtualAgents | None) -> int:
        """Encode the trial's messages into ``messages``; return how many (growing it if short)."""
        if virtual is not None:
            vjson, vstart = virtual.json()
        else:
            vjson, vstart = np.zeros(1, dtype=np.uint8), np.zeros(self.steps_n + 1, dtype=np.int64)
        log, notes = self.log, self.notes
        for _attempt in range(16):
            n = encode_trial(
                log.steps,
                self.ids,
                notes.rows,
                notes.weights,
                log.notes_end,
                self.events.rows,
                log.events_end,
                vjson,
                vstart,
                self.messages,
            )
            if n >= 0:
                return int(n)
            if n == -2:
                raise RecordError("a θ_A weight is not a whole number; it cannot be encoded as recorded")
            self.messages = Messages.empty(self.messages.buf.size * 4, self.messages.topic.size * 4)
        raise RecordError("the swarm trial's messages did not fit the buffer")


def run_swarm(
    arm: Arm,
    sc: SwarmScenario,
    grid: GridMap,
    writer: EpisodeWriter,
    world_rng: np.random.Generator,
    agent_rngs: list[np.random.Generator],
    resources: Resources,
    viz: FoxgloveTopics | None,
    swarm: VirtualAgents | None,
) -> EpisodeSummary:
    """Run a swarm trial compiled and write its messages; return its summary."""
    n_virtual = len(swarm.sources) if swarm is not None else 0
    kit = resources.built(
        (arm.scenario_sha256, grid.sha256, "swarm-kit", n_virtual), lambda: SwarmKit(sc, grid, n_virtual)
    )
    kit.run([world_rng, *agent_rngs], swarm, viz is not None)
    n_messages = kit.encode(swarm)
    out = kit.messages
    if viz is None:
        writer.write_encoded_many(
            TOPIC_NAMES, out.topic[:n_messages], out.step[:n_messages], out.buf, out.end[:n_messages]
        )
    else:  # the Foxglove topics of a step go between its events and its /step message
        data, start = out.buf, 0
        ends, topics, steps = out.end[:n_messages].tolist(), out.topic[:n_messages].tolist(), out.step
        for m in range(n_messages):
            end, topic, t = ends[m], topics[m], int(steps[m])
            if topic == TOPIC_STEP:
                _foxglove_step(viz, kit, t, swarm)
            writer.write_encoded(TOPIC_NAMES[topic], data[start:end].tobytes(), t)
            if topic == TOPIC_STEP:
                writer.end_step()
            start = end
    robots = kit.world.robots
    final = [(int(r[R_X]), int(r[R_Y]), bool(r[R_HAS_FOOD]), int(r[R_BATTERY])) for r in robots]
    events = kit.events.events()
    steps = kit.steps
    return summarize_arrays(
        kit.ids.tolist(), steps[:, :, S_X], steps[:, :, S_Y], steps[:, :, S_REWARD], events, final, kit.home
    )


def _foxglove_step(viz: FoxgloveTopics, kit: SwarmKit, t: int, swarm: VirtualAgents | None) -> None:
    """The Foxglove topics of step t (the food and the agents at its start)."""
    snap = kit.log.snapshots[t]
    food = {(int(x), int(y)): int(snap[x, y]) for x, y in np.argwhere(snap).tolist()}
    agents = [
        AgentStep(
            id=k,
            x=int(row[S_X]),
            y=int(row[S_Y]),
            has_food=bool(row[S_HAS_FOOD]),
            battery=int(row[S_BATTERY]),
            heading=int(row[S_HEADING]),
            task=TASK_CODES[int(row[S_TASK])],
            action=int(row[S_ACTION]),
            reward=int(row[S_REWARD]),
            personality=int(row[S_PERSONALITY]),
            memory=SharedMemory(*(int(v) for v in row[STEP_MEMORY : STEP_MEMORY + 5])),
        )
        for k, row in enumerate(kit.steps[t])
    ]
    if swarm is not None:
        agents += list(swarm.frame(t)[1])
    viz.step(t, food, agents)
