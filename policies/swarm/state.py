"""The AT&E state of a swarm's robots, in arrays the compiled rules read and write (one row per robot).

What the robot knows and the switches of its FSM are the rows of ``config`` (columns ``C_…``);
what it is doing and remembers, the rows of ``state`` (columns ``S_…``): its task, search goal,
failed-goal counter, target and approach cell, the approach latch, whether it listens to what it
heard, and its own shared memory. Beside them: the memories heard (speaker ids in the order first
heard, and their memories), the failed-food cells, and each robot's θ_G map with its largest value
(recomputed only when what it depends on — the memories — changes; a new memory heard is applied
on top of the map).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from .knowledge import ATEOptions, SwarmKnowledge

__all__ = ["N_CONFIG", "N_STATE", "TASK_NAMES", "ATEArrays", "SwarmState"]

# config columns: knowledge, then switches
C_WIDTH, C_HEIGHT, C_HOME_X, C_HOME_Y, C_INIT_X, C_INIT_Y, C_RANGE, C_BATTERY, C_PERSONALITY, C_FOOTPRINT = range(10)
C_LISTEN, C_THETA_G, C_SEARCH_MPM, C_LISTEN_RULE, C_AFTER_DROP, C_LATCH, C_AVOIDANCE = range(10, 17)
N_CONFIG = 17

# task codes (SwarmTask in this order)
T_SEARCH, T_APPROACH, T_CONFIRM_COLLECT, T_GO_HOME, T_GO_TO_INIT = range(5)
TASK_NAMES = ("SEARCH", "APPROACH", "CONFIRM_COLLECT", "GO_HOME", "GO_TO_INIT")

# state columns
S_TASK, S_HAS_GOAL, S_GOAL_X, S_GOAL_Y, S_FAILED_SEARCHES = range(5)
S_HAS_TARGET, S_TARGET_X, S_TARGET_Y, S_CELL_X, S_CELL_Y, S_REACHED, S_LOCAL = range(5, 12)
S_HEARD_N, S_FAILED_N, S_MEMORY, S_G_VALID, S_G_HEARD = 12, 13, 14, 19, 20
N_STATE = 21

_THETA_G = ("code", "dissertation")
_SEARCH_MPM = ("own", "communicated")
_LISTEN_RULE = ("carrying-first", "any")
_AFTER_DROP = ("go_to_init", "search")
_AVOIDANCE = ("original", "clean", "bug", "bug-fixed")


class ATEArrays(NamedTuple):
    """The arrays of a swarm's AT&E robots as one record, the way the compiled rules take them
    (:func:`policies.swarm.ate.act`): ``config`` and ``state`` (one row per robot, columns ``C_…``
    and ``S_…``), the speakers heard and their memories, the failed-food cells (list and mask), each
    robot's θ_G map and its largest value, and the "at home" test per coordinate."""

    config: np.ndarray
    state: np.ndarray
    heard_ids: np.ndarray
    heard_memory: np.ndarray
    failed: np.ndarray
    failed_mask: np.ndarray
    g: np.ndarray
    g_top: np.ndarray
    home_x: np.ndarray
    home_y: np.ndarray


class SwarmState:
    """The arrays of the AT&E robots of one swarm.

    Args:
        knowledge: each robot's knowledge (all of one map).
        options: each robot's switches.
        speakers: how many different robots one robot can hear (real and virtual together).
    """

    def __init__(self, knowledge: Sequence[SwarmKnowledge], options: Sequence[ATEOptions], speakers: int) -> None:
        n = len(knowledge)
        if n == 0 or len(options) != n:
            raise ValueError(f"{n} robots' knowledge but {len(options)} robots' options")
        width, height = knowledge[0].width, knowledge[0].height
        self.config = np.zeros((n, N_CONFIG), dtype=np.int64)
        for i, (k, o) in enumerate(zip(knowledge, options, strict=True)):
            if (k.width, k.height) != (width, height):
                raise ValueError("the robots of one swarm share one map")
            self.config[i] = (
                k.width,
                k.height,
                *k.home_pos,
                *k.init_pos,
                k.perception_range,
                k.battery_size,
                k.personality,
                k.footprint,
                o.listen,
                _THETA_G.index(o.theta_g),
                _SEARCH_MPM.index(o.search_mpm),
                _LISTEN_RULE.index(o.listen_rule),
                _AFTER_DROP.index(o.after_drop),
                o.reached_latch,
                _AVOIDANCE.index(o.avoidance),
            )
        self.home_x = np.zeros(width, dtype=np.uint8)
        self.home_y = np.zeros(height, dtype=np.uint8)
        home = knowledge[0].home
        for x in home.xs:
            self.home_x[x] = 1
        for y in home.ys:
            self.home_y[y] = 1
        self.state = np.zeros((n, N_STATE), dtype=np.int64)
        self.heard_ids = np.zeros((n, max(1, speakers)), dtype=np.int64)
        self.heard_memory = np.zeros((n, max(1, speakers), 5), dtype=np.int64)
        self.failed = np.zeros((n, width * height), dtype=np.int64)
        self.failed_mask = np.zeros((n, width * height), dtype=np.uint8)
        self.g = np.zeros((n, width, height), dtype=np.float64)
        self.g_top = np.zeros(n, dtype=np.float64)
        #: The same arrays as one record, for the compiled rules.
        self.packed = ATEArrays(
            self.config,
            self.state,
            self.heard_ids,
            self.heard_memory,
            self.failed,
            self.failed_mask,
            self.g,
            self.g_top,
            self.home_x,
            self.home_y,
        )
        self.reset()

    def reset(self) -> None:
        """Every robot in SEARCH with nothing remembered (the start of a trial)."""
        self.state[:] = 0
        self.state[:, S_MEMORY : S_MEMORY + 5] = -1
        self.failed_mask[:] = 0
