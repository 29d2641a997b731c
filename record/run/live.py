"""Real trials in the episode format: a live recorder driven by an external control loop.

A control loop (for instance a ROS node driving the air-hockey robot of dissertation §4.21–4.22)
opens a :class:`LiveTrial`; at every decision step it passes the observed continuous poses and
the force sensor (:meth:`LiveTrial.decide`), receives the AT&E policy's action, the target cell
and the virtual neighbours of the step (Groundhog Day), executes the action on the hardware, and
reports what it observes afterwards (:meth:`LiveTrial.report`). The recorder writes the same
episode format as the simulator, with ``world = "foraging-real"``, the raw poses on
``/real/pose``, each step's outcome (the discretised state after its action) on
``/real/outcome``, and a chunk closed and fsynced after every step, so a crash mid-trial loses at
most the unfinished step (``groundhog datasets validate --salvage`` recovers the rest).

The real interface's rules (pose → cell, battery, rewards; docs/real-trials.md) live in
:mod:`record.worlds.real`, shared with the ROS 2 bag importer.

:class:`SimulatedHardware` stands in for the robot in tests and dry runs: it moves to the commanded
cell with Gaussian motion noise and grabs a puck under it with probability 0.9.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from policies import DELTAS, Action
from policies.swarm import PerceivedRobot

from ..config.maps import GridMap
from ..config.scenario import SwarmScenario, scenario_sha256, scenario_toml
from ..episode.schema import (
    EPISODE_FORMAT,
    AgentStep,
    EpisodeInfo,
    Event,
    RealOutcome,
    RealPose,
    Step,
)
from ..episode.summary import summarize
from ..episode.writer import EpisodeWriter
from ..version import CODE_VERSION
from ..worlds.real import CELL_SIZE, ROBOT_Y_OFFSET, PoseGrid, real_outcome
from ..worlds.swarm import SwarmRules
from ..worlds.swarm_world import SwarmWorld
from .decision_makers import swarm_policies
from .seeding import trial_generators

__all__ = ["LiveDecision", "LiveTrial", "SimulatedHardware", "run_live_trial"]


@dataclass(frozen=True)
class LiveDecision:
    """The answer to one decision step: the action, the cell to go to, the virtual neighbours."""

    action: int
    target: tuple[int, int]
    virtual: list[tuple[tuple[int, int], PerceivedRobot]]


class LiveTrial:
    """Record a real trial of one robot (AT&E personality of ``scenario``) as an episode.

    Args:
        path: the episode to write.
        grid: the map (food layout as placed at the start, home, the robot's start cell).
        scenario: the robot's settings (personality, perception range, battery, footprint, avoidance…).
        study, arm, trial, seed: the episode's identity and the policy's random stream.
        virtual_swarm: prior episodes as virtual agents (:class:`record.run.VirtualSwarm`), or None.
        cell_size, robot_y_offset, food_y_offset: pose → cell conversion (metres).
    """

    def __init__(
        self,
        path: Path,
        *,
        grid: GridMap,
        scenario: SwarmScenario,
        study: str = "real",
        arm: str = "real",
        trial: int = 0,
        seed: int = 0,
        virtual_swarm: Any = None,
        cell_size: float = CELL_SIZE,
        robot_y_offset: float = ROBOT_Y_OFFSET,
        food_y_offset: float = 0.0,
    ) -> None:
        if len(grid.robots) != 1:
            raise ValueError(f"a live trial drives one robot; map {grid.name} starts {len(grid.robots)}")
        scenario = scenario.with_robots(1)
        self.grid = grid
        self.scenario = scenario
        self.poses = PoseGrid(cell_size, robot_y_offset, food_y_offset)
        self.virtual_swarm = virtual_swarm
        _world_rng, agent_rngs = trial_generators(seed, 0, trial, 1)
        rules = SwarmRules(
            battery_size=scenario.battery_size,
            perception_range=scenario.perception_range,
            out_of_map=scenario.out_of_map,
        )
        self.world = SwarmWorld(
            grid,
            rules,
            personalities=scenario.personalities,
            headings=[1],
            rng=np.random.default_rng(0),  # never drawn from: the hardware decides outcomes
        )
        self.policy = swarm_policies(scenario, grid)[0]
        self.policy.reset(rng=agent_rngs[0])
        text = scenario_toml(scenario)
        info = EpisodeInfo(
            format=EPISODE_FORMAT,
            episode_id=f"{study}/{arm}/{trial:06d}",
            study=study,
            arm=arm,
            group=arm,
            column="real",
            world="foraging-real",
            policy="ate" if scenario.personalities[0] >= 16 else "ate-baseline",
            true_model=scenario.true_model,
            trial=trial,
            seed_entropy=seed,
            spawn_key=[0, trial],
            steps=scenario.steps,
            agents=1,
            code_version=CODE_VERSION,
            scenario_sha256=scenario_sha256(text),
            replayed=list(virtual_swarm.sources) if virtual_swarm is not None else [],
        )
        attachments = {
            "scenario.toml": ("application/toml", text.encode()),
            "map.txt": ("text/plain", grid.to_text().encode()),
        }
        self.writer = EpisodeWriter(path, info, attachments=attachments, flush_every_step=True)
        self.steps: list[Step] = []
        self.events: list[Event] = []
        self.t = 0
        self._pending: tuple[AgentStep, int, RealPose, bool] | None = None

    # -- lifecycle ---------------------------------------------------------------------------
    def __enter__(self) -> LiveTrial:
        self.writer.open()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if exc_type is not None:
            self.writer.abort()  # the .partial file keeps every finished step

    # -- conversion --------------------------------------------------------------------------
    def robot_cell(self, x: float, y: float) -> tuple[int, int]:
        return self.poses.robot_cell(x, y)

    def food_cell(self, x: float, y: float) -> tuple[int, int]:
        return self.poses.food_cell(x, y)

    def cell_pose(self, cell: tuple[int, int]) -> tuple[float, float]:
        """The metric waypoint of a cell centre (what the original publishes as the waypoint)."""
        return self.poses.cell_pose(cell)

    # -- the loop ----------------------------------------------------------------------------
    def decide(
        self, *, robot_pose: tuple[float, float], food_poses: Sequence[tuple[float, float]], has_food: bool
    ) -> LiveDecision:
        """Observe, choose the action of step ``t`` and say where to go."""
        if self._pending is not None:
            raise RuntimeError("report() the outcome of the previous decision first")
        if self.t >= self.scenario.steps:
            raise RuntimeError(f"the trial has its {self.scenario.steps} steps; call finish()")
        w = self.world
        r = w.robots[0]
        cell = self.robot_cell(*robot_pose)
        if not w.inside(*cell):
            raise ValueError(f"step {self.t}: the robot pose {robot_pose} is outside the {w.width}x{w.height} grid")
        del w.occupied[(r.x, r.y)]
        r.x, r.y = cell
        w.occupied[cell] = 0
        r.has_food = has_food
        for c in list(w.food):
            del w.food[c]
        for fx, fy in food_poses:
            c = self.food_cell(fx, fy)
            if w.inside(*c) and c not in w.home:
                w.food[c] = 1
        virtual: list = []
        if self.virtual_swarm is not None:
            virtual, _ = self.virtual_swarm.frame(self.t)
        w.virtual = virtual
        decision = self.policy.act(w.observe(0))
        action = int(decision.action)
        assert decision.memory is not None  # an AT&E robot always shares its memory
        r.memory = decision.memory
        dx, dy = DELTAS[action] if 1 <= action <= 8 else (0, 0)
        target = (cell[0] + dx, cell[1] + dy) if w.inside(cell[0] + dx, cell[1] + dy) and r.battery > 0 else cell
        pre = AgentStep(
            id=0,
            x=cell[0],
            y=cell[1],
            has_food=has_food,
            battery=r.battery,
            heading=0,
            task=decision.task,
            action=action,
            reward=0,
            personality=r.personality,
            memory=r.memory,
        )
        pose = RealPose(
            step=self.t,
            robot_x=float(robot_pose[0]),
            robot_y=float(robot_pose[1]),
            food=[[float(x), float(y)] for x, y in food_poses],
        )
        self._pending = (pre, action, pose, has_food)
        return LiveDecision(action, target, list(virtual))

    def report(self, *, robot_pose: tuple[float, float], has_food: bool) -> int:
        """What the hardware observed after the action; records the step; returns its reward."""
        if self._pending is None:
            raise RuntimeError("decide() before report()")
        pre, action, pose, had_food = self._pending
        self._pending = None
        w, t = self.world, self.t
        cell = self.robot_cell(*robot_pose)
        out = real_outcome(
            step=t,
            agent=0,
            cell=(pre.x, pre.y),
            action=action,
            had_food=had_food,
            battery=pre.battery,
            cell_after=cell,
            has_food_after=has_food,
            battery_size=self.scenario.battery_size,
            at_home=w.at_home,
        )
        reward, new_battery, events = out.reward, out.battery, out.events
        w.robots[0].battery = new_battery
        step_agents = [AgentStep(**{**{f: getattr(pre, f) for f in pre.__struct_fields__}, "reward": reward})]
        if self.virtual_swarm is not None:
            step_agents += self.virtual_swarm.frame(t)[1]
        self.writer.write("/real/pose", pose, t)
        for e in events:
            self.writer.write("/events", e, t)
        step = Step(step=t, agents=step_agents)
        self.writer.write("/step", step, t)
        outcome = RealOutcome(step=t, x=cell[0], y=cell[1], has_food=has_food, battery=new_battery)
        self.writer.write("/real/outcome", outcome, t)
        self.writer.end_step()
        self.steps.append(step)
        self.events.extend(events)
        w.robots[0].has_food = has_food
        self._final = (cell[0], cell[1], has_food, new_battery)
        self.t += 1
        return reward

    def finish(self) -> Path:
        """Write the summary and commit the episode (atomically); return its path."""
        if self._pending is not None:
            raise RuntimeError("report() the outcome of the last decision first")
        if self.t != self.scenario.steps:
            raise RuntimeError(
                f"the trial ran {self.t} of its {self.scenario.steps} steps; its .partial file can be salvaged"
            )
        summary = summarize(self.steps, self.events, [self._final], self.world.home_area)
        return self.writer.finish(summary)


class SimulatedHardware:
    """A stand-in robot and table: motion noise on every move, grabs succeed with probability 0.9.

    Args:
        grid: the map (pucks at its food cells, the robot at its start cell).
        rng: the noise and grab generator.
        noise: standard deviation of the reached position (metres).
        cell_size, robot_y_offset: as :class:`LiveTrial`.
    """

    def __init__(
        self,
        grid: GridMap,
        rng: np.random.Generator,
        *,
        noise: float = 0.004,
        cell_size: float = CELL_SIZE,
        robot_y_offset: float = ROBOT_Y_OFFSET,
    ) -> None:
        self.grid, self.rng, self.noise = grid, rng, noise
        self.cell_size, self.robot_y_offset = cell_size, robot_y_offset
        x, y = grid.robots[0]
        self.robot = (x * cell_size, y * cell_size + robot_y_offset)
        self.pucks = [(fx * cell_size, fy * cell_size) for fx, fy, _ in grid.food]
        self.holding = False
        self.home = set(grid.home)

    def _cell(self, pose: tuple[float, float]) -> tuple[int, int]:
        return round(pose[0] / self.cell_size), round((pose[1] - self.robot_y_offset) / self.cell_size)

    def observe(self) -> dict[str, Any]:
        return {"robot_pose": self.robot, "food_poses": list(self.pucks), "has_food": self.holding}

    def execute(self, action: int, target: tuple[int, int]) -> None:
        if 1 <= action <= 8:
            gx, gy = target[0] * self.cell_size, target[1] * self.cell_size + self.robot_y_offset
            self.robot = (gx + self.rng.normal(0, self.noise), gy + self.rng.normal(0, self.noise))
        elif action == Action.GRAB and not self.holding:
            here = self._cell(self.robot)
            under = [p for p in self.pucks if (round(p[0] / self.cell_size), round(p[1] / self.cell_size)) == here]
            if under and self.rng.random() < 0.9:
                self.pucks.remove(under[0])
                self.holding = True
        elif action == Action.DROP:
            self.holding = False


def run_live_trial(
    trial: LiveTrial, hardware: SimulatedHardware, *, on_step: Callable[[int], None] | None = None
) -> Path:
    """Drive ``trial`` to the end with ``hardware`` (the loop a ROS node would run)."""
    with trial:
        for t in range(trial.scenario.steps):
            d = trial.decide(**hardware.observe())
            hardware.execute(d.action, d.target)
            obs = hardware.observe()
            trial.report(robot_pose=obs["robot_pose"], has_food=obs["has_food"])
            if on_step is not None:
                on_step(t)
        return trial.finish()
