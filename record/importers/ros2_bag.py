"""Import real trials from ROS 2 bags (MCAP, CDR-encoded) into episodes (``world = foraging-real``).

A bag of the air-hockey experiment (dissertation §4.21–4.22; docs/real-trials.md) holds the
robot's motion-capture pose and every puck's as ``geometry_msgs/TransformStamped``, the force
sensor as ``std_msgs/Bool``, and the two commands the robot's decision loop publishes: a waypoint
(``geometry_msgs/Twist``, the target cell centre in metres) for a move and the electromagnet
(``std_msgs/Bool``) for GRAB (on) and DROP (off). Topics, cell size and offsets are options
(:class:`Ros2Topics`, :class:`record.worlds.real.PoseGrid`).

How the bag becomes steps (all in log-time order):

* every command is one decision step; its *observation* is the latest robot pose, puck poses and
  force sensor before it; its *outcome* is the state at the next command or ``settle`` seconds
  after it, whichever comes first (the original gives a move at most 5 s, then 1 s for the sensor);
* a waypoint at the robot's own rounded cell is the original's give-up re-target of the move it
  follows, and the first electromagnet *off* right after an *on* while the force sensor reads false
  is the release of a failed grab: both belong to the step before and are counted, not stepped;
* a move's action is the direction from the observed cell to the waypoint's cell (a target more
  than one cell away is counted as ``irregular_moves`` and takes the direction's sign);
* STAY publishes nothing, so the decision loop's STAY steps are not in a bag and cannot be
  recovered — an imported trial holds only the steps that commanded something;
* a pause of more than ``trial_gap`` seconds between commands (the operator resetting the table)
  starts a new trial, as does reaching ``steps_per_trial`` steps;
* battery, rewards and events follow the real interface's rules (:mod:`record.worlds.real`);
  the AT&E memories are not in a bag, so ``memory`` is null.

Nothing is dropped silently. A missing topic, a topic of the wrong type, a bag without a summary
section or a robot pose off the grid is an :class:`~record.errors.ImportSourceError` naming the bag,
topic and log time; with ``off_grid = "drop"`` the steps whose robot pose is off the grid are
dropped instead, and every drop is counted in :class:`ImportReport`, printed by the CLI and stored
in each episode's ``import.json`` attachment. Puck poses off the grid are invisible (the
original's rule) and counted.

Needs the optional ``ros2`` extra (``mcap-ros2-support``).
"""

from __future__ import annotations

import os
import re
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

from policies import DELTAS, Action, HomeArea
from policies.errors import parameter

from ..config.maps import GridMap, load_map
from ..config.resources import resolve_map
from ..config.scenario import AgentGroup, SwarmScenario, scenario_sha256, scenario_toml
from ..episode.confine import regular_file
from ..episode.container.mcap_crc import check_crcs
from ..episode.layout import file_sha256
from ..episode.schema import EPISODE_FORMAT, AgentStep, EpisodeInfo, Event, RealPose, Step
from ..episode.summary import summarize
from ..errors import DatasetPathError, ImportSourceError
from ..version import CODE_VERSION
from ..worlds.real import PoseGrid, real_outcome
from .common import ImportReport, new_episode_path, write_imported_episode

__all__ = ["ImportReport", "Ros2ImportOptions", "Ros2Topics", "import_ros2_bag"]

_NS = 1_000_000_000
_MOVES = {DELTAS[a]: a for a in range(1, 9)}
_TRANSFORM = "geometry_msgs/msg/TransformStamped"
_BOOL = "std_msgs/msg/Bool"
_TWIST = "geometry_msgs/msg/Twist"


@dataclass(frozen=True)
class Ros2Topics:
    """Where the bag keeps each signal (defaults: the original node's names for robot 1).

    Attributes:
        robot_pose: the robot's pose (TransformStamped).
        food_pose: a regular expression matching every puck's pose topic; its first group is the
            puck's index.
        force_sensor: the "holding food" sensor (Bool).
        waypoint: the move command (Twist; ``linear.x``, ``linear.y`` in metres).
        electromagnet: the grab/drop command (Bool).
    """

    robot_pose: str = "/vicon/turtle1/turtle1"
    food_pose: str = r"/vicon/food(\d+)/food\1"
    force_sensor: str = "/turtle1/force_sensor"
    waypoint: str = "/turtle1/waypoint"
    electromagnet: str = "/turtle1/electromag"


