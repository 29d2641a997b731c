"""The ROS 2 bag importer: bags written as a ROS 2 recorder writes them become valid episodes."""

from __future__ import annotations

import json
from pathlib import Path

import msgspec
import pytest

from record.config import load_study
from record.episode import GrabEvent, check_episode, read_episode
from record.errors import ImportSourceError
from record.importers import Ros2ImportOptions, Ros2Topics, import_ros2_bag
from record.run import LiveTrial
from tests.conftest import STUDIES
from tests.support.bags import NS, BagWriter, record_bag, sample_bag


def _live(path: Path, steps: int, seed: int = 3) -> LiveTrial:
    arm = load_study(STUDIES / "air-hockey-sim.toml").arm("baseline-air")
    scenario = msgspec.structs.replace(arm.scenario, steps=steps)
    return LiveTrial(path, grid=arm.grid, scenario=scenario, seed=seed)


def _bag(tmp_path: Path, steps: int = 200, writer: dict | None = None, **kw) -> tuple[Path, LiveTrial, list[int]]:
    path = tmp_path / "run.mcap"
    bag = BagWriter(path, **(writer or {}))
    live = _live(tmp_path / "live" / "trial-000000.mcap", steps)
    published, _ = record_bag(bag, live, **kw)
    bag.close()
    return path, live, published


FIELDS = ("x", "y", "has_food", "battery", "action", "reward")


def test_a_bag_imports_into_the_live_trials_commanded_steps(tmp_path):
    bag, live, published = _bag(tmp_path)
    report = import_ros2_bag(bag, tmp_path / "out")
    assert len(report.episodes) == 1
    ep = check_episode(report.episodes[0])
    assert ep.info.world == "foraging-real" and ep.info.content == "full"
    assert ep.info.source.startswith("ros2-bag:run.mcap sha256:")
    live_steps = read_episode(live.writer.path).steps()
    expected = [live_steps[k].agents[0] for k in published]
    got = [s.agents[0] for s in ep.steps()]
    assert len(got) == len(published) > 50
    for k, (a, b) in enumerate(zip(got, expected, strict=True)):
        assert [getattr(a, f) for f in FIELDS] == [getattr(b, f) for f in FIELDS], f"step {k}"
    # The live trial's reward came from the same steps plus STAYs (reward 0) and unpublished moves.
    assert ep.summary.agents[0].food_delivered == read_episode(live.writer.path).summary.agents[0].food_delivered
    assert ep.summary.agents[0].food_delivered > 0
    counts = report.counts
    assert counts["trials"] == 1
    assert counts["waypoint re-targets of the robot's own cell (part of the step before)"] > 0
    failed = [e for _, _, e in ep.messages(["/events"]) if isinstance(e, GrabEvent) and not e.success]
    # every failed grab on the table turns the magnet off again: one release per failed grab, none counted twice
    assert counts["electromagnet releases after a failed grab (part of the step before)"] == len(failed) > 0
    poses = [m for _, _, m in ep.messages(["/real/pose"])]
    assert len(poses) == len(got) and len(poses[0].food) == 10
    note = json.loads(ep.attachments["import.json"])
    assert note["counts"]["trials"] == 1 and note["options"]["poses"]["cell_size"] == 0.0465


def test_trials_are_split_at_pauses_and_step_limits(tmp_path):
    path = tmp_path / "two.mcap"
    bag = BagWriter(path)
    first, end = record_bag(bag, _live(tmp_path / "a" / "t.mcap", 40))
    second, _ = record_bag(
        bag, _live(tmp_path / "b" / "t.mcap", 40, seed=4), start=end + 120 * NS, seed=1, initialise=False
    )
    bag.close()
    report = import_ros2_bag(path, tmp_path / "out", Ros2ImportOptions(arm="air"))
    lengths = [check_episode(p).info.steps for p in report.episodes]
    assert lengths == [len(first), len(second)]
    assert [p.name for p in report.episodes] == ["trial-000000.mcap", "trial-000001.mcap"]
    capped = import_ros2_bag(path, tmp_path / "out2", Ros2ImportOptions(steps_per_trial=10))
    assert all(check_episode(p).info.steps <= 10 for p in capped.episodes)
    assert sum(check_episode(p).info.steps for p in capped.episodes) == len(first) + len(second)
    with pytest.raises(ImportSourceError, match="exists; import into another arm"):
        import_ros2_bag(path, tmp_path / "out", Ros2ImportOptions(arm="air"))


