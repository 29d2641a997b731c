"""Ambiguity Trial and Error: the swarm search FSM (personalities 13–18; docs/models.md, “AT&E search FSM”).

The robot does not know the map. It searches with a stochastic goal drawn from the θ_G map (grab
success weighting around remembered successes and failures), approaches visible food from the
direction θ_A, and keeps only its most recent experience: its last success and failure cells and
its last approach direction, which other robots can read. Two mission progress monitors (MPM)
resample θ: after five empty search goals the robot forgets its own last success and failure, and
after a failed grab it forgets θ_A. With local interactions (personalities 16–18, ``listen``) it
takes, from robots of its own personality that are carrying food, a snapshot of their memory, one
per robot per trip home, and lets those memories shape θ_G and θ_A too.

Behaviour follows the code at HEAD, which produced the published numbers, where it differs from
Alg. 4.6–4.9 of the dissertation:

* θ_G: the factor around a memory cell is ``|d − 1| + 1`` (peak on the ring around a success, not
  on it); memory cells with a coordinate 0 count as unset; the search weight is further divided by
  the distance to the robot and is 0 within the perception range; the approach decision compares
  un-normalised values (option ``theta_g = "dissertation"`` uses the factor ``d + 1``) — see
  :mod:`policies.swarm.theta`;
* search MPM: after ≥ 5 empty goals the robot clears its **own** last success and failure
  (option ``search_mpm = "communicated"``: after > 5, clear what it heard instead);
* listening: one-way, same personality, only from robots carrying food, first snapshot per trip
  home (option ``listen_rule = "any"``: every neighbour of the same personality, refreshed at
  every encounter);
* θ_A is resampled after a failure and kept after a success; values 1..8;
* approach never re-checks that the target still exists; no battery check while approaching or
  returning to the start cell;
* era options: ``after_drop = "search"`` (before 2022-10-04: back to SEARCH, not to the start
  cell) and ``reached_latch = False`` (before 2022-10-06).

The rules are compiled (:mod:`policies.jit`) and work on the arrays of
:class:`policies.swarm.state.SwarmState`, so a whole swarm trial runs as one compiled loop;
:class:`policies.swarm.robot.ATESearch` runs them for one robot from Python. One decision
(:func:`act`) first listens, then runs the FSM's states until one emits an action: a state that
changes the task without acting hands over to the next state in the same step. The rules take
their arrays as a few named records — the robots (:class:`~policies.swarm.state.ATEArrays`), what
one robot sees (:class:`~policies.swarm.observation.Sight`), the draw streams
(:class:`~policies.draws.Draws`), the note log and the scratch rows (:class:`Scratch`).
"""

from __future__ import annotations

from enum import Enum, unique
from typing import NamedTuple

import numpy as np

from ..actions import DX, DY, Action
from ..draws import Draws, next_double, next_index
from ..geometry import chebyshev, move_toward
from ..jit import njit
from .avoidance import avoid_move, blocked_of_block, blocked_of_entries, draw_direction, leaky
from .notes import (
    APPROACH_MPM,
    APPROACH_SAMPLED,
    GOAL_SAMPLED,
    HEARD,
    N_A,
    N_AGENT,
    N_B,
    N_KIND,
    N_MEMORY,
    N_STEP,
    SEARCH_MPM,
    NoteLog,
)
from .observation import (
    E_DX,
    E_DY,
    E_HAS_FOOD,
    E_ID,
    E_KIND,
    E_MEMORY,
    E_PERSONALITY,
    E_VIRTUAL,
    K_FOOD,
    K_OBSTACLE,
    K_ROBOT,
    Sight,
)
from .state import (
    C_AFTER_DROP,
    C_AVOIDANCE,
    C_BATTERY,
    C_FOOTPRINT,
    C_HEIGHT,
    C_HOME_X,
    C_HOME_Y,
    C_INIT_X,
    C_INIT_Y,
    C_LATCH,
    C_LISTEN,
    C_LISTEN_RULE,
    C_PERSONALITY,
    C_RANGE,
    C_SEARCH_MPM,
    C_THETA_G,
    C_WIDTH,
    S_CELL_X,
    S_CELL_Y,
    S_FAILED_N,
    S_FAILED_SEARCHES,
    S_G_HEARD,
    S_G_VALID,
    S_GOAL_X,
    S_GOAL_Y,
    S_HAS_GOAL,
    S_HAS_TARGET,
    S_HEARD_N,
    S_LOCAL,
    S_MEMORY,
    S_REACHED,
    S_TARGET_X,
    S_TARGET_Y,
    S_TASK,
    T_APPROACH,
    T_CONFIRM_COLLECT,
    T_GO_HOME,
    T_GO_TO_INIT,
    T_SEARCH,
    ATEArrays,
)
from .theta import apply_memory, draw_goal, theta_g_map, visible_versus_elsewhere

