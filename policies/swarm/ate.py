"""Ambiguity Trial and Error: the swarm search FSM (personalities 13–18; spec ``foraging.md`` §3.5).

The robot does not know the map. It searches with a stochastic goal drawn from the θ_G map (grab
success weighting around remembered successes and failures), approaches visible food from the
direction θ_A, and keeps only its most recent experience: its last success and failure cells and
its last approach direction, which other robots can read. Two mission progress monitors (MPM)
resample θ: after five empty search goals the robot forgets its own last success and failure, and
after a failed grab it forgets θ_A. With local interactions (personalities 16–18, ``listen``) it
takes, from robots of its own personality that are carrying food, a snapshot of their memory, one
per robot per trip home, and lets those memories shape θ_G and θ_A too.

Behaviour follows the code at HEAD, which produced the published numbers, where it differs from
Alg. 4.6–4.9 of the dissertation (§9 B25–B30):

* θ_G: the factor around a memory cell is ``|d − 1| + 1`` (peak on the ring around a success, not
  on it); memory cells with a coordinate 0 count as unset; the search weight is further divided by
  the distance to the robot and is 0 within the perception range; the approach decision compares
  un-normalised values (option ``theta_g = "dissertation"`` uses the factor ``d + 1``);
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
"""

from __future__ import annotations

from enum import Enum, unique

import numpy as np
from msgspec.structs import replace

from ..actions import DELTAS, Action, chebyshev, move_toward
from ..decision import Decision
from .avoidance import avoid, blocked_directions, random_move
from .knowledge import ATEOptions, SwarmKnowledge
from .notes import ApproachMPM, ApproachSampled, GoalSampled, Heard, SearchMPM
from .observation import NO_MEMORY, Entry, EntryKind, PerceivedRobot, SharedMemory, SwarmObservation

__all__ = [
    "ATEOptions",
    "ApproachMPM",
    "ApproachSampled",
    "ATESearch",
    "GoalSampled",
    "Heard",
    "SearchMPM",
    "SwarmKnowledge",
    "SwarmTask",
]


@unique
class SwarmTask(Enum):
    SEARCH = "SEARCH"
    APPROACH = "APPROACH"
    CONFIRM_COLLECT = "CONFIRM_COLLECT"
    GO_HOME = "GO_HOME"
    GO_TO_INIT = "GO_TO_INIT"


