"""Real trials: the live recorder writes valid ``foraging-real`` episodes, crash-safely."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from record.config import load_study
from record.episode import check_episode, read_episode, salvage_episode
from record.run import LiveTrial, SimulatedHardware, run_live_trial
from replay.errors import ReplayError
from replay.verify import verify_episode
from tests.conftest import REPO, STUDIES


def _trial(path: Path, steps: int = 200) -> tuple[LiveTrial, SimulatedHardware]:
    import msgspec

    arm = load_study(STUDIES / "air-hockey-sim.toml").arm("baseline-air")
    scenario = msgspec.structs.replace(arm.scenario, steps=steps)
    return LiveTrial(path, grid=arm.grid, scenario=scenario, seed=3), SimulatedHardware(
        arm.grid, np.random.default_rng(5)
    )


def test_live_trial_writes_a_valid_real_episode(tmp_path):
    trial, hardware = _trial(tmp_path / "real" / "trial-000000.mcap", steps=120)
    path = run_live_trial(trial, hardware)
    ep = check_episode(path)
    assert ep.info.world == "foraging-real" and ep.summary.steps_run == 120
    poses = [m for _, _, m in ep.messages(["/real/pose"])]
    steps = ep.steps()
    assert len(poses) == 120
    for pose, step in zip(poses, steps, strict=True):
        a = step.agents[0]
        assert (a.x, a.y) == trial.robot_cell(pose.robot_x, pose.robot_y)
    assert sum(s.agents[0].reward for s in steps) == ep.summary.agents[0].U
    with pytest.raises(ReplayError, match="real trial cannot be re-simulated"):
        verify_episode(path)


def test_pose_conversion_uses_the_robot_offset():
    trial, _ = _trial(Path("/nonexistent/x.mcap"))
    assert trial.robot_cell(19 * 0.0465, 5 * 0.0465 - 0.0254) == (19, 5)
    assert trial.food_cell(3 * 0.0465, 12 * 0.0465) == (3, 12)
    assert trial.cell_pose((19, 5)) == pytest.approx((19 * 0.0465, 5 * 0.0465 - 0.0254))


def test_protocol_errors_are_clear(tmp_path):
    trial, hardware = _trial(tmp_path / "p.mcap")
    with trial:
        with pytest.raises(RuntimeError, match="decide\\(\\) before report"):
            trial.report(robot_pose=(0.0, 0.0), has_food=False)
        trial.decide(**hardware.observe())
        with pytest.raises(RuntimeError, match="report\\(\\) the outcome"):
            trial.decide(**hardware.observe())
        with pytest.raises(ValueError, match="outside the 40x20 grid"):
            trial._pending = None
            trial.decide(robot_pose=(10.0, 10.0), food_poses=[], has_food=False)


CRASHING_LOOP = """
import sys, numpy as np, msgspec
from pathlib import Path
from record.run import LiveTrial, SimulatedHardware
from record.config import load_study
arm = load_study(Path(sys.argv[1])).arm("baseline-air")
trial = LiveTrial(Path(sys.argv[2]), grid=arm.grid, scenario=arm.scenario, seed=3)
hw = SimulatedHardware(arm.grid, np.random.default_rng(5))
with trial:
    for t in range(200):
        d = trial.decide(**hw.observe())
        hw.execute(d.action, d.target)
        o = hw.observe()
        trial.report(robot_pose=o["robot_pose"], has_food=o["has_food"])
        if t == 80:
            print("step 80 done", flush=True)
            import time; time.sleep(60)
"""


def test_a_live_trial_killed_midway_is_salvageable(tmp_path):
    path = tmp_path / "crash" / "trial-000000.mcap"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(
        [sys.executable, "-c", CRASHING_LOOP, str(STUDIES / "air-hockey-sim.toml"), str(path)],
        env=env,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout.readline().strip() == "step 80 done"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    partial = path.with_name(path.name + ".partial")
    assert partial.exists() and not path.exists()
    s = salvage_episode(partial)
    assert s.steps == 81  # steps 0..80 finished and fsynced: each with its outcome (/real/outcome), none lost
    from record.episode import salvage_to_episode

    out, _ = salvage_to_episode(partial)
    ep = read_episode(out)
    assert ep.summary.salvaged and ep.info.world == "foraging-real"
    time.sleep(0)