@dataclass(frozen=True)
class Ros2ImportOptions:
    """How bags become episodes.

    Attributes:
        map: the grid (a bundled map name or a map file): size and home cells.
        study, arm: where the episodes go (``OUT/<study>/episodes/<arm>/trial-NNNNNN.mcap``).
        first_trial: index of the first trial written.
        topics: the bag's topic names.
        poses: metric pose ↔ cell conversion (0.0465 m per cell, −0.0254 m robot y offset).
        battery_size, perception_range, personality: the robot's settings, recorded in the
            episode's scenario (the air-hockey experiment: 60, 5, 16).
        trial_gap: seconds without a command that start a new trial.
        steps_per_trial: start a new trial after this many steps (None: no limit).
        settle: seconds after a command at which its outcome is read, unless a command comes first.
        off_grid: what a robot pose off the grid does: ``error`` or ``drop`` the step (counted).
        unchecked_crcs: import a bag whose writer left CRCs 0 (its content then cannot be checked;
            refused by default — the writers of ROS 2 bags compute them).
    """

    map: str = "40x20-air-hockey"
    study: str = "real"
    arm: str = "real"
    first_trial: int = 0
    topics: Ros2Topics = field(default_factory=Ros2Topics)
    poses: PoseGrid = field(default_factory=PoseGrid)
    battery_size: int = 60
    perception_range: int = 5
    personality: int = 16
    trial_gap: float = 30.0
    steps_per_trial: int | None = None
    settle: float = 6.0
    off_grid: Literal["error", "drop"] = "error"
    unchecked_crcs: bool = False

    def __post_init__(self) -> None:
        if not self.settle > 0:
            raise ValueError(f"settle must be positive, got {self.settle}")
        if not self.trial_gap > self.settle:
            raise ValueError(f"trial_gap ({self.trial_gap} s) must be longer than settle ({self.settle} s)")
        if self.steps_per_trial is not None and self.steps_per_trial < 1:
            raise ValueError(f"steps_per_trial must be at least 1, got {self.steps_per_trial}")
        if self.off_grid not in ("error", "drop"):
            raise ValueError(f"off_grid must be 'error' or 'drop', got {self.off_grid!r}")


@dataclass
class _State:
    robot: tuple[float, float] | None = None
    food: dict[int, tuple[float, float]] = field(default_factory=dict)
    sensor: bool | None = None


@dataclass
class _Step:
    time: int
    kind: str  # move | grab | drop
    target: tuple[int, int] | None
    robot: tuple[float, float]
    food: list[tuple[float, float]]
    sensor: bool
    deadline: int
    outcome: tuple[tuple[float, float], bool] | None = None
    released: bool = False  # a failed grab's magnet-off was seen


def _normal_type(name: str) -> str:
    # ROS 2 bags name types pkg/msg/Type; some tools write pkg/Type.
    parts = name.split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else name