__all__ = ["EXHAUSTED", "LOG_FULL", "STUCK", "Scratch", "SwarmTask", "act", "log_note"]


@unique
class SwarmTask(Enum):
    SEARCH = "SEARCH"
    APPROACH = "APPROACH"
    CONFIRM_COLLECT = "CONFIRM_COLLECT"
    GO_HOME = "GO_HOME"
    GO_TO_INIT = "GO_TO_INIT"


#: What :func:`act` returns instead of an action when it cannot decide: a draw stream ran out
#: (draw more words and run again), the FSM did not emit an action in 64 state changes, the note
#: log is full.
EXHAUSTED, STUCK, LOG_FULL = -1, -2, -3
_CONTINUE = -10  # a state handed over to the next one without acting

_GRAB, _DROP, _STAY = int(Action.GRAB), int(Action.DROP), int(Action.STAY)


class Scratch(NamedTuple):
    """Rows a decision writes into and forgets: the food cells in sight (``visible``, k × 2) and the
    blocked directions (``blocked``)."""

    visible: np.ndarray
    blocked: np.ndarray

    @classmethod
    def empty(cls, rows: int) -> Scratch:
        """Room for ``rows`` perception entries."""
        return cls(np.zeros((rows, 2), dtype=np.int64), np.zeros(rows + 64, dtype=np.int64))


@njit
def log_note(notes: NoteLog, kind: int, step: int, agent: int, a: int, b: int) -> int:
    """Append a note row; return its index (``-1`` when the log is full)."""
    rows, count = notes.rows, notes.used
    k = count[0]
    if k >= rows.shape[0]:
        return -1
    rows[k, N_KIND], rows[k, N_STEP], rows[k, N_AGENT], rows[k, N_A], rows[k, N_B] = kind, step, agent, a, b
    count[0] = k + 1
    return k


@njit
def _ensure_g(i: int, ate: ATEArrays) -> None:
    """Bring robot i's θ_G map up to date: recompute it if its own memory or a memory heard changed
    since, or apply the memories heard since on top (the same operations in the same order)."""
    st, g = ate.state[i], ate.g
    dissertation = ate.config[i, C_THETA_G] == 1
    listening = st[S_LOCAL] != 0
    heard = st[S_HEARD_N] if listening else 0
    if not st[S_G_VALID]:
        theta_g_map(g[i], st[S_MEMORY : S_MEMORY + 5], ate.heard_memory[i], heard, listening, dissertation)
    elif st[S_G_HEARD] < heard:
        for k in range(st[S_G_HEARD], heard):
            apply_memory(g[i], ate.heard_memory[i, k], dissertation)
    else:
        return
    st[S_G_VALID], st[S_G_HEARD] = 1, heard
    ate.g_top[i] = np.max(g[i])


@njit
def _fail_food(i: int, x: int, y: int, ate: ATEArrays) -> None:
    """Remember (x, y) as food this robot failed at (until it next goes home)."""
    cell = x * ate.config[i, C_HEIGHT] + y
    if not ate.failed_mask[i, cell]:
        ate.failed_mask[i, cell] = 1
        ate.failed[i, ate.state[i, S_FAILED_N]] = cell
        ate.state[i, S_FAILED_N] += 1


