"""``groundhog/Forage-v0``: the single-robot full-map foraging world as a Gymnasium environment.

The world is :mod:`record.worlds.fullmap` — the rules of the dissertation's single-robot studies
(§4.4–4.7, Tables 4.5.2 and 4.7.2; transition model A, the hidden grab table, the reward table with
its "anything else" row) — unchanged: this module only turns its trial loop inside out, so that any
agent loop can drive it one action at a time.

* **Observation** — what the bundled robots are told (full map): a ``Dict`` of the cell ``x``, ``y``,
  ``has_food``, the ``battery`` level and ``food``, one bit per food still on the map (the map's
  food order). The robot's true heading — the ambiguity — is never in it; it is in ``info``.
* **Action** — ``Discrete(11)``: 0 STAY, 1–8 move E, NE, N, NW, W, SW, S, SE, 9 GRAB, 10 DROP.
* **Reward** — the world's reward table (move −1, STAY 0, GRAB ±20, delivery +100, battery death
  −1000, …), as a float.
* **End** — a study's trial lasts its scenario's ``steps``: ``truncated`` at that limit (a time
  limit, not a state of the task). With ``until="terminal"`` an episode also ends, ``terminated``,
  in a state nothing can leave or improve — the battery dead, or every food delivered — which suits
  learning; a recorded episode must be a whole trial, so :class:`~envs.RecordEpisodes` keeps the
  study's horizon.
* **Seeding** — trial *t* of arm *a* under root seed *s* draws from the runner's streams
  (``SeedSequence(s, spawn_key=(a, t, k))``: the world ``k = 0``, the robot ``k = 1``). ``reset(seed=s)``
  starts trial ``options["trial"]`` (default 0) of root seed ``s``; a ``reset()`` without a seed
  starts the next trial (the first one, unseeded, uses the study's own seed). The world's
  generator is :attr:`np_random`; the robot's is :attr:`agent_rng`.
* **Conditions** — the environment is one arm of a study (``make(..., study=, arm=)``;
  ``reset(options={"arm": ...})`` moves to another arm of the same map size); ``make(...,
  scenario={...})`` replaces some of its scenario keys (``true_model``, ``grab_probabilities``, the
  map …, checked as a study file's); ``info`` echoes the study, the arm, its resolved scenario, the
  trial and the root seed.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium
import msgspec
import numpy as np

from policies import Arbitration, FullMapObservation
from policies.fullmap import FullMapKnowledge
from record.config import Arm, FullMapScenario, GridMap, Study
from record.episode.schema import EpisodeInfo, EpisodeSummary, Event, Step
from record.run.external import FoodBits, fullmap_observation, fullmap_spaces
from record.run.loops import act_fullmap, arbitration_message, fullmap_summary
from record.run.seeding import trial_generators
from record.worlds.fullmap import FullMapWorld

from .arms import next_trial, study_arm, study_episode_header
from .errors import EnvError

__all__ = ["ForageEnv"]

Observation = dict[str, Any]
UNTIL = ("horizon", "terminal")
_OPTIONS = frozenset({"arm", "trial"})


class ForageEnv(gymnasium.Env[Observation, np.int64]):
    """One robot in the full-map foraging world of a study arm (see the module).

    Args:
        study: a bundled study's name, a study file, or a loaded :class:`~record.config.Study`.
        arm: the arm (default: the study's first full-map arm).
        scenario: scenario keys to replace in the arm's scenario (as in a study file, e.g.
            ``{"true_model": "T2"}``): another condition under the same arm and streams.
        until: ``"horizon"`` (the study's trial: every trial lasts its ``steps``) or ``"terminal"``
            (also end when the battery dies or every food is delivered).
        render_mode: ``"ansi"`` (a text picture of the map) or None.
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 4}  # noqa: RUF012 - Gymnasium's declaration

    def __init__(
        self,
        study: str | Path | Study = "single-fsm-vs-mdp",
        arm: str | None = None,
        *,
        scenario: Mapping[str, Any] | None = None,
        until: str = "horizon",
        render_mode: str | None = None,
    ) -> None:
        if until not in UNTIL:
            raise EnvError(f"until must be one of {', '.join(UNTIL)}, got {until!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise EnvError(f"render_mode must be one of {', '.join(self.metadata['render_modes'])} or None")
        self._overrides = dict(scenario or {})
        self.study, self.arm = study_arm(study, arm, FullMapScenario, "groundhog/Forage-v0", self._overrides)
        self.until = until
        self.render_mode = render_mode
        grid = self._grid(self.arm)
        if len(grid.robots) != 1:
            raise EnvError(f"map {grid.name} has {len(grid.robots)} robots; Forage-v0 is one robot's world")
        sc = self.scenario
        # the spaces and observations an arm's external decision-maker gets in `groundhog record`
        self.observation_space, self.action_space = fullmap_spaces(grid, sc)
        self._shape = (grid.width, grid.height, sc.battery_size, len(grid.food))
        self._food = FoodBits(len(grid.food))
        self._root: int | None = None
        self.trial = -1
        self.t = 0
        self._world: FullMapWorld | None = None
        self.agent_rng: np.random.Generator | None = None
        self._annotation: tuple[str | None, Arbitration | None] = (None, None)
        self._steps: list[Step] = []
        self._events: list[Event] = []
        self._messages: list[tuple[str, msgspec.Struct, int]] = []
        self._arbitration: Arbitration | None = None

    # -- the arm -----------------------------------------------------------------------------
    @property
    def scenario(self) -> FullMapScenario:
        """The arm's resolved scenario (the condition every trial runs under)."""
        sc = self.arm.scenario
        assert isinstance(sc, FullMapScenario)
        return sc

    @staticmethod
    def _grid(arm: Arm) -> GridMap:
        assert arm.grid is not None  # every foraging arm has a map (checked when its study is loaded)
        return arm.grid

    def knowledge(self) -> FullMapKnowledge:
        """What the robot is told before a trial (the bundled decision-makers are built from it)."""
        world = self._world
        if world is None:
            raise gymnasium.error.ResetNeeded("call reset() before asking for the robot's knowledge")
        return world.knowledge(0)

    def _switch(self, name: str) -> None:
        _study, arm = study_arm(self.study, name, FullMapScenario, "groundhog/Forage-v0", self._overrides)
        grid = self._grid(arm)
        sc = arm.scenario
        assert isinstance(sc, FullMapScenario)
        if (grid.width, grid.height, sc.battery_size, len(grid.food)) != self._shape or len(grid.robots) != 1:
            raise EnvError(
                f"arm {name} has another map size, battery or food count than arm {self.arm.name}: its spaces "
                "would differ; make a new environment for it"
            )
        self.arm = arm

    # -- Gymnasium ---------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Observation, dict]:
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - _OPTIONS)
        if unknown:
            raise EnvError(f"unknown reset option {unknown[0]!r}; options: {', '.join(sorted(_OPTIONS))}")
        if "arm" in options:
            self._switch(str(options["arm"]))
        self._root, self.trial = next_trial(seed, options, self._root, self.trial, self.study.seed)
        world_rng, agent_rngs = trial_generators(self._root, self.arm.stream_index, self.trial, 1)
        self._np_random, self.agent_rng = world_rng, agent_rngs[0]
        sc = self.scenario
        self._world = FullMapWorld(
            self._grid(self.arm),
            battery_size=sc.battery_size,
            headings=[sc.heading],
            rng=world_rng,
            reward_fallthrough=sc.reward_fallthrough,
        )
        self.t = 0
        self._annotation = (None, None)
        self._steps, self._events, self._messages = [], [], []
        info = self._info()
        info["scenario"] = msgspec.to_builtins(sc)
        return self._observe(), info

    def annotate(self, *, task: str | None = None, arbitration: Arbitration | None = None) -> None:
        """What the decision-maker says about its next action, recorded with the step: the FSM task
        it acts from, a multi-model vote (``Decision.task`` and ``Decision.arbitration``)."""
        self._annotation = (task, arbitration)

    def step(self, action: Any) -> tuple[Observation, float, bool, bool, dict]:
        world = self._world
        if world is None:
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        sc = self.scenario
        if self.t >= sc.steps:
            raise gymnasium.error.ResetNeeded(f"trial {self.trial} has run its {sc.steps} steps: call reset()")
        if not (isinstance(action, int | np.integer) and 0 <= action <= 10) and not self.action_space.contains(action):
            raise EnvError(f"action {action!r} is not in Discrete(11) (0 STAY, 1-8 moves, 9 GRAB, 10 DROP)")
        task, arbitration = self._annotation
        self._annotation = (None, None)
        events: list[Event] = []
        t = self.t
        agent = act_fullmap(world, 0, t, int(action), task, events)
        step = Step(step=t, agents=[agent])
        self._steps.append(step)
        self._events.extend(events)
        messages = self._messages  # as groundhog record writes them: the vote, the events, /step
        if arbitration is not None:
            models = list(getattr(sc.policy, "models", []))
            messages.append(("/arbitration", arbitration_message(t, 0, models, arbitration), t))
        messages.extend(("/events", e, t) for e in events)
        messages.append(("/step", step, t))
        self.t += 1
        robot = world.robots[0]
        truncated = self.t >= sc.steps
        ended = robot.battery == 0 or (world.food_mask == 0 and not robot.has_food)
        terminated = self.until == "terminal" and ended
        info = self._info()
        info["events"] = [msgspec.to_builtins(e) for e in events]
        return self._observe(), float(agent.reward), terminated, truncated, info

    def render(self) -> str | None:
        if self.render_mode != "ansi" or self._world is None:
            return None
        world = self._world
        grid = self._grid(self.arm)
        rows = [["." for _ in range(grid.width)] for _ in range(grid.height)]
        for x, y in grid.home:
            rows[y][x] = "H"
        for x, y in grid.obstacles:
            rows[y][x] = "#"
        for k, (x, y) in enumerate(world.food_cells):
            if (world.food_mask >> k) & 1:
                rows[y][x] = "f"
        robot = world.robots[0]
        rows[robot.y][robot.x] = "R" if robot.has_food else "r"
        lines = ["".join(r) for r in reversed(rows)]  # north (+y) up
        return "\n".join(lines) + f"\nstep {self.t}/{self.scenario.steps}  battery {robot.battery}\n"

    # -- what an episode records (envs.RecordEpisodes) ---------------------------------------
    def episode_header(self) -> tuple[str, str, EpisodeInfo, dict[str, tuple[str, bytes]]]:
        """The study, arm, ``episode`` record and attachments of the trial that ``reset`` began."""
        return study_episode_header(self.study, self.arm, self._root, self.trial, self._world is not None)

    def trial_messages(self) -> list[tuple[str, msgspec.Struct, int]]:
        """Every message of the trial so far, in file order, as ``groundhog record`` writes them."""
        return self._messages

    def trial_complete(self) -> bool:
        """Whether the trial has run every step its study gives it."""
        return self._world is not None and self.t >= self.scenario.steps

    def episode_summary(self) -> EpisodeSummary:
        """The summary of the finished trial."""
        assert self._world is not None
        return fullmap_summary(self._world, self._steps, self._events)

    # -- helpers -----------------------------------------------------------------------------
    def _observe(self) -> Observation:
        world = self._world
        assert world is not None
        return fullmap_observation(world.observe(0), self._food)

    def _info(self) -> dict[str, Any]:
        world = self._world
        assert world is not None
        return {
            "study": self.study.name,
            "arm": self.arm.name,
            "trial": self.trial,
            "seed": self._root,
            "step": self.t,
            "heading": world.robots[0].heading,
            "delivered": world.delivered,
        }


def observation_of(obs: Observation) -> FullMapObservation:
    """The bundled robots' observation record of a ``Forage-v0`` observation."""
    bits = np.asarray(obs["food"]).astype(np.int64)
    mask = int(sum(int(b) << k for k, b in enumerate(bits)))
    return FullMapObservation(int(obs["x"]), int(obs["y"]), bool(obs["has_food"]), int(obs["battery"]), mask)