@pytest.mark.parametrize(
    ("skip", "message"),
    [
        ("/turtle1/force_sensor", "missing topic /turtle1/force_sensor \\(std_msgs/msg/Bool\\)"),
        ("/vicon/turtle1/turtle1", "missing topic /vicon/turtle1/turtle1"),
        ("/turtle1/waypoint", "missing topic /turtle1/waypoint"),
    ],
)
def test_a_missing_topic_is_a_clear_error(tmp_path, skip, message):
    bag, _, _ = _bag(tmp_path, steps=20, skip_topics=(skip,))
    with pytest.raises(ImportSourceError, match=message):
        import_ros2_bag(bag, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_other_topic_names_and_wrong_types(tmp_path):
    bag, _, _ = _bag(tmp_path, steps=20)
    with pytest.raises(ImportSourceError, match="no topic matches the food pose pattern"):
        import_ros2_bag(bag, tmp_path / "out", Ros2ImportOptions(topics=Ros2Topics(food_pose=r"/puck(\d+)")))
    wrong = Ros2Topics(force_sensor="/vicon/food1/food1", food_pose=r"/vicon/food([2-9]|10)/food\1")
    with pytest.raises(
        ImportSourceError, match=r"/vicon/food1/food1: has type .*TransformStamped.*expected 'std_msgs/msg/Bool'"
    ):
        import_ros2_bag(bag, tmp_path / "out", Ros2ImportOptions(topics=wrong))


def test_off_grid_robot_poses_error_or_are_dropped_and_counted(tmp_path):
    _, _, published = _bag(tmp_path / "first", steps=60)
    bag, _, again = _bag(tmp_path, steps=60, off_grid_step=published[20])  # same run, one pose off the table
    assert again == published
    with pytest.raises(ImportSourceError, match=r"/vicon/turtle1/turtle1 at log_time .* outside the 40x20 grid"):
        import_ros2_bag(bag, tmp_path / "out")
    report = import_ros2_bag(bag, tmp_path / "out", Ros2ImportOptions(off_grid="drop"))
    dropped = report.counts["steps dropped: robot pose off the grid"]
    assert 1 <= dropped <= 2
    assert check_episode(report.episodes[0]).info.steps == len(published) - dropped
    assert "steps dropped: robot pose off the grid: " in "\n".join(report.lines())


def test_pucks_off_the_grid_are_counted_not_food(tmp_path):
    bag, _, _ = _bag(tmp_path)
    report = import_ros2_bag(bag, tmp_path / "out")
    ep = check_episode(report.episodes[0])
    if ep.summary.agents[0].food_delivered:  # a delivered puck is taken off the table
        assert report.counts["puck poses off the grid (invisible, as in the original)"] > 0


def test_not_a_bag(tmp_path):
    path = tmp_path / "x.mcap"
    path.write_bytes(b"not an mcap file at all")
    with pytest.raises(ImportSourceError, match="not an MCAP file"):
        import_ros2_bag(path, tmp_path / "out")
    with pytest.raises(ImportSourceError, match="no such file"):
        import_ros2_bag(tmp_path / "nope.mcap", tmp_path / "out")


def test_options_are_checked():
    with pytest.raises(ValueError, match="trial_gap"):
        Ros2ImportOptions(trial_gap=1.0)
    with pytest.raises(ValueError, match="off_grid"):
        Ros2ImportOptions(off_grid="clamp")  # type: ignore[arg-type]


def test_imported_real_trials_replay_as_virtual_agents(tmp_path):
    from record.run import load_virtual_swarm

    bag, _, _ = _bag(tmp_path, steps=120)
    report = import_ros2_bag(bag, tmp_path / "out")
    n = check_episode(report.episodes[0]).info.steps
    ep = read_episode(report.episodes[0])
    swarm = load_virtual_swarm(report.episodes, first_id=1, steps=n, map_text=ep.map_text())
    first = ep.steps()[0].agents[0]
    served = swarm.frame(0)[1][0]
    assert served.virtual and (served.x, served.y, served.battery) == (first.x, first.y, first.battery)


def test_a_tampered_bag_is_refused_naming_the_record(tmp_path):
    """A changed byte inside a chunk keeps the file well-formed; only the chunk's CRC tells."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType

    bag, _, _ = _bag(tmp_path, steps=40, writer={"compression": CompressionType.NONE})
    data = bytearray(bag.read_bytes())
    with open(bag, "rb") as f:
        message = next(m for _s, c, m in make_reader(f).iter_messages() if c.topic == Ros2Topics().waypoint)
    at = data.find(message.data)
    assert at > 0
    data[at + len(message.data) - 1] ^= 0x40  # the last byte of a waypoint's coordinates
    bag.write_bytes(bytes(data))
    with pytest.raises(ImportSourceError, match=r"not imported: CRC mismatch in the chunk at byte \d+"):
        import_ros2_bag(bag, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_a_bag_without_chunk_crcs_is_refused_unless_asked_for(tmp_path):
    """A zeroed chunk CRC hides any change to the chunk's messages: refused, in one line, naming the
    option that imports it anyway (then counted in the report)."""
    import dataclasses

    bag, _, _ = _bag(tmp_path, steps=40, writer={"enable_crcs": False})
    with pytest.raises(ImportSourceError, match=r"not imported: the chunk at byte \d+ has no CRC .* `unchecked_crcs`"):
        import_ros2_bag(bag, tmp_path / "out")
    assert not (tmp_path / "out").exists()
    report = import_ros2_bag(bag, tmp_path / "out", dataclasses.replace(Ros2ImportOptions(), unchecked_crcs=True))
    assert report.counts["records whose writer left the CRC 0 (content not checked)"] >= 1
    assert len(report.episodes) == 1


def test_the_shipped_sample_bag_is_what_its_generator_writes_and_imports(tmp_path):
    """data/ros2/sample-run.mcap (the README's import-ros2 example) imports into the same steps as
    a bag made afresh by tests/support/bags.sample_bag, and those are the live trial's commanded steps."""
    shipped = Path(__file__).parents[2] / "data" / "ros2" / "sample-run.mcap"
    fresh = tmp_path / "sample-run.mcap"
    published = sample_bag(fresh, tmp_path / "live" / "trial-000000.mcap")
    got = []
    for name, bag in (("shipped", shipped), ("fresh", fresh)):
        report = import_ros2_bag(bag, tmp_path / name)
        assert len(report.episodes) == 1
        ep = check_episode(report.episodes[0])
        got.append([[getattr(s.agents[0], f) for f in FIELDS] for s in ep.steps()])
    assert got[0] == got[1] and len(got[0]) == len(published) > 100
    live_steps = read_episode(tmp_path / "live" / "trial-000000.mcap").steps()
    assert got[0] == [[getattr(live_steps[k].agents[0], f) for f in FIELDS] for k in published]