@njit
def _visible_food(i: int, x: int, y: int, sight: Sight, exclude_robots: bool, ate: ATEArrays, out: np.ndarray) -> int:
    """The food cells in sight, in submap order, without failed ones (and, if ``exclude_robots``,
    without those under a robot); written to ``out``, their number returned."""
    entries, n = sight.entries, sight.n
    height = ate.config[i, C_HEIGHT]
    count = 0
    for k in range(n):
        if entries[k, E_KIND] != K_FOOD:
            continue
        dx, dy = entries[k, E_DX], entries[k, E_DY]
        cx, cy = x + dx, y + dy
        if ate.failed_mask[i, cx * height + cy]:
            continue
        if exclude_robots:
            under_robot = False
            for j in range(n):
                if entries[j, E_KIND] == K_ROBOT and entries[j, E_DX] == dx and entries[j, E_DY] == dy:
                    under_robot = True
                    break
            if under_robot:
                continue
        out[count, 0], out[count, 1] = cx, cy
        count += 1
    return count


@njit
def _obstacle_at(sight: Sight, dx: int, dy: int) -> bool:
    entries = sight.entries
    for k in range(sight.n):
        if entries[k, E_KIND] == K_OBSTACLE and entries[k, E_DX] == dx and entries[k, E_DY] == dy:
            return True
    return False


@njit
def _move(
    i: int, x: int, y: int, gx: int, gy: int, sight: Sight, ate: ATEArrays, scratch: Scratch, draws: Draws, stream: int
) -> int:
    """Move-to-goal toward (gx, gy) with obstacle avoidance."""
    count = blocked_of_entries(sight.entries, sight.n, scratch.blocked, 0)
    return avoid_move(move_toward(x, y, gx, gy), scratch.blocked, count, ate.config[i, C_AVOIDANCE], draws, stream)


@njit
def _move_around(
    i: int,
    x: int,
    y: int,
    goal: tuple[int, int],
    sight: Sight,
    ate: ATEArrays,
    scratch: Scratch,
    draws: Draws,
    stream: int,
    block: tuple[int, int, int],
) -> int:
    """:func:`_move` toward ``goal`` with the cells within ``block[0]`` (when ≥ 0) of the offset
    (``block[1]``, ``block[2]``) counted as obstacles too."""
    count = blocked_of_entries(sight.entries, sight.n, scratch.blocked, 0)
    if block[0] >= 0:
        count = blocked_of_block(block[1], block[2], block[0], scratch.blocked, count)
    action = move_toward(x, y, goal[0], goal[1])
    return avoid_move(action, scratch.blocked, count, ate.config[i, C_AVOIDANCE], draws, stream)


@njit
def _listen(i: int, sight: Sight, step: int, ate: ATEArrays, notes: NoteLog) -> int:
    """Take snapshots of neighbours' memories (the listening rule); 0, or LOG_FULL."""
    entries = sight.entries
    st, heard_ids = ate.state[i], ate.heard_ids
    me = ate.config[i, C_PERSONALITY]
    refresh = ate.config[i, C_LISTEN_RULE] == 1
    for k in range(sight.n):
        if entries[k, E_KIND] != K_ROBOT:
            continue
        if entries[k, E_PERSONALITY] != me or (not refresh and not entries[k, E_HAS_FOOD]):
            continue
        if not st[S_LOCAL]:
            st[S_LOCAL] = 1
            if st[S_HEARD_N]:
                st[S_G_VALID] = 0
        speaker = entries[k, E_ID]
        j = -1
        for h in range(st[S_HEARD_N]):
            if heard_ids[i, h] == speaker:
                j = h
                break
        if refresh or j < 0:
            if j < 0:  # a new speaker: its memory goes on top of the map
                j = st[S_HEARD_N]
                if j >= heard_ids.shape[1]:
                    return LOG_FULL
                heard_ids[i, j] = speaker
                st[S_HEARD_N] = j + 1
            elif j < st[S_G_HEARD]:  # a memory already in the map changed
                st[S_G_VALID] = 0
            ate.heard_memory[i, j, :] = entries[k, E_MEMORY : E_MEMORY + 5]
            row = log_note(notes, HEARD, step, i, speaker, entries[k, E_VIRTUAL])
            if row < 0:
                return LOG_FULL
            notes.rows[row, N_MEMORY : N_MEMORY + 5] = entries[k, E_MEMORY : E_MEMORY + 5]
    return 0


