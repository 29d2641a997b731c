"""One trial of a swarm study arm being stepped robot by robot — what both swarm environments share.

:class:`SwarmTrial` holds the world (:class:`record.worlds.swarm_world.SwarmWorld`, the compiled
rules of :mod:`record.worlds.swarm`) for trial *t* of an arm, runs a robot's turn the way the
compiled trial loop (:mod:`record.run.loops.swarm`) does — the terminal quirk (a robot past the
first no longer acts once everything is delivered), the heading change at the start of its turn,
its action, the memory it then shares — and keeps what the episode records: each robot's step row,
the events, the AT&E notes of each decision, the replayed agents of the step. Driven by the arm's
own AT&E robots in turn order, it writes the messages ``groundhog record`` writes, byte for byte.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium
import msgspec
import numpy as np
from gymnasium import spaces

from policies.swarm import EntryKind, Note, SharedMemory, SwarmObservation
from record.config import Arm, Study, SwarmScenario
from record.episode.schema import AgentStep, EpisodeInfo, EpisodeSummary, Event, Step
from record.episode.summary import summarize_arrays
from record.run.groundhog_day import VirtualAgents, load_virtual_swarm
from record.run.loops import note_message
from record.run.seeding import trial_generators
from record.worlds.swarm_world import SwarmWorld

from ..arms import next_trial, study_arm, study_episode_header
from ..errors import EnvError, EnvWarning

__all__ = ["SwarmArmEnv", "SwarmTrial", "observation_space"]

_OPTIONS = frozenset({"arm", "trial"})

_FROZEN = "FROZEN"


def observation_space(sc: SwarmScenario, width: int, height: int) -> spaces.Dict:
    """What one robot perceives, as fixed-size arrays (see :mod:`envs.swarm.parallel`)."""
    side = 2 * sc.perception_range + 1
    return spaces.Dict(
        {
            "x": spaces.Discrete(width),
            "y": spaces.Discrete(height),
            "has_food": spaces.Discrete(2),
            "battery": spaces.Discrete(sc.battery_size),
            "food": spaces.Box(0, 8, (side, side), dtype=np.int64),
            "home": spaces.MultiBinary((side, side)),
            "obstacle": spaces.MultiBinary((side, side)),
            "robots": spaces.Box(0, 255, (side, side), dtype=np.int64),
        }
    )


class SwarmTrial:
    """Trial ``trial`` of ``arm`` under root seed ``root``, with the replayed agents ``virtual``."""

    def __init__(self, study: Study, arm: Arm, root: int, trial: int, virtual: VirtualAgents | None) -> None:
        sc = arm.scenario
        assert isinstance(sc, SwarmScenario) and arm.grid is not None
        self.study, self.arm, self.scenario, self.root, self.trial = study, arm, sc, root, trial
        self.n = len(sc.personalities)
        world_rng, self.agent_rngs = trial_generators(root, arm.stream_index, trial, self.n)
        self.world = SwarmWorld.for_scenario(arm.grid, sc, world_rng)
        self.virtual = virtual
        self.t = 0
        self._r = sc.perception_range
        self._rows: list[AgentStep | None] = [None] * self.n
        self._notes: list[tuple[str, msgspec.Struct]] = []
        self._events: list[Event] = []
        self._acting = [False] * self.n
        self.messages: list[tuple[str, msgspec.Struct, int]] = []
        self._all_events: list[Event] = []
        self._x = np.zeros((sc.steps, self.n), dtype=np.int64)
        self._y = np.zeros_like(self._x)
        self._reward = np.zeros_like(self._x)
        self.show_virtual()

    @property
    def over(self) -> bool:
        return self.t >= self.scenario.steps

    def show_virtual(self) -> None:
        """Put the replayed agents of the current step in the world."""
        self.world.virtual = self.virtual.frame(self.t)[0] if self.virtual is not None and not self.over else ()

    # -- a robot's turn --------------------------------------------------------------------------
    def begin(self, i: int, events: list[Event]) -> bool:
        """Begin robot ``i``'s turn: False (and its frozen step row) when it no longer acts, else its
        heading change (events appended) and True."""
        world = self.world
        if i > 0 and world.frozen():  # the original's terminal quirk: robot 0 keeps acting
            r = world.robots[i]
            self._rows[i] = AgentStep(
                id=i,
                x=r.x,
                y=r.y,
                has_food=r.has_food,
                battery=r.battery,
                heading=r.heading,
                task=_FROZEN,
                action=0,
                reward=0,
                personality=r.personality,
                memory=r.memory,
            )
            self._acting[i] = False
            return False
        world.begin_turn(i, self.t, events)
        self._events.extend(events)
        self._acting[i] = True
        return True

    def act(
        self,
        i: int,
        action: int,
        events: list[Event],
        *,
        task: str | None = None,
        memory: SharedMemory | None = None,
        notes: Sequence[Note] = (),
    ) -> int:
        """Robot ``i`` (its turn begun) takes ``action``: the reward; ``task``, ``memory`` and
        ``notes`` are what its decision-maker says of the decision (the memory is what others now
        perceive of it). A robot that no longer acts gets 0."""
        if not self._acting[i]:
            return 0
        world, t = self.world, self.t
        r = world.robots[i]
        x, y, has_food, battery, heading = r.x, r.y, r.has_food, r.battery, r.heading
        reward = world.apply(i, action, t, events)
        self._events.extend(events)
        if memory is not None:
            r.memory = memory
        self._notes.extend(note_message(t, i, note) for note in notes)
        self._rows[i] = AgentStep(
            id=i,
            x=x,
            y=y,
            has_food=has_food,
            battery=battery,
            heading=heading,
            task=task,
            action=action,
            reward=reward,
            personality=r.personality,
            memory=r.memory,
        )
        self._acting[i] = False
        return reward

    def end_step(self) -> None:
        """Every robot has had its turn: food respawns, the step is kept for the episode."""
        self.world.end_step()
        rows = [row for row in self._rows if row is not None]
        assert len(rows) == self.n, "every robot takes its turn before the step ends"
        t = self.t
        for k, row in enumerate(rows):
            self._x[t, k], self._y[t, k], self._reward[t, k] = row.x, row.y, row.reward
        agents: list[AgentStep] = list(rows)
        if self.virtual is not None:
            agents += list(self.virtual.frame(t)[1])
        messages = self.messages  # in the compiled loop's order: the notes, the events, /step
        messages.extend((topic, note, t) for topic, note in self._notes)
        messages.extend(("/events", e, t) for e in self._events)
        messages.append(("/step", Step(step=t, agents=agents), t))
        self._all_events.extend(self._events)
        self._rows, self._notes, self._events = [None] * self.n, [], []
        self.t += 1
        self.show_virtual()

    # -- what the robots perceive ----------------------------------------------------------------
    def acts(self, i: int) -> bool:
        """Whether robot ``i``'s turn is begun and its action will do something."""
        return self._acting[i]

    def perception(self, i: int) -> SwarmObservation:
        """Robot ``i``'s perception as the bundled AT&E robots receive it."""
        return self.world.observe(i)

    def observe(self, i: int) -> dict[str, Any]:
        """Robot ``i``'s observation as the environments give it (see :mod:`envs.swarm.parallel`)."""
        seen = self.world.observe(i)
        r = self._r
        side = 2 * r + 1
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

    def info(self, i: int) -> dict[str, Any]:
        world = self.world
        return {
            "study": self.study.name,
            "arm": self.arm.name,
            "trial": self.trial,
            "seed": self.root,
            "step": self.t,
            "heading": world.robots[i].heading,
            "delivered": world.delivered,
        }

    def render(self) -> str:
        world, grid = self.world, self.world.grid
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

    # -- what an episode records (envs.RecordSwarmEpisodes) ---------------------------------------
    def episode_header(self) -> tuple[str, str, EpisodeInfo, dict[str, tuple[str, bytes]]]:
        replayed = list(self.virtual.sources) if self.virtual is not None else None
        return study_episode_header(self.study, self.arm, self.root, self.trial, True, replayed)

    def episode_summary(self) -> EpisodeSummary:
        robots = self.world.robots
        final = [(r.x, r.y, r.has_food, r.battery) for r in robots]
        return summarize_arrays(
            list(range(self.n)), self._x, self._y, self._reward, self._all_events, final, self.world.home_area
        )


