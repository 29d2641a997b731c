"""The swarm foraging worlds as a PettingZoo ``ParallelEnv`` — with Groundhog Day's virtual agents.

The world is :mod:`record.worlds.swarm` (through :class:`record.worlds.swarm_world.SwarmWorld`: the
same compiled rules the trial loop runs; transition model B, pushing, heading changes, respawn,
the terminal quirk) of a swarm, diverse-swarm or Groundhog Day study arm; the agents ``robot_0`` …
are the arm's robots, in id order.

* **Observation** (per agent) — what the robot perceives, as fixed-size arrays: its cell ``x``,
  ``y``, ``has_food``, ``battery``, and over the ``(2r + 1)²`` submap around it (``r`` the
  perception range; index ``[dx + r, dy + r]``) ``food`` (the heading 1–8 of a food there, 0 none),
  ``home``, ``obstacle`` (static obstacles, cells outside the map, and the cells of other real
  robots, as the world's perception lists them) and ``robots`` (how many robots, real or virtual,
  are seen there). The hidden headings are not in it; each robot's is in ``info``.
* **Action** — ``Discrete(11)`` per agent (as Forage-v0). **Reward** — the world's reward table.
* **Steps** — the world's rule is sequential: robots act one after another in id order, each seeing
  the moves of those before it. A parallel step applies the actions in id order the same way;
  every observation it returns is taken after all robots acted (and food respawned), so a robot
  sees the others' moves of the previous step, not of its own. This is the one difference from
  ``groundhog record``'s trials, where the AT&E robots perceive at their own turn.
* **Virtual agents** (Groundhog Day) — ``replay=`` names prior episodes of the same map; each is
  replayed as a virtual agent (ids after the real robots) that the robots perceive, never bump
  into, and that moves as it moved then. A learning agent can so act among its own recorded past.
* **End** — every agent is ``truncated`` after the scenario's ``steps``; nothing is terminal (a
  dead robot stays, its actions doing nothing).
* **Seeding** — as Forage-v0: the runner's streams for (seed, arm, trial); ``reset()`` without a
  seed is the next trial. Shared AT&E memory is not modelled for external agents (they share
  none); the arm's bundled AT&E robots are recorded by ``groundhog record``.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium
import msgspec
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv  # type: ignore[import-untyped]

from policies.swarm import EntryKind, SwarmObservation
from record.config import Study, SwarmScenario
from record.episode.schema import Event
from record.run.groundhog_day import load_virtual_swarm
from record.run.seeding import trial_generators
from record.worlds.swarm_world import SwarmWorld

from .arms import next_trial, study_arm
from .errors import EnvError, EnvWarning

__all__ = ["SwarmParallelEnv", "parallel_env"]

_OPTIONS = frozenset({"arm", "trial"})
_ID = "the swarm environment"


class SwarmParallelEnv(ParallelEnv):
    """The robots of a swarm study arm as PettingZoo parallel agents (see the module).

    Args:
        study: a bundled study's name, a study file, or a loaded :class:`~record.config.Study`.
        arm: the arm (default: the study's first swarm arm).
        replay: prior episodes (``.mcap``) of the same map to replay as virtual agents.
        render_mode: ``"ansi"`` or None.
    """

    metadata: dict[str, Any] = {"name": "groundhog_swarm_v0", "render_modes": ["ansi"], "is_parallelizable": True}  # noqa: RUF012

    def __init__(
        self,
        study: str | Path | Study = "swarm-both-ambiguities",
        arm: str | None = None,
        *,
        replay: Sequence[str | Path] = (),
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise EnvError(f"render_mode must be one of {', '.join(self.metadata['render_modes'])} or None")
        self.study, self.arm = study_arm(study, arm, SwarmScenario, _ID)
        self.render_mode = render_mode
        sc, grid = self.scenario, self._grid()
        self.possible_agents = [f"robot_{i}" for i in range(len(sc.personalities))]
        self.agents: list[str] = []
        side = 2 * sc.perception_range + 1
        self._r = sc.perception_range
        self._side = side
        self._observation = spaces.Dict(
            {
                "x": spaces.Discrete(grid.width),
                "y": spaces.Discrete(grid.height),
                "has_food": spaces.Discrete(2),
                "battery": spaces.Discrete(sc.battery_size),
                "food": spaces.Box(0, 8, (side, side), dtype=np.int64),
                "home": spaces.MultiBinary((side, side)),
                "obstacle": spaces.MultiBinary((side, side)),
                "robots": spaces.Box(0, 255, (side, side), dtype=np.int64),
            }
        )
        self._action = spaces.Discrete(11)
        self._virtual = (
            load_virtual_swarm(
                [Path(p) for p in replay],
                first_id=len(grid.robots),
                steps=sc.steps,
                map_text=grid.to_text(),
                allow_short=sc.replay_allow_short,
            )
            if replay
            else None
        )
        self._root: int | None = None
        self.trial = -1
        self.t = 0
        self._world: SwarmWorld | None = None

    @property
    def scenario(self) -> SwarmScenario:
        sc = self.arm.scenario
        assert isinstance(sc, SwarmScenario)
        return sc

    def _grid(self):
        assert self.arm.grid is not None
        return self.arm.grid

    @functools.cache  # noqa: B019 - one space object per agent, for the env's life
    def observation_space(self, agent: str) -> spaces.Dict:
        self._check(agent)
        return self._observation

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Discrete:
        self._check(agent)
        return self._action

    def _check(self, agent: str) -> None:
        if agent not in self.possible_agents:
            raise EnvError(f"no agent {agent!r}; agents: {', '.join(self.possible_agents)}")

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        options = dict(options or {})
        unknown = sorted(set(options) - _OPTIONS)
        if unknown:  # ignored with a warning: PettingZoo's API test passes options an env need not know
            warnings.warn(
                f"reset option {unknown[0]!r} ignored; options: {', '.join(sorted(_OPTIONS))}", EnvWarning, stacklevel=2
            )
        if "arm" in options:
            _study, arm = study_arm(self.study, str(options["arm"]), SwarmScenario, _ID)
            assert isinstance(arm.scenario, SwarmScenario)
            if arm.grid != self.arm.grid or arm.scenario.personalities != self.scenario.personalities:
                raise EnvError(f"arm {arm.name} has another map or other robots than arm {self.arm.name}")
            self.arm = arm
        self._root, self.trial = next_trial(seed, options, self._root, self.trial, self.study.seed)
        n = len(self.possible_agents)
        world_rng, _agents = trial_generators(self._root, self.arm.stream_index, self.trial, n)
        self._world = SwarmWorld.for_scenario(self._grid(), self.scenario, world_rng)
        self.t = 0
        self.agents = list(self.possible_agents)
        self._show_virtual(0)
        infos = {a: self._info(i) for i, a in enumerate(self.agents)}
        for info in infos.values():
            info["scenario"] = msgspec.to_builtins(self.scenario)
        return {a: self._observe(i) for i, a in enumerate(self.agents)}, infos

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        world = self._world
        if world is None or not self.agents:
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise EnvError(f"no action for {missing[0]}: a parallel step takes one action per live agent")
        rewards: dict[str, float] = {}
        events: dict[str, list[Event]] = {a: [] for a in self.agents}
        for i, agent in enumerate(self.possible_agents):
            action = actions[agent]
            if not (isinstance(action, int | np.integer) and 0 <= action <= 10):
                raise EnvError(f"action {action!r} of {agent} is not in Discrete(11)")
            if i > 0 and world.frozen():  # the world's terminal quirk: later robots stop acting
                rewards[agent] = 0.0
                continue
            world.begin_turn(i, self.t, events[agent])
            rewards[agent] = float(world.apply(i, int(action), self.t, events[agent]))
        world.end_step()
        self.t += 1
        over = self.t >= self.scenario.steps
        if not over:
            self._show_virtual(self.t)
        observations = {a: self._observe(i) for i, a in enumerate(self.possible_agents)}
        infos = {
            a: self._info(i) | {"events": [msgspec.to_builtins(e) for e in events[a]]}
            for i, a in enumerate(self.possible_agents)
        }
        terminations = dict.fromkeys(self.possible_agents, False)
        truncations = dict.fromkeys(self.possible_agents, over)
        if over:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def render(self) -> str | None:
        if self.render_mode != "ansi" or self._world is None:
            return None
        world, grid = self._world, self._grid()
        rows = [["." for _ in range(grid.width)] for _ in range(grid.height)]
        for x, y in world.home:
            rows[y][x] = "H"
        for x, y in grid.obstacles:
            rows[y][x] = "#"
        for (x, y), _h in world.food.items():
            rows[y][x] = "f"
        for (x, y), _a in world.virtual:
            rows[y][x] = "v"
        for r in world.robots:
            rows[r.y][r.x] = "R" if r.has_food else "r"
        return "\n".join("".join(r) for r in reversed(rows)) + f"\nstep {self.t}/{self.scenario.steps}\n"

    def close(self) -> None:
        self._world = None

    # -- helpers -----------------------------------------------------------------------------
    def _show_virtual(self, t: int) -> None:
        assert self._world is not None
        self._world.virtual = self._virtual.frame(t)[0] if self._virtual is not None else ()

    def _observe(self, i: int) -> dict[str, Any]:
        world = self._world
        assert world is not None
        seen: SwarmObservation = world.observe(i)
        side, r = self._side, self._r
        food = np.zeros((side, side), dtype=np.int64)
        home = np.zeros((side, side), dtype=np.int8)
        obstacle = np.zeros((side, side), dtype=np.int8)
        robots = np.zeros((side, side), dtype=np.int64)
        for e in seen.entries:
            u, v = e.dx + r, e.dy + r
            if e.kind is EntryKind.FOOD:
                food[u, v] = int(e.value)  # type: ignore[arg-type]
            elif e.kind is EntryKind.HOME:
                home[u, v] = 1
            elif e.kind is EntryKind.OBSTACLE:
                obstacle[u, v] = 1
            else:
                robots[u, v] = min(robots[u, v] + 1, 255)
        return {
            "x": np.int64(seen.x),
            "y": np.int64(seen.y),
            "has_food": np.int64(seen.has_food),
            "battery": np.int64(seen.battery),
            "food": food,
            "home": home,
            "obstacle": obstacle,
            "robots": robots,
        }

    def _info(self, i: int) -> dict[str, Any]:
        world = self._world
        assert world is not None
        return {
            "study": self.study.name,
            "arm": self.arm.name,
            "trial": self.trial,
            "seed": self._root,
            "step": self.t,
            "heading": world.robots[i].heading,
            "delivered": world.delivered,
        }


def parallel_env(**kwargs: Any) -> SwarmParallelEnv:
    """PettingZoo's constructor convention: ``envs.swarm.parallel_env(study=..., arm=..., replay=...)``."""
    return SwarmParallelEnv(**kwargs)