@njit
def _search(
    i: int,
    x: int,
    y: int,
    battery: int,
    sight: Sight,
    step: int,
    ate: ATEArrays,
    draws: Draws,
    stream: int,
    notes: NoteLog,
    scratch: Scratch,
) -> int:
    """SEARCH: go home below half battery; approach visible food when θ_G rates it at least as high
    as anything out of sight; else walk to a search goal drawn from θ_G, counting goals reached
    empty (the search MPM after five)."""
    config, st = ate.config, ate.state[i]
    height = config[i, C_HEIGHT]
    pr = config[i, C_RANGE]
    st[S_REACHED] = 0
    st[S_HAS_TARGET] = 0
    if battery < config[i, C_BATTERY] // 2:
        st[S_FAILED_SEARCHES] = 0
        st[S_TASK] = T_GO_HOME
        return _CONTINUE
    visible = scratch.visible
    n_visible = _visible_food(i, x, y, sight, False, ate, visible)
    if n_visible:
        _ensure_g(i, ate)
        if visible_versus_elsewhere(ate.g[i], ate.g_top[i], visible, n_visible, x, y, pr):
            st[S_FAILED_SEARCHES] = 0
            st[S_TASK] = T_APPROACH
            return _CONTINUE
    if not st[S_HAS_GOAL]:
        _ensure_g(i, ate)
        cell = draw_goal(ate.g[i], x, y, pr, draws, stream)
        if cell < 0:
            return EXHAUSTED
        st[S_HAS_GOAL], st[S_GOAL_X], st[S_GOAL_Y] = 1, cell // height, cell % height
        if log_note(notes, GOAL_SAMPLED, step, i, st[S_GOAL_X], st[S_GOAL_Y]) < 0:
            return LOG_FULL
        # The original re-enters SEARCH here; nothing has changed, so it would move toward the new
        # goal, which lies outside the perception range and so is never the robot's cell.
        return _move(i, x, y, st[S_GOAL_X], st[S_GOAL_Y], sight, ate, scratch, draws, stream)
    if x == st[S_GOAL_X] and y == st[S_GOAL_Y]:
        st[S_HAS_GOAL] = 0
        st[S_FAILED_SEARCHES] += 1
        own = config[i, C_SEARCH_MPM] == 0
        if (st[S_FAILED_SEARCHES] >= 5) if own else (st[S_FAILED_SEARCHES] > 5):
            if log_note(notes, SEARCH_MPM, step, i, st[S_FAILED_SEARCHES], 0) < 0:
                return LOG_FULL
            st[S_FAILED_SEARCHES] = 0
            if own:
                st[S_MEMORY : S_MEMORY + 4] = -1
            else:
                st[S_HEARD_N] = 0
                st[S_LOCAL] = 0
            st[S_G_VALID] = 0
        return _CONTINUE
    return _move(i, x, y, st[S_GOAL_X], st[S_GOAL_Y], sight, ate, scratch, draws, stream)


@njit
def _draw_approach(i: int, step: int, ate: ATEArrays, draws: Draws, stream: int, notes: NoteLog) -> int:
    """Draw θ_A over directions 1..8, each weighted 1 plus the times it was heard (while listening);
    0, or EXHAUSTED / LOG_FULL."""
    st = ate.state[i]
    weights = np.ones(8)
    if st[S_LOCAL]:
        for h in range(st[S_HEARD_N]):
            d = ate.heard_memory[i, h, 4]
            if 1 <= d <= 8:
                weights[d - 1] += 1.0
    total = 0.0
    for w in weights:
        total += w
    u = next_double(draws, stream)
    if u < 0.0:
        return EXHAUSTED
    u *= total
    acc, direction = 0.0, 8
    for j in range(8):
        acc += weights[j]
        if u < acc:
            direction = j + 1
            break
    st[S_MEMORY + 4] = direction
    row = log_note(notes, APPROACH_SAMPLED, step, i, direction, 0)
    if row < 0:
        return LOG_FULL
    notes.weights[row, :] = weights
    return 0