class SwarmArmEnv:
    """What the parallel and the turn-based swarm environments share: the study arm, its agents and
    spaces, the replayed agents, starting a trial, the annotations of the arm's own robots and what
    the recorder asks of an environment (:class:`envs.RecordableEnv`)."""

    name = "the swarm environment"
    metadata: dict[str, Any]

    def __init__(
        self,
        study: str | Path | Study = "swarm-both-ambiguities",
        arm: str | None = None,
        *,
        replay: Sequence[str | Path] = (),
        scenario: Mapping[str, Any] | None = None,
        render_mode: str | None = None,
    ) -> None:
        """The arm of ``study`` (default: its first swarm arm); ``replay``: prior episodes (``.mcap``)
        of the same map replayed as virtual agents; ``scenario``: scenario keys replaced in the arm's
        scenario (as in a study file, e.g. ``{"true_model": "T2"}``); ``render_mode``: ``"ansi"`` or None."""
        super().__init__()
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise EnvError(f"render_mode must be one of {', '.join(self.metadata['render_modes'])} or None")
        self._overrides = dict(scenario or {})
        self.study, self.arm = study_arm(study, arm, SwarmScenario, self.name, self._overrides)
        self.render_mode = render_mode
        sc, grid = self.scenario, self.arm.grid
        assert grid is not None
        self.possible_agents = [f"robot_{i}" for i in range(len(sc.personalities))]
        self.agents: list[str] = []
        self._observation = observation_space(sc, grid.width, grid.height)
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
        self._trial: SwarmTrial | None = None
        self._annotations: dict[int, tuple[str | None, SharedMemory | None, Sequence[Note]]] = {}

    @property
    def scenario(self) -> SwarmScenario:
        sc = self.arm.scenario
        assert isinstance(sc, SwarmScenario)
        return sc

    @property
    def t(self) -> int:
        """The step the trial is at."""
        return self._trial.t if self._trial is not None else 0

    @property
    def agent_rngs(self) -> list[np.random.Generator]:
        """Each robot's random stream for the trial (the runner's; the arm's AT&E robots draw from them)."""
        if self._trial is None:
            raise gymnasium.error.ResetNeeded("call reset() first")
        return self._trial.agent_rngs

    @functools.cache  # noqa: B019 - one space object per agent, for the env's life
    def observation_space(self, agent: str) -> spaces.Dict:
        self._index(agent)
        return self._observation

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Discrete:
        self._index(agent)
        return self._action

    def _index(self, agent: str) -> int:
        try:
            return self.possible_agents.index(agent)
        except ValueError:
            raise EnvError(f"no agent {agent!r}; agents: {', '.join(self.possible_agents)}") from None

    def _start(self, seed: int | None, options: dict | None) -> SwarmTrial:
        """Begin the trial ``reset(seed, options)`` asks for."""
        options = dict(options or {})
        unknown = sorted(set(options) - _OPTIONS)
        if unknown:  # ignored with a warning: PettingZoo's API test passes options an env need not know
            warnings.warn(
                f"reset option {unknown[0]!r} ignored; options: {', '.join(sorted(_OPTIONS))}", EnvWarning, stacklevel=3
            )
        if "arm" in options:
            _study, arm = study_arm(self.study, str(options["arm"]), SwarmScenario, self.name, self._overrides)
            assert isinstance(arm.scenario, SwarmScenario)
            if arm.grid != self.arm.grid or arm.scenario.personalities != self.scenario.personalities:
                raise EnvError(f"arm {arm.name} has another map or other robots than arm {self.arm.name}")
            self.arm = arm
        self._root, self.trial = next_trial(seed, options, self._root, self.trial, self.study.seed)
        self._trial = SwarmTrial(self.study, self.arm, self._root, self.trial, self._virtual)
        self._annotations = {}
        self.agents = list(self.possible_agents)
        return self._trial

    def _reset_infos(self, trial: SwarmTrial) -> dict[str, dict[str, Any]]:
        scenario = msgspec.to_builtins(self.scenario)
        return {a: trial.info(i) | {"scenario": scenario} for i, a in enumerate(self.possible_agents)}

    def _started(self) -> SwarmTrial:
        if self._trial is None or not self.agents:
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        return self._trial

    def _act(self, trial: SwarmTrial, i: int, action: Any, events: list[Event]) -> int:
        if not (isinstance(action, int | np.integer) and 0 <= action <= 10):
            raise EnvError(f"action {action!r} of {self.possible_agents[i]} is not in Discrete(11)")
        task, memory, notes = self._annotations.pop(i, (None, None, ()))
        return trial.act(i, int(action), events, task=task, memory=memory, notes=notes)

    # -- the arm's own robots ----------------------------------------------------------------------
    def perception(self, agent: str) -> SwarmObservation:
        """What ``agent`` perceives now, as the bundled AT&E robots receive it (the memories robots
        share, the virtual agents) — the input of :class:`policies.swarm.ATESearch`."""
        return self._started().perception(self._index(agent))

    def acts(self, agent: str) -> bool:
        """Whether ``agent``'s action at its turn does anything (False for a robot that no longer
        acts: the terminal quirk). Known at its turn in the turn-based environment."""
        return self._started().acts(self._index(agent))

    def annotate(
        self, agent: str, *, task: str | None = None, memory: SharedMemory | None = None, notes: Sequence[Note] = ()
    ) -> None:
        """What ``agent``'s decision-maker says about its next action: the FSM task, the memory it
        shares from then on (what other robots perceive of it), the AT&E notes recorded with the
        step (``Decision.task``, ``.memory``, ``.notes``)."""
        self._annotations[self._index(agent)] = (task, memory, tuple(notes))

    def render(self) -> str | None:
        if self.render_mode != "ansi" or self._trial is None:
            return None
        return self._trial.render()

    def close(self) -> None:
        self._trial = None

    # -- what an episode records (envs.RecordSwarmEpisodes) ---------------------------------------
    def episode_header(self) -> tuple[str, str, EpisodeInfo, dict[str, tuple[str, bytes]]]:
        """The study, arm, ``episode`` record and attachments of the trial ``reset`` began."""
        if self._trial is None:
            raise gymnasium.error.ResetNeeded("call reset() before recording")
        return self._trial.episode_header()

    def trial_messages(self) -> list[tuple[str, msgspec.Struct, int]]:
        """Every message of the trial's finished steps, in file order."""
        return self._trial.messages if self._trial is not None else []

    def trial_complete(self) -> bool:
        return self._trial is not None and self._trial.over

    def episode_summary(self) -> EpisodeSummary:
        assert self._trial is not None
        return self._trial.episode_summary()
