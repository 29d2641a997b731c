"""The full-map trial of a table robot compiled: the MDP robot or the multi-model MDP robot alone
on its map, a whole trial in one call.

Each step the robot's state is encoded as its MDP does (:meth:`policies.fullmap.FullMapMDP.index`),
it decides (:func:`policies.fullmap.compiled.decide`: the policy lookup, or the BUM update and the
vote) and the world applies the action (:func:`record.worlds.fullmap.apply_compiled`, the grab
draws from the world's generator as :class:`~record.worlds.fullmap.FullMapWorld` draws them). The
loop keeps every step's row, vote, weights and scores as arrays; the episode's messages are then
encoded from them by compiled code (:mod:`record.episode.compiled.fullmap_json`, msgspec writing
only the floats) and written in one pass, in the order the step-by-step loop
(:func:`record.run.loops.fullmap.run_fullmap`) writes them — each step's ``/arbitration``, its
``/events``, its ``/step`` — so the file is the same bytes. That loop stays the one for every
other case (several robots, the FSM and UCT robots, an external decision-maker, the Foxglove
topics, a writer that closes a chunk every step).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from policies import Action, HomeArea, njit
from policies.fullmap.compiled import METHODS, TableRobot, decide

from ...config.maps import GridMap
from ...config.scenario import FullMapScenario
from ...episode.compiled.fullmap_json import STEP_ACTION as _ACTION
from ...episode.compiled.fullmap_json import STEP_BATTERY as _BATTERY
from ...episode.compiled.fullmap_json import STEP_HAS_FOOD as _HAS_FOOD
from ...episode.compiled.fullmap_json import STEP_REWARD as _REWARD
from ...episode.compiled.fullmap_json import STEP_X as _X
from ...episode.compiled.fullmap_json import STEP_Y as _Y
from ...episode.compiled.fullmap_json import (
    TOPICS,
    arbitration_head,
    encode_table_trial,
    float_text,
    swarm_events,
)
from ...episode.compiled.swarm_json import Messages
from ...episode.schema import (
    BatteryDiedEvent,
    DeliveryEvent,
    EpisodeSummary,
    Event,
    GrabEvent,
)
from ...episode.summary import summarize_arrays
from ...episode.writer import EpisodeWriter
from ...worlds.fullmap import (
    E_DELIVERY,
    E_DIED,
    R_BATTERY,
    R_HAS_FOOD,
    R_MASK,
    R_X,
    R_Y,
    FullMapRules,
    apply_compiled,
)

__all__ = ["TableTrial", "run_table_trial"]

_NUM_ACTIONS = len(Action)
_NOTHING = np.zeros(0, dtype=np.uint8)  # no text: no /arbitration, no floats


class TableTrial:
    """What a table robot's trials on one map share: the rules as arrays, the robot's tables."""

    def __init__(self, sc: FullMapScenario, grid: GridMap, rules: FullMapRules, robot: TableRobot) -> None:
        self.sc, self.grid, self.rules, self.robot = sc, grid, rules, robot
        self.num_masks = 1 << len(grid.food)
        states = grid.width * grid.height * 2 * sc.battery_size * self.num_masks
        if robot.num_states != states:  # the compiled trial indexes the tables unchecked
            raise ValueError(f"the robot's tables hold {robot.num_states} states, the map {grid.name} has {states}")
        self.home = HomeArea(grid.home)
        self.head = arbitration_head(METHODS[robot.method], list(robot.names)) if robot.method > 0 else _NOTHING

    def encode(
        self, rows: np.ndarray, votes: np.ndarray, weights: np.ndarray, scores: np.ndarray, log: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """A trial's messages as :meth:`~record.episode.writer.EpisodeWriter.write_encoded_many` takes
        them (topic codes into :data:`~record.episode.compiled.fullmap_json.TOPICS`, steps, bytes, ends)."""
        steps = rows.shape[0]
        if self.robot.method == 0:
            votes, floats = votes[:, :0], _NOTHING
        else:
            floats = float_text(np.concatenate((weights, scores), axis=1))
        events = swarm_events(log, E_DIED, E_DELIVERY)
        count = (2 if votes.shape[1] else 1) * steps + events.shape[0]
        size = floats.shape[0] + steps * (1024 + self.head.shape[0] + 48 * votes.shape[1])
        while True:
            out = Messages.empty(size, count)
            m = encode_table_trial(rows, self.sc.heading, votes, floats, self.head, events, out)
            if m >= 0:
                return out.topic[:m], out.step[:m], out.buf, out.end[:m]
            size *= 2


@njit
def _trial(
    rules: FullMapRules,
    start: np.ndarray,
    steps: int,
    num_masks: int,
    method: int,
    tables: tuple[Sequence[np.ndarray], ...],
    rng: np.random.Generator,
    rows: np.ndarray,
    votes: np.ndarray,
    weights: np.ndarray,
    scores: np.ndarray,
    events: np.ndarray,
) -> int:
    """One trial; ``start`` (the robot's state row) ends as the final state; returns the number
    of events logged."""
    height, battery_size = rules.sizes[1], rules.sizes[2]
    robot = start
    k = votes.shape[1]
    w = np.full(k, 1.0 / k)
    s_prev, a_prev, n_events = -1, 0, 0
    for t in range(steps):
        x, y, has_food, battery = robot[R_X], robot[R_Y], robot[R_HAS_FOOD], robot[R_BATTERY]
        s = (((x * height + y) * 2 + has_food) * battery_size + battery) * num_masks + robot[R_MASK]
        if s_prev < 0:
            s_prev = s  # the initial state is the stored previous state
        action = decide(method, tables, s_prev, a_prev, s, w, votes[t], scores[t])
        weights[t] = w
        s_prev, a_prev = s, action
        reward, n_events = apply_compiled(rules, robot, 0, action, t, rng, events, n_events)
        row = rows[t]
        row[_X], row[_Y], row[_HAS_FOOD], row[_BATTERY], row[_ACTION], row[_REWARD] = (
            x,
            y,
            has_food,
            battery,
            action,
            reward,
        )
    return n_events


def run_table_trial(kit: TableTrial, writer: EpisodeWriter, world_rng: np.random.Generator) -> EpisodeSummary:
    """A trial of the kit's robot, its messages written; returns its summary."""
    sc, grid, robot = kit.sc, kit.grid, kit.robot
    steps = sc.steps
    x0, y0 = grid.robots[0]
    state = np.array([x0, y0, 0, sc.battery_size - 1, sc.heading, kit.num_masks - 1], dtype=np.int64)
    k = len(robot.pi)
    rows = np.zeros((steps, 6), dtype=np.int64)
    votes = np.zeros((steps, k), dtype=np.int64)
    weights = np.zeros((steps, k))
    scores = np.zeros((steps, _NUM_ACTIONS))
    log = np.zeros((steps, 7), dtype=np.int64)  # one robot: at most one event a step
    n_events = _trial(
        kit.rules, state, steps, kit.num_masks, robot.method, robot.tables, world_rng, rows, votes, weights, scores, log
    )
    events = [_event(e) for e in log[:n_events].tolist()]
    writer.write_encoded_many(TOPICS, *kit.encode(rows, votes, weights, scores, log[:n_events]))
    final = [(int(state[R_X]), int(state[R_Y]), bool(state[R_HAS_FOOD]), int(state[R_BATTERY]))]
    return summarize_arrays(
        [0], rows[:, _X : _X + 1], rows[:, _Y : _Y + 1], rows[:, _REWARD : _REWARD + 1], events, final, kit.home
    )


def _event(row: list[int]) -> Event:
    step, kind, agent, x, y, success, heading = row
    if kind == E_DIED:
        return BatteryDiedEvent(step=step, agent=agent, x=x, y=y)
    if kind == E_DELIVERY:
        return DeliveryEvent(step=step, agent=agent, x=x, y=y)
    return GrabEvent(
        step=step, agent=agent, x=x, y=y, success=bool(success), food_heading=heading if heading >= 0 else None
    )