@njit
def _pick_target(
    i: int,
    x: int,
    y: int,
    sight: Sight,
    step: int,
    ate: ATEArrays,
    draws: Draws,
    stream: int,
    notes: NoteLog,
    scratch: Scratch,
) -> int:
    """APPROACH without a target: pick a visible food (not under a robot) and the cell one
    footprint from it in direction θ_A (drawn when unset); an approach cell off the map fails the
    food. With no food in sight, back to SEARCH with a random step."""
    config, st = ate.config, ate.state[i]
    height = config[i, C_HEIGHT]
    footprint = config[i, C_FOOTPRINT]
    visible = scratch.visible
    n_visible = _visible_food(i, x, y, sight, True, ate, visible)
    if n_visible == 0:
        st[S_TASK] = T_SEARCH
        count = blocked_of_entries(sight.entries, sight.n, scratch.blocked, 0)
        return draw_direction(leaky(scratch.blocked, count), draws, stream)
    if st[S_MEMORY + 4] < 0:
        drawn = _draw_approach(i, step, ate, draws, stream, notes)
        if drawn < 0:
            return drawn
    k = next_index(draws, stream, n_visible)
    if k < 0:
        return EXHAUSTED
    tx, ty = visible[k, 0], visible[k, 1]
    d = st[S_MEMORY + 4]
    cx, cy = tx + footprint * DX[d], ty + footprint * DY[d]
    if not (0 <= cx < config[i, C_WIDTH] and 0 <= cy < height):
        _fail_food(i, tx, ty, ate)
        st[S_MEMORY + 4] = -1
        st[S_TASK] = T_SEARCH
        return _CONTINUE
    st[S_HAS_TARGET], st[S_TARGET_X], st[S_TARGET_Y], st[S_CELL_X], st[S_CELL_Y] = 1, tx, ty, cx, cy
    return _CONTINUE


@njit
def _approach(
    i: int,
    x: int,
    y: int,
    sight: Sight,
    step: int,
    ate: ATEArrays,
    draws: Draws,
    stream: int,
    notes: NoteLog,
    scratch: Scratch,
) -> int:
    """APPROACH: pick a target (:func:`_pick_target`); walk to its approach cell, then onto the
    food and GRAB. An obstacle on the way fails the food."""
    config, st = ate.config, ate.state[i]
    st[S_HAS_GOAL] = 0
    st[S_FAILED_SEARCHES] = 0
    if not st[S_HAS_TARGET]:
        return _pick_target(i, x, y, sight, step, ate, draws, stream, notes, scratch)
    tx, ty, cx, cy = st[S_TARGET_X], st[S_TARGET_Y], st[S_CELL_X], st[S_CELL_Y]
    at_cell = x == cx and y == cy
    at_target = x == tx and y == ty
    latch = config[i, C_LATCH] != 0
    if at_cell and not st[S_REACHED] and latch:
        st[S_REACHED] = 1
        return _CONTINUE
    if (st[S_REACHED] or (not latch and at_cell)) and not at_target:
        if _obstacle_at(sight, tx - x, ty - y):
            _fail_food(i, tx, ty, ate)
            st[S_HAS_TARGET] = 0
            st[S_TASK] = T_SEARCH
            return _CONTINUE
        return _move(i, x, y, tx, ty, sight, ate, scratch, draws, stream)
    if at_target:
        st[S_HAS_TARGET] = 0
        st[S_TASK] = T_CONFIRM_COLLECT
        return _GRAB
    if _obstacle_at(sight, cx - x, cy - y):
        _fail_food(i, tx, ty, ate)
        st[S_HAS_TARGET] = 0
        st[S_TASK] = T_SEARCH
        return _CONTINUE
    block = (config[i, C_FOOTPRINT] - 1, tx - x, ty - y)
    return _move_around(i, x, y, (cx, cy), sight, ate, scratch, draws, stream, block)