class ATESearch:
    """The AT&E search FSM of one robot.

    Args:
        knowledge: the robot's static knowledge.
        options: behaviour switches (defaults: the code at HEAD, with local interactions).
    """

    def __init__(self, knowledge: SwarmKnowledge, options: ATEOptions | None = None) -> None:
        self.knowledge = knowledge
        self.options = options or ATEOptions()
        k = knowledge
        self._threshold = k.battery_size // 2
        xs, ys = np.meshgrid(np.arange(k.width), np.arange(k.height), indexing="ij")
        self._xs, self._ys = xs, ys  # [x, y] grids, flattened x-major like the original
        self._dist_cache: dict[tuple[int, int], np.ndarray] = {}
        self._factor_cache: dict[tuple[int, int], np.ndarray] = {}
        self._div_cache: dict[tuple[int, int], np.ndarray] = {}
        self._g_cache: dict[tuple, np.ndarray] = {}
        self._rng: np.random.Generator | None = None
        self.reset_state()

    # -- lifecycle -----------------------------------------------------------------------------
    def reset_state(self) -> None:
        self.task = SwarmTask.SEARCH
        self.memory = NO_MEMORY
        self.failed_food: list[tuple[int, int]] = []
        self.goal: tuple[int, int] | None = None
        self.failed_searches = 0
        self.target: tuple[int, int] | None = None
        self.approach_cell: tuple[int, int] | None = None
        self.reached = False
        self.use_local_influence = False
        self.heard: dict[int, SharedMemory] = {}

    def reset(self, *, rng: np.random.Generator) -> None:
        """Start a trial in SEARCH with empty memories; draws come from ``rng``."""
        self._rng = rng
        self.reset_state()

    # -- geometry helpers ----------------------------------------------------------------------
    def _dist(self, x: int, y: int) -> np.ndarray:
        d = self._dist_cache.get((x, y))
        if d is None:
            d = np.maximum(np.abs(self._xs - x), np.abs(self._ys - y)).astype(np.float64)
            self._dist_cache[(x, y)] = d
        return d

    def _factor(self, x: int, y: int) -> np.ndarray:
        f = self._factor_cache.get((x, y))
        if f is None:
            d = self._dist(x, y)
            f = np.abs(d - 1.0) + 1.0 if self.options.theta_g == "code" else d + 1.0
            self._factor_cache[(x, y)] = f
        return f

    def _inside(self, x: int, y: int) -> bool:
        return 0 <= x < self.knowledge.width and 0 <= y < self.knowledge.height

    # -- the decision ----------------------------------------------------------------------------
    def act(self, obs: SwarmObservation) -> Decision:
        if self._rng is None:
            raise RuntimeError("call reset(rng=...) before act()")
        notes: list = []
        if self.options.listen:
            self._listen(obs, notes)
        T = SwarmTask
        for _ in range(64):
            task = self.task
            if task is T.SEARCH:
                out = self._search(obs, notes)
            elif task is T.APPROACH:
                out = self._approach(obs, notes)
            elif task is T.CONFIRM_COLLECT:
                out = self._confirm(obs, notes)
            elif task is T.GO_HOME:
                out = self._go_home(obs)
            else:
                out = self._go_to_init(obs)
            if out is not None:
                return Decision(out, task.value, None, tuple(notes), self.memory)
        raise RuntimeError(f"the AT&E FSM did not emit an action (stuck in {self.task})")

    def _listen(self, obs: SwarmObservation, notes: list) -> None:
        me = self.knowledge.personality
        refresh = self.options.listen_rule == "any"
        for e in obs.entries:
            if e.kind is not EntryKind.ROBOT:
                continue
            r: PerceivedRobot = e.value  # type: ignore[assignment]
            if r.personality != me or (not refresh and not r.has_food):
                continue
            self.use_local_influence = True
            if refresh or r.id not in self.heard:
                self.heard[r.id] = r.memory
                notes.append(Heard(r.id, r.virtual, r.memory))

    def _move(self, obs: SwarmObservation, gx: int, gy: int, extra: tuple[Entry, ...] = ()) -> int:
        action = move_toward(obs.x, obs.y, gx, gy)
        blocked = blocked_directions(obs.entries + extra if extra else obs.entries)
        assert self._rng is not None
        return avoid(action, blocked, self._rng, mode=self.options.avoidance)

    def _visible_food(self, obs: SwarmObservation, *, exclude_robots: bool) -> list[tuple[int, int]]:
        robots = {(e.dx, e.dy) for e in obs.entries if e.kind is EntryKind.ROBOT} if exclude_robots else set()
        failed = self.failed_food
        out = []
        for e in obs.entries:
            if e.kind is EntryKind.FOOD:
                cell = (obs.x + e.dx, obs.y + e.dy)
                if cell not in failed and (e.dx, e.dy) not in robots:
                    out.append(cell)
        return out

    def _theta_g(self) -> np.ndarray:
        """The θ_G map g, un-normalised; it depends only on the memories, so it is cached."""
        key = (self.memory, tuple(self.heard.values()) if self.use_local_influence else None)
        g = self._g_cache.get(key)
        if g is not None:
            return g
        k = self.knowledge
        g = np.full((k.width, k.height), 1.0 / (k.width * k.height))
        memories = [self.memory]
        if self.use_local_influence:
            memories += list(self.heard.values())
        for m in memories:
            if m.last_success_x > 0 and m.last_success_y > 0:
                g = g / self._factor(m.last_success_x, m.last_success_y)
            if m.last_failure_x > 0 and m.last_failure_y > 0:
                g = np.maximum(g * self._factor(m.last_failure_x, m.last_failure_y), 1e-6)
        if len(self._g_cache) > 512:
            self._g_cache.clear()
        self._g_cache[key] = g
        return g

    def _weights(self, obs: SwarmObservation) -> tuple[np.ndarray, np.ndarray]:
        """The θ_G map g and the search weight w = g / d_robot (g where d_robot = 0), un-normalised."""
        g = self._theta_g()
        return g, g / self._divisor(obs.x, obs.y)

    def _divisor(self, x: int, y: int) -> np.ndarray:
        d = self._div_cache.get((x, y))
        if d is None:
            d = self._dist(x, y).copy()
            d[d == 0] = 1.0
            self._div_cache[(x, y)] = d
        return d

    def _search(self, obs: SwarmObservation, notes: list) -> int | None:
        k = self.knowledge
        self.reached = False
        self.target = None
        g, w = self._weights(obs)
        if obs.battery < self._threshold:
            self.failed_searches = 0
            self.task = SwarmTask.GO_HOME
            return None
        visible = self._visible_food(obs, exclude_robots=False)
        if visible:
            d_r = self._dist(obs.x, obs.y)
            col = np.zeros(k.width, dtype=bool)
            row = np.zeros(k.height, dtype=bool)
            col[[c[0] for c in visible]] = True
            row[[c[1] for c in visible]] = True
            in_cross = col[:, None] & row[None, :]  # x among the food xs and y among the food ys
            v_vis = float(g[in_cross].max())
            outside = (d_r > k.perception_range) & ~in_cross
            v_else = float(w[outside].max()) if outside.any() else 0.0
            if v_vis >= v_else:
                self.failed_searches = 0
                self.task = SwarmTask.APPROACH
                return None
        if self.goal is None:
            d_r = self._dist(obs.x, obs.y)
            s = np.where(d_r <= k.perception_range, 0.0, w).ravel()
            cdf = np.cumsum(s)
            assert self._rng is not None
            i = int(np.searchsorted(cdf, self._rng.random() * cdf[-1], side="right"))
            i = min(i, s.size - 1)
            self.goal = (i // k.height, i % k.height)
            notes.append(GoalSampled(*self.goal))
            # The original re-enters SEARCH here; nothing has changed, so it would move toward the
            # new goal, which lies outside the perception range and so is never the robot's cell.
            return self._move(obs, *self.goal)
        if (obs.x, obs.y) == self.goal:
            self.goal = None
            self.failed_searches += 1
            limit_hit = self.failed_searches >= 5 if self.options.search_mpm == "own" else self.failed_searches > 5
            if limit_hit:
                notes.append(SearchMPM(self.failed_searches))
                self.failed_searches = 0
                if self.options.search_mpm == "own":
                    self.memory = replace(
                        self.memory, last_success_x=-1, last_success_y=-1, last_failure_x=-1, last_failure_y=-1
                    )
                else:
                    self.heard.clear()
                    self.use_local_influence = False
            return None
        return self._move(obs, *self.goal)

    def _approach(self, obs: SwarmObservation, notes: list) -> int | None:
        k = self.knowledge
        self.goal = None
        self.failed_searches = 0
        if self.target is None:
            visible = self._visible_food(obs, exclude_robots=True)
            assert self._rng is not None
            if not visible:
                self.task = SwarmTask.SEARCH
                return random_move(blocked_directions(obs.entries), self._rng)
            if self.memory.last_approach_dir < 0:
                weights = [1.0] * 8
                if self.use_local_influence:
                    for m in self.heard.values():
                        if 1 <= m.last_approach_dir <= 8:
                            weights[m.last_approach_dir - 1] += 1.0
                total = sum(weights)
                u = self._rng.random() * total
                acc, direction = 0.0, 8
                for j, wgt in enumerate(weights):
                    acc += wgt
                    if u < acc:
                        direction = j + 1
                        break
                self.memory = replace(self.memory, last_approach_dir=direction)
                notes.append(ApproachSampled(direction, tuple(weights)))
            target = visible[int(self._rng.integers(len(visible)))]
            dx, dy = DELTAS[self.memory.last_approach_dir]
            cell = (target[0] + k.footprint * dx, target[1] + k.footprint * dy)
            if not self._inside(*cell):
                self.failed_food.append(target)
                self.memory = replace(self.memory, last_approach_dir=-1)
                self.task = SwarmTask.SEARCH
                return None
            self.target, self.approach_cell = target, cell
            return None
        assert self.target is not None and self.approach_cell is not None
        target, cell = self.target, self.approach_cell
        here = (obs.x, obs.y)
        latch = self.options.reached_latch
        if here == cell and not self.reached and latch:
            self.reached = True
            return None
        if (self.reached or (not latch and here == cell)) and here != target:
            if self._obstacle_at(obs, target):
                self.failed_food.append(target)
                self.target = None
                self.task = SwarmTask.SEARCH
                return None
            return self._move(obs, *target)
        if here == target:
            self.target = None
            self.task = SwarmTask.CONFIRM_COLLECT
            return Action.GRAB
        if self._obstacle_at(obs, cell):
            self.failed_food.append(target)
            self.target = None
            self.task = SwarmTask.SEARCH
            return None
        return self._move(obs, *cell, extra=self._target_block(obs, target))

    def _obstacle_at(self, obs: SwarmObservation, cell: tuple[int, int]) -> bool:
        dx, dy = cell[0] - obs.x, cell[1] - obs.y
        return any(e.kind is EntryKind.OBSTACLE and e.dx == dx and e.dy == dy for e in obs.entries)

    def _target_block(self, obs: SwarmObservation, target: tuple[int, int]) -> tuple[Entry, ...]:
        r = self.knowledge.footprint - 1
        tx, ty = target[0] - obs.x, target[1] - obs.y
        return tuple(Entry(tx + i, ty + j, EntryKind.OBSTACLE) for i in range(-r, r + 1) for j in range(-r, r + 1))

    def _confirm(self, obs: SwarmObservation, notes: list) -> int | None:
        pr = self.knowledge.perception_range
        self.goal = None
        self.target = None
        self.reached = False
        m = self.memory
        if obs.has_food:
            m = replace(m, last_success_x=obs.x, last_success_y=obs.y)
            if chebyshev(m.last_success_x, m.last_success_y, m.last_failure_x, m.last_failure_y) <= pr:
                m = replace(m, last_failure_x=-1, last_failure_y=-1)
            self.memory = m
            self.task = SwarmTask.GO_HOME
            return None
        notes.append(ApproachMPM(obs.x, obs.y))
        m = replace(m, last_approach_dir=-1, last_failure_x=obs.x, last_failure_y=obs.y)
        if chebyshev(m.last_success_x, m.last_success_y, m.last_failure_x, m.last_failure_y) <= pr:
            m = replace(m, last_success_x=-1, last_success_y=-1)
        self.memory = m
        self.failed_food.append((obs.x, obs.y))
        self.task = SwarmTask.SEARCH
        return None

    def _go_home(self, obs: SwarmObservation) -> int | None:
        k = self.knowledge
        self.goal = None
        self.target = None
        self.reached = False
        self.failed_food = []
        self.use_local_influence = False
        self.heard.clear()
        if k.at_home(obs.x, obs.y):
            self.task = SwarmTask.GO_TO_INIT if self.options.after_drop == "go_to_init" else SwarmTask.SEARCH
            return Action.DROP if obs.has_food else Action.STAY
        return self._move(obs, *k.home_pos)

    def _go_to_init(self, obs: SwarmObservation) -> int | None:
        k = self.knowledge
        if (obs.x, obs.y) == k.init_pos:
            self.task = SwarmTask.SEARCH
            return None
        return self._move(obs, *k.init_pos)