class _Bag:
    """The bag's channels, checked against the options before any message is read."""

    def __init__(self, path: Path, topics: Ros2Topics, reader: Any) -> None:
        self.path = path
        summary = reader.get_summary()
        if summary is None:
            raise ImportSourceError(
                path, "the bag has no summary section (an interrupted recording?); `mcap recover` rebuilds it"
            )
        self.types: dict[str, str] = {}
        self.encodings: dict[str, str] = {}
        for channel in summary.channels.values():
            schema = summary.schemas.get(channel.schema_id)
            self.types[channel.topic] = _normal_type(schema.name) if schema is not None else ""
            self.encodings[channel.topic] = channel.message_encoding
        try:
            pattern = re.compile(topics.food_pose)
        except re.error as exc:
            raise ImportSourceError(
                path, f"the food topic pattern {topics.food_pose!r} is not a regex: {exc}"
            ) from None
        if pattern.groups < 1:
            raise ImportSourceError(path, f"the food topic pattern {topics.food_pose!r} needs a group for the index")
        self.food: dict[str, int] = {}
        for topic in self.types:
            m = pattern.fullmatch(topic)
            if m is not None:
                self.food[topic] = int(m.group(1))
        present = ", ".join(sorted(self.types)) or "none"
        wanted = {
            topics.robot_pose: _TRANSFORM,
            topics.force_sensor: _BOOL,
            topics.waypoint: _TWIST,
            topics.electromagnet: _BOOL,
        }
        for topic, typ in wanted.items():
            if topic not in self.types:
                raise ImportSourceError(path, f"missing topic {topic} ({typ}); the bag has: {present}")
        if not self.food:
            raise ImportSourceError(
                path, f"no topic matches the food pose pattern {topics.food_pose!r}; the bag has: {present}"
            )
        wanted.update(dict.fromkeys(self.food, _TRANSFORM))
        for topic, typ in wanted.items():
            if self.types[topic] != typ:
                raise ImportSourceError(path, f"has type {self.types[topic]!r}, expected {typ!r}", topic=topic)
            if self.encodings[topic] != "cdr":
                raise ImportSourceError(
                    path, f"has message encoding {self.encodings[topic]!r}, expected 'cdr'", topic=topic
                )
        self.wanted = list(wanted)
        self.counts = {
            f"messages {t}": summary.statistics.channel_message_counts.get(c, 0)
            for c, ch in summary.channels.items()
            for t in [ch.topic]
            if t in wanted
        }


