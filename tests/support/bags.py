"""ROS 2 bags for the importer tests, written as a ROS 2 recorder writes them (MCAP, CDR).

:func:`record_bag` drives a live trial (the AT&E policy deciding, a noisy stand-in robot acting)
and publishes what the original air-hockey node and its motion capture would: poses at 10 Hz,
the force sensor, a waypoint per move, the electromagnet per GRAB/DROP (and the release of a
failed grab), sometimes the give-up re-target of a move. It returns which live steps published a
command — the steps an importer can recover.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap_ros2.writer import Writer

from policies import Action
from record.run import LiveTrial
from record.worlds.real import PoseGrid

_TIME = """int32 sec
uint32 nanosec"""
_HEADER = f"""builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
{_TIME}"""
_VECTOR3 = """float64 x
float64 y
float64 z"""
TRANSFORM_STAMPED = f"""std_msgs/Header header
string child_frame_id
Transform transform
================================================================================
MSG: std_msgs/Header
{_HEADER}
================================================================================
MSG: geometry_msgs/Transform
Vector3 translation
Quaternion rotation
================================================================================
MSG: geometry_msgs/Vector3
{_VECTOR3}
================================================================================
MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1"""
TWIST = f"""Vector3 linear
Vector3 angular
================================================================================
MSG: geometry_msgs/Vector3
{_VECTOR3}"""
BOOL = "bool data"

NS = 1_000_000_000
STEP = 2 * NS  # one decision step every 2 s
T0 = 1_700_000_000 * NS


class BagWriter:
    """A thin typed layer over mcap-ros2-support's writer."""

    def __init__(self, path: Path, **writer_options: Any) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(path, "wb")  # noqa: SIM115 - closed in close()
        self.w = Writer(self._file, **writer_options)
        self.transform = self.w.register_msgdef("geometry_msgs/msg/TransformStamped", TRANSFORM_STAMPED)
        self.twist = self.w.register_msgdef("geometry_msgs/msg/Twist", TWIST)
        self.bool = self.w.register_msgdef("std_msgs/msg/Bool", BOOL)

    def pose(self, topic: str, child: str, x: float, y: float, t: int) -> None:
        msg = {
            "header": {"stamp": {"sec": t // NS, "nanosec": t % NS}, "frame_id": "world"},
            "child_frame_id": child,
            "transform": {"translation": {"x": x, "y": y, "z": 0.0}, "rotation": {"x": 0, "y": 0, "z": 0, "w": 1.0}},
        }
        self.w.write_message(topic, self.transform, msg, log_time=t)

    def flag(self, topic: str, value: bool, t: int) -> None:
        self.w.write_message(topic, self.bool, {"data": value}, log_time=t)

    def waypoint(self, topic: str, x: float, y: float, t: int) -> None:
        zero = {"x": 0.0, "y": 0.0, "z": 0.0}
        self.w.write_message(topic, self.twist, {"linear": {"x": x, "y": y, "z": 0.0}, "angular": zero}, log_time=t)

    def close(self) -> None:
        self.w.finish()
        self._file.close()


@dataclass
class Table:
    """The stand-in robot and pucks (indexed as motion capture names them)."""

    poses: PoseGrid
    robot: tuple[float, float]
    pucks: dict[int, tuple[float, float]]
    home: set[tuple[int, int]]
    rng: np.random.Generator
    holding: int | None = None
    noise: float = 0.004
    removed: set[int] = field(default_factory=set)

    def cell(self) -> tuple[int, int]:
        return self.poses.robot_cell(*self.robot)

    def visible(self) -> list[tuple[float, float]]:
        return [p for i, p in sorted(self.pucks.items()) if i != self.holding and i not in self.removed]


def record_bag(
    bag: BagWriter,
    trial: LiveTrial,
    *,
    start: int = T0,
    seed: int = 0,
    skip_topics: tuple[str, ...] = (),
    off_grid_step: int | None = None,
    initialise: bool = True,
) -> tuple[list[int], int]:
    """Drive ``trial`` from ``start`` (ns) and publish its messages to ``bag``.

    Returns the indexes of the live steps that published a command, and the time after the trial.
    ``off_grid_step`` publishes, before that step's decision, a robot pose off the table.
    """
    grid, poses = trial.grid, trial.poses
    rng = np.random.default_rng(seed)
    published: list[int] = []
    x0, y0 = grid.robots[0]
    table = Table(
        poses,
        poses.cell_pose((x0, y0)),
        {i + 1: (fx * poses.cell_size, fy * poses.cell_size) for i, (fx, fy, _h) in enumerate(grid.food)},
        set(grid.home),
        rng,
    )

    def emit(t: int, off_table: bool = False) -> None:
        rx, ry = table.robot
        if "/vicon/turtle1/turtle1" not in skip_topics:
            bag.pose("/vicon/turtle1/turtle1", "turtle1", -0.5 if off_table else rx, ry, t)
        for i, (px, py) in sorted(table.pucks.items()):
            if i == table.holding:
                px, py = rx, ry - poses.robot_y_offset
            elif i in table.removed:
                px, py = -1.0, -1.0  # off the table: the human took it away
            bag.pose(f"/vicon/food{i}/food{i}", f"food{i}", px, py, t + 1000)
        if "/turtle1/force_sensor" not in skip_topics:
            bag.flag("/turtle1/force_sensor", table.holding is not None, t + 2000)

    with trial:
        if initialise:  # what the node publishes once when it starts
            bag.flag("/turtle1/use_waypoint", True, start - 2)
            bag.flag("/turtle1/electromag", False, start - 1)
        for k in range(trial.scenario.steps):
            t = start + k * STEP
            emit(t, k == off_grid_step)
            d = trial.decide(robot_pose=table.robot, food_poses=table.visible(), has_food=table.holding is not None)
            battery = trial.world.robots[0].battery
            cmd = t + 10_000_000
            cell = table.cell()
            if 1 <= d.action <= 8 and d.target != cell and battery > 0:
                if "/turtle1/waypoint" not in skip_topics:
                    bag.waypoint("/turtle1/waypoint", *poses.cell_pose(d.target), cmd)
                published.append(k)
                gx, gy = poses.cell_pose(d.target)
                table.robot = (gx + rng.normal(0, table.noise), gy + rng.normal(0, table.noise))
                emit(cmd + NS // 2)
                if rng.random() < 0.1 and "/turtle1/waypoint" not in skip_topics:
                    # the original's give-up re-target (to the cell now under the robot)
                    bag.waypoint("/turtle1/waypoint", *poses.cell_pose(table.cell()), cmd + NS)
            elif d.action == Action.GRAB and battery > 0:
                bag.flag("/turtle1/electromag", True, cmd)
                published.append(k)
                if table.holding is None:
                    under = [
                        i
                        for i, p in sorted(table.pucks.items())
                        if i not in table.removed and poses.food_cell(*p) == cell
                    ]
                    if under and rng.random() < 0.9:
                        table.holding = under[0]
                emit(cmd + NS // 2)
                if table.holding is None:
                    bag.flag("/turtle1/electromag", False, cmd + NS)  # failed grab: magnet off again
            elif d.action == Action.DROP:
                bag.flag("/turtle1/electromag", False, cmd)
                published.append(k)
                if table.holding is not None:
                    i = table.holding
                    table.pucks[i] = (table.robot[0], table.robot[1] - poses.robot_y_offset)
                    table.holding = None
                    if cell in table.home:
                        table.removed.add(i)
                emit(cmd + NS // 2)
            trial.report(robot_pose=table.robot, has_food=table.holding is not None)
        end = start + trial.scenario.steps * STEP
        emit(end)
        trial.finish()
    return published, end


def sample_bag(path: Path, live: Path, steps: int = 120) -> list[int]:
    """The bag shipped as ``data/ros2/sample-run.mcap``: ``steps`` live steps of air-hockey-sim's
    ``baseline-air`` arm at seed 3, the stand-in robot's noise drawn at seed 0. Returns the
    commanded steps (see :func:`record_bag`)."""
    import msgspec

    from record.config import load_study, resolve_study

    arm = load_study(resolve_study("air-hockey-sim")).arm("baseline-air")
    trial = LiveTrial(live, grid=arm.grid, scenario=msgspec.structs.replace(arm.scenario, steps=steps), seed=3)
    bag = BagWriter(path)
    published, _ = record_bag(bag, trial)
    bag.close()
    return published