@njit
def _confirm(i: int, x: int, y: int, has_food: bool, step: int, ate: ATEArrays, notes: NoteLog) -> int:
    """CONFIRM_COLLECT: a success records the cell (forgetting a failure within range) and goes
    home; a failure records the cell, forgets θ_A (the approach MPM) and a success within range,
    and searches again."""
    st = ate.state[i]
    pr = ate.config[i, C_RANGE]
    st[S_HAS_GOAL] = 0
    st[S_HAS_TARGET] = 0
    st[S_REACHED] = 0
    m = st[S_MEMORY : S_MEMORY + 5]
    st[S_G_VALID] = 0
    if has_food:
        m[0], m[1] = x, y
        if chebyshev(m[0], m[1], m[2], m[3]) <= pr:
            m[2], m[3] = -1, -1
        st[S_TASK] = T_GO_HOME
        return _CONTINUE
    if log_note(notes, APPROACH_MPM, step, i, x, y) < 0:
        return LOG_FULL
    m[4], m[2], m[3] = -1, x, y
    if chebyshev(m[0], m[1], m[2], m[3]) <= pr:
        m[0], m[1] = -1, -1
    _fail_food(i, x, y, ate)
    st[S_TASK] = T_SEARCH
    return _CONTINUE


@njit
def _go_home(
    i: int, x: int, y: int, has_food: bool, sight: Sight, ate: ATEArrays, scratch: Scratch, draws: Draws, stream: int
) -> int:
    """GO_HOME: forget goal, target, failed food and everything heard; at home DROP (or STAY) and
    go back to the start cell (or search: ``after_drop = "search"``); else walk home."""
    config, st = ate.config, ate.state[i]
    st[S_HAS_GOAL] = 0
    st[S_HAS_TARGET] = 0
    st[S_REACHED] = 0
    for k in range(st[S_FAILED_N]):
        ate.failed_mask[i, ate.failed[i, k]] = 0
    st[S_FAILED_N] = 0
    if st[S_LOCAL] or st[S_HEARD_N]:
        st[S_LOCAL] = 0
        st[S_HEARD_N] = 0
        st[S_G_VALID] = 0
    if ate.home_x[x] and ate.home_y[y]:
        st[S_TASK] = T_GO_TO_INIT if config[i, C_AFTER_DROP] == 0 else T_SEARCH
        return _DROP if has_food else _STAY
    return _move(i, x, y, config[i, C_HOME_X], config[i, C_HOME_Y], sight, ate, scratch, draws, stream)


@njit
def _go_to_init(
    i: int, x: int, y: int, sight: Sight, ate: ATEArrays, scratch: Scratch, draws: Draws, stream: int
) -> int:
    """GO_TO_INIT: walk back to the start cell, then search."""
    config = ate.config
    if x == config[i, C_INIT_X] and y == config[i, C_INIT_Y]:
        ate.state[i, S_TASK] = T_SEARCH
        return _CONTINUE
    return _move(i, x, y, config[i, C_INIT_X], config[i, C_INIT_Y], sight, ate, scratch, draws, stream)


@njit
def act(
    i: int,
    x: int,
    y: int,
    has_food: bool,
    battery: int,
    sight: Sight,
    step: int,
    ate: ATEArrays,
    draws: Draws,
    stream: int,
    notes: NoteLog,
    scratch: Scratch,
) -> tuple[int, int]:
    """Robot i's decision for the observation (x, y, has_food, battery, what it sees) at ``step``:
    ``(action, task code it was emitted from)``, or a negative code (:data:`EXHAUSTED`,
    :data:`STUCK`, :data:`LOG_FULL`) as the action. Draws come from stream ``stream``; notes go to
    the log."""
    if ate.config[i, C_LISTEN]:
        if _listen(i, sight, step, ate, notes) < 0:
            return LOG_FULL, ate.state[i, S_TASK]
    for _ in range(64):
        task = ate.state[i, S_TASK]
        if task == T_SEARCH:
            out = _search(i, x, y, battery, sight, step, ate, draws, stream, notes, scratch)
        elif task == T_APPROACH:
            out = _approach(i, x, y, sight, step, ate, draws, stream, notes, scratch)
        elif task == T_CONFIRM_COLLECT:
            out = _confirm(i, x, y, has_food, step, ate, notes)
        elif task == T_GO_HOME:
            out = _go_home(i, x, y, has_food, sight, ate, scratch, draws, stream)
        else:
            out = _go_to_init(i, x, y, sight, ate, scratch, draws, stream)
        if out != _CONTINUE:
            return out, task
    return STUCK, ate.state[i, S_TASK]