def _segment(path: Path, options: Ros2ImportOptions, counts: Counter[str]) -> list[list[_Step]]:
    """Cut the bag's message stream into trials of decision steps."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    topics, poses = options.topics, options.poses
    settle = int(options.settle * _NS)
    gap = int(options.trial_gap * _NS)
    trials: list[list[_Step]] = []
    current: list[_Step] = []
    state = _State()
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        bag = _Bag(path, topics, reader)
        counts.update(bag.counts)

        def settle_due(now: int) -> None:
            if current and current[-1].outcome is None and current[-1].deadline <= now:
                take_outcome()

        def take_outcome() -> None:
            assert state.robot is not None and state.sensor is not None
            current[-1].outcome = (state.robot, state.sensor)

        def command(t: int, kind: str, target: tuple[int, int] | None) -> None:
            nonlocal current
            if state.robot is None or state.sensor is None:
                counts["commands before the first robot pose and sensor reading (dropped)"] += 1
                return
            cell = poses.robot_cell(*state.robot)
            prev = current[-1] if current else None
            if prev is not None and t - prev.time > gap:
                trials.append(current)
                current, prev = [], None
            if kind == "move" and target == cell:
                counts["waypoint re-targets of the robot's own cell (part of the step before)"] += 1
                return
            if kind == "release":
                if prev is not None and prev.kind == "grab" and not prev.released and not state.sensor:
                    prev.released = True
                    counts["electromagnet releases after a failed grab (part of the step before)"] += 1
                    return
                kind = "drop"
            if prev is not None and prev.outcome is None:
                take_outcome()
            if options.steps_per_trial is not None and len(current) == options.steps_per_trial:
                trials.append(current)
                current = []
            food = [state.food[i] for i in sorted(state.food)]
            current.append(_Step(t, kind, target, state.robot, food, state.sensor, t + settle))

        for _schema, channel, message, ros in reader.iter_decoded_messages(topics=bag.wanted, log_time_order=True):
            t = message.log_time
            settle_due(t)
            topic = channel.topic
            if topic == topics.robot_pose or topic in bag.food:
                tr = ros.transform.translation
                pose = (float(tr.x), float(tr.y))
                if topic == topics.robot_pose:
                    state.robot = pose
                else:
                    state.food[bag.food[topic]] = pose
            elif topic == topics.force_sensor:
                state.sensor = bool(ros.data)
            elif topic == topics.waypoint:
                command(t, "move", poses.waypoint_cell(float(ros.linear.x), float(ros.linear.y)))
            elif topic == topics.electromagnet:
                command(t, "grab" if ros.data else "release", None)
        if current:
            if current[-1].outcome is None:
                take_outcome()
            trials.append(current)
    return trials


def _action(step: _Step, cell: tuple[int, int], counts: Counter[str]) -> int:
    if step.kind == "grab":
        return Action.GRAB
    if step.kind == "drop":
        return Action.DROP
    assert step.target is not None
    dx, dy = step.target[0] - cell[0], step.target[1] - cell[1]
    if abs(dx) > 1 or abs(dy) > 1:
        counts["irregular moves (waypoint more than one cell away; direction kept)"] += 1
    return _MOVES[((dx > 0) - (dx < 0), (dy > 0) - (dy < 0))]


def _scenario(options: Ros2ImportOptions, steps: int) -> SwarmScenario:
    return SwarmScenario(
        map=options.map,
        agents=[AgentGroup(personality=options.personality, count=1)],  # type: ignore[arg-type]
        steps=steps,
        battery_size=options.battery_size,
        perception_range=options.perception_range,
        food_pushing=False,
        true_model="real robot",
    )


def import_ros2_bag(bag: Path, out: Path, options: Ros2ImportOptions | None = None) -> ImportReport:
    """Import one ROS 2 MCAP bag as one or more ``foraging-real`` episodes under ``out``.

    Raises:
        ImportSourceError: the bag cannot be read as the options describe (naming topic and time),
            or an episode to write already exists.
    """
    try:
        import mcap_ros2  # noqa: F401
    except ImportError:  # pragma: no cover - depends on the environment
        raise ImportSourceError(
            bag, "reading ROS 2 bags needs mcap-ros2-support: pip install 'groundhog[ros2]'"
        ) from None
    options = options or Ros2ImportOptions()
    bag = Path(bag)
    try:
        fd, size = regular_file(bag)  # a FIFO or device is refused without waiting
    except FileNotFoundError:
        raise ImportSourceError(bag, "no such file") from None
    except (DatasetPathError, OSError) as exc:
        raise ImportSourceError(bag, getattr(exc, "detail", None) or f"cannot read: {exc}") from None
    os.close(fd)
    grid: GridMap = load_map(resolve_map(options.map))
    report = ImportReport(bag, file_sha256(bag))
    counts = report.counts
    with open(bag, "rb") as f:
        crcs = check_crcs(f, size)
    if crcs.error is not None:
        raise ImportSourceError(bag, f"not imported: {crcs.error}")
    # A data section or summary without CRC is the mcap writers' default (the chunks carry their own);
    # a chunk or attachment without one holds content nothing can check.
    content = [r for r in crcs.unchecked if r.startswith(("the chunk", "the attachment"))]
    if content and not options.unchecked_crcs:
        raise ImportSourceError(
            bag,
            f"not imported: {content[0]} has no CRC (0: not computed), so its content cannot be checked "
            f"({len(content)} such record(s)); {parameter('unchecked_crcs')} imports it anyway",
        )
    if crcs.unchecked:
        counts["records whose writer left the CRC 0 (content not checked)"] += len(crcs.unchecked)
    try:
        trials = _segment(bag, options, counts)
    except ImportSourceError:
        raise
    except Exception as exc:  # the mcap reader's own errors: bad magic, CRC, truncated records
        raise ImportSourceError(bag, f"cannot read the bag: {type(exc).__name__}: {exc}") from None
    inside = lambda c: 0 <= c[0] < grid.width and 0 <= c[1] < grid.height  # noqa: E731
    home = HomeArea(grid.home)
    planned: list[tuple[Path, list[_Step]]] = []
    for steps in trials:
        kept = []
        for s in steps:
            assert s.outcome is not None
            for pose in (s.robot, s.outcome[0]):
                cell = options.poses.robot_cell(*pose)
                if not inside(cell):
                    if options.off_grid == "error":
                        raise ImportSourceError(
                            bag,
                            f"robot pose ({pose[0]:.4f}, {pose[1]:.4f}) m is cell {cell}, "
                            f"outside the {grid.width}x{grid.height} grid of map {grid.name!r} "
                            f"({parameter('off_grid')} drop drops such steps)",
                            topic=options.topics.robot_pose,
                            log_time=s.time,
                        )
                    counts["steps dropped: robot pose off the grid"] += 1
                    break
            else:
                kept.append(s)
        if not kept:
            counts["trials dropped: no step left"] += 1
            continue
        trial = options.first_trial + len(planned)
        planned.append((new_episode_path(bag, out, options.study, options.arm, trial), kept))
    built = [
        _build_trial(path, trial_index, steps, grid, home, options, report)
        for trial_index, (path, steps) in enumerate(planned, start=options.first_trial)
    ]
    counts["trials"] = len(built)
    for built_trial in built:
        report.episodes.append(built_trial.write(dict(counts)))
    return report


@dataclass
class _Trial:
    path: Path
    info: EpisodeInfo
    attachments: dict[str, tuple[str, bytes]]
    poses: list[RealPose]
    records: list[Step]
    events: list[Any]
    summary: Any
    note: dict[str, Any]

    def write(self, counts: dict[str, int]) -> Path:
        by_step: dict[int, list[Any]] = {}
        for e in self.events:
            by_step.setdefault(e.step, []).append(e)
        steps = [
            [("/real/pose", pose), *(("/events", e) for e in by_step.get(k, [])), ("/step", record)]
            for k, (pose, record) in enumerate(zip(self.poses, self.records, strict=True))
        ]
        note = {**self.note, "counts": counts}
        return write_imported_episode(self.path, self.info, self.attachments, steps, self.summary, note)


def _build_trial(
    path: Path,
    trial: int,
    steps: list[_Step],
    grid: GridMap,
    home: HomeArea,
    options: Ros2ImportOptions,
    report: ImportReport,
) -> _Trial:
    counts = report.counts
    poses = options.poses
    scenario = _scenario(options, len(steps))
    text = scenario_toml(scenario)
    info = EpisodeInfo(
        format=EPISODE_FORMAT,
        episode_id=f"{options.study}/{options.arm}/{trial:06d}",
        study=options.study,
        arm=options.arm,
        group=options.arm,
        column="real",
        world="foraging-real",
        policy="ate" if options.personality >= 16 else "ate-baseline",
        true_model=scenario.true_model,
        trial=trial,
        seed_entropy=0,
        spawn_key=[0, trial],
        steps=len(steps),
        agents=1,
        code_version=CODE_VERSION,
        scenario_sha256=scenario_sha256(text),
        source=f"ros2-bag:{report.source.name} sha256:{report.sha256}",
    )
    records: list[Step] = []
    events: list[Event] = []
    battery = options.battery_size - 1
    puck_off = 0
    for k, s in enumerate(steps):
        assert s.outcome is not None
        cell = poses.robot_cell(*s.robot)
        after = poses.robot_cell(*s.outcome[0])
        action = _action(s, cell, counts)
        out = real_outcome(
            step=k,
            agent=0,
            cell=cell,
            action=action,
            had_food=s.sensor,
            battery=battery,
            cell_after=after,
            has_food_after=s.outcome[1],
            battery_size=options.battery_size,
            at_home=home.contains,
        )
        puck_off += sum(
            1 for p in s.food if not (0 <= (c := poses.food_cell(*p))[0] < grid.width and 0 <= c[1] < grid.height)
        )
        records.append(
            Step(
                step=k,
                agents=[
                    AgentStep(
                        id=0,
                        x=cell[0],
                        y=cell[1],
                        has_food=s.sensor,
                        battery=battery,
                        heading=0,
                        task=None,
                        action=action,
                        reward=out.reward,
                        personality=options.personality,
                    )
                ],
            )
        )
        events.extend(out.events)
        battery = out.battery
    last = steps[-1]
    assert last.outcome is not None
    final_cell = poses.robot_cell(*last.outcome[0])
    if puck_off:
        counts["puck poses off the grid (invisible, as in the original)"] += puck_off
    note = {
        "source": info.source,
        "options": asdict(options),
        "first_command_log_time": steps[0].time,
        "last_command_log_time": last.time,
    }
    attachments = {
        "scenario.toml": ("application/toml", text.encode()),
        "map.txt": ("text/plain", grid.to_text().encode()),
    }
    summary = summarize(records, events, [(final_cell[0], final_cell[1], last.outcome[1], battery)], home)
    real_poses = [
        RealPose(step=k, robot_x=s.robot[0], robot_y=s.robot[1], food=[[x, y] for x, y in s.food])
        for k, s in enumerate(steps)
    ]
    return _Trial(path, info, attachments, real_poses, records, events, summary, note)
