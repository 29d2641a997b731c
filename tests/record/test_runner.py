"""The Monte Carlo runner: deterministic oracles, byte-identical reruns, resume after a kill."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from record.episode import check_episode, read_episode
from record.errors import RecordError
from record.run import RunOptions, parse_shard, record_study
from tests.conftest import REPO, STUDIES


def u_values(out: Path, study: str, arm: str) -> np.ndarray:
    files = sorted((out / study / "episodes" / arm).glob("*.mcap"))
    return np.array([read_episode(f).summary.agents[0].U for f in files])


def test_mdp_under_t2_scores_minus_1943_every_trial(recorded_fsm_vs_mdp):
    """3 moves, then 97 failed grabs at the nearest north-west food (spec §10.2)."""
    u = u_values(recorded_fsm_vs_mdp, "single-fsm-vs-mdp", "mdp-T2")
    assert len(u) == 40 and np.all(u == -1943)


def test_every_recorded_episode_validates(recorded_fsm_vs_mdp):
    files = sorted((recorded_fsm_vs_mdp / "single-fsm-vs-mdp" / "episodes").rglob("*.mcap"))
    assert len(files) == 9 * 40
    for f in files:
        ep = check_episode(f)
        assert ep.info.steps == 100 and ep.summary.steps_run == 100


def test_mv_is_stuck_and_wmv_escapes_under_t2(tmp_path, mmmdp_voting):
    record_study(
        mmmdp_voting, out=tmp_path, trials=30, arms=["mv-T2", "wmv-T2"], run=RunOptions(workers=1, progress=False)
    )
    mv = u_values(tmp_path, "single-mmmdp-voting", "mv-T2")
    wmv = u_values(tmp_path, "single-mmmdp-voting", "wmv-T2")
    assert np.all(mv == -1943)
    assert np.median(wmv) > np.median(mv)
    assert np.all(wmv > -1943)


def test_same_seed_gives_byte_identical_episodes(tmp_path, fsm_vs_mdp):
    a, b = tmp_path / "a", tmp_path / "b"
    record_study(fsm_vs_mdp, out=a, trials=6, arms=["fsm"], run=RunOptions(workers=1, progress=False))
    record_study(fsm_vs_mdp, out=b, trials=6, arms=["fsm"], run=RunOptions(workers=2, progress=False))
    files = sorted((a / "single-fsm-vs-mdp").rglob("*.mcap"))
    assert len(files) == 18
    for f in files:
        twin = b / f.relative_to(a)
        assert f.read_bytes() == twin.read_bytes(), f


def test_another_seed_gives_other_episodes_and_is_refused_in_place(tmp_path, fsm_vs_mdp):
    record_study(fsm_vs_mdp, out=tmp_path, trials=3, arms=["fsm-T1"], run=RunOptions(workers=1, progress=False))
    with pytest.raises(RecordError, match="recorded with another seed or scenario"):
        record_study(
            fsm_vs_mdp, out=tmp_path, trials=3, arms=["fsm-T1"], seed=99, run=RunOptions(workers=1, progress=False)
        )
    other = tmp_path / "other"
    record_study(fsm_vs_mdp, out=other, trials=3, arms=["fsm-T1"], seed=99, run=RunOptions(workers=1, progress=False))
    ours = (tmp_path / "single-fsm-vs-mdp/episodes/fsm-T1/trial-000000.mcap").read_bytes()
    theirs = (other / "single-fsm-vs-mdp/episodes/fsm-T1/trial-000000.mcap").read_bytes()
    assert ours != theirs


def test_rerun_skips_valid_episodes_and_redoes_broken_ones(tmp_path, fsm_vs_mdp):
    first = record_study(fsm_vs_mdp, out=tmp_path, trials=4, arms=["mdp-T0"], run=RunOptions(workers=1, progress=False))
    assert first.recorded == 4
    arm_dir = tmp_path / "single-fsm-vs-mdp" / "episodes" / "mdp-T0"
    good = (arm_dir / "trial-000002.mcap").read_bytes()
    (arm_dir / "trial-000002.mcap").write_bytes(good[:100])  # damaged
    finished = (arm_dir / "trial-000003.mcap").read_bytes()
    (arm_dir / "trial-000003.mcap").rename(arm_dir / "trial-000003.mcap.partial")  # finished, not committed
    unfinished = arm_dir / "trial-000001.mcap"
    unfinished.rename(arm_dir / "trial-000001.mcap.partial")
    (arm_dir / "trial-000001.mcap.partial").write_bytes(good[:-200])  # cut short by a kill
    again = record_study(fsm_vs_mdp, out=tmp_path, trials=4, arms=["mdp-T0"], run=RunOptions(workers=1, progress=False))
    assert (again.skipped, again.recorded, again.redone, again.recovered) == (2, 2, 1, 1)
    assert (arm_dir / "trial-000002.mcap").read_bytes() == good
    assert (arm_dir / "trial-000003.mcap").read_bytes() == finished  # committed, not recorded again
    assert not list(arm_dir.glob("*.partial"))


def test_shards_partition_the_trials(tmp_path, fsm_vs_mdp):
    for i in range(3):
        record_study(
            fsm_vs_mdp, out=tmp_path, trials=7, arms=["fsm-T0"], run=RunOptions(shard=(i, 3), workers=1, progress=False)
        )
    names = sorted(p.name for p in (tmp_path / "single-fsm-vs-mdp/episodes/fsm-T0").glob("*.mcap"))
    assert names == [f"trial-{t:06d}.mcap" for t in range(7)]
    assert parse_shard("2/4") == (2, 4)
    for bad in ("4/4", "x", "1/0"):
        with pytest.raises(RecordError, match="`shard`"):
            parse_shard(bad)


def test_unknown_arm_is_reported(tmp_path, fsm_vs_mdp):
    with pytest.raises(RecordError, match="no arm, group or column 'pomdp'"):
        record_study(fsm_vs_mdp, out=tmp_path, trials=1, arms=["pomdp"], run=RunOptions(progress=False))


ENV = {**os.environ, "PYTHONPATH": str(REPO)}


def _record_command(out: Path, trials: int, arm: str, workers: str) -> list[str]:
    study = str(STUDIES / "single-fsm-vs-mdp.toml")
    return [
        sys.executable,
        "-m",
        "groundhog",
        "record",
        study,
        "--out",
        str(out),
        "--trials",
        str(trials),
        "--arms",
        arm,
        "--workers",
        workers,
        "--no-progress",
    ]


def _start_and_wait(cmd: list[str], arm_dir: Path, episodes: int, **popen) -> subprocess.Popen:
    """Start ``cmd`` and return once ``episodes`` files are committed in ``arm_dir``."""
    proc = subprocess.Popen(cmd, env=ENV, **popen)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(list(arm_dir.glob("*.mcap"))) < episodes:
        time.sleep(0.02)
    return proc


@pytest.mark.slow
def test_a_killed_run_resumes_and_keeps_finished_episodes(tmp_path):
    """SIGKILL in the middle of a run, then the same command: every file ends up valid and identical."""
    out = tmp_path / "killed"
    cmd = _record_command(out, 400, "fsm-T1", "1")
    env = ENV
    arm_dir = out / "single-fsm-vs-mdp" / "episodes" / "fsm-T1"
    proc = _start_and_wait(cmd, arm_dir, 30, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    finished = sorted(arm_dir.glob("*.mcap"))
    assert 0 < len(finished) < 400, "the run should have been killed mid-way"
    for f in finished:
        check_episode(f)  # whatever has a final name is complete
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    present = int(re.search(r"(\d+) already present", done.stdout).group(1))  # type: ignore[union-attr]
    recovered = re.search(r"\((\d+) finished by an interrupted run", done.stdout)
    assert present == len(finished) + (int(recovered.group(1)) if recovered else 0), done.stdout
    reference = tmp_path / "reference"
    subprocess.run([*cmd[:6], str(reference), *cmd[7:]], env=env, check=True, capture_output=True, timeout=300)
    resumed = sorted(arm_dir.glob("*.mcap"))
    assert len(resumed) == 400 and not list(arm_dir.glob("*.partial"))
    for f in resumed:
        assert f.read_bytes() == (reference / f.relative_to(out)).read_bytes()


@pytest.mark.parametrize("workers", ["1", pytest.param("2", marks=pytest.mark.slow)])
def test_ctrl_c_keeps_finished_episodes_and_says_how_to_resume(tmp_path, workers):
    out = tmp_path / "interrupted"
    arm_dir = out / "single-fsm-vs-mdp" / "episodes" / "mdp-T0"
    cmd = _record_command(out, 2000, "mdp-T0", workers)
    proc = _start_and_wait(cmd, arm_dir, 60, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "run the same command again to resume" in stderr
    assert "Traceback" not in stderr
    finished = sorted(arm_dir.glob("*.mcap"))
    assert 0 < len(finished) < 2000
    for f in finished:
        check_episode(f)
    assert f"{len(finished)} recorded" in stdout


def test_swarm_episodes_are_byte_identical_across_runs(tmp_path):
    from record.config import load_study

    study = load_study(STUDIES / "diverse-time-varying-map-d.toml")
    a, b = tmp_path / "a", tmp_path / "b"
    record_study(study, out=a, trials=2, run=RunOptions(workers=1, progress=False))
    record_study(study, out=b, trials=2, run=RunOptions(workers=2, progress=False))
    files = sorted((a / study.name).rglob("*.mcap"))
    assert len(files) == 4
    for f in files:
        assert f.read_bytes() == (b / f.relative_to(a)).read_bytes(), f


def test_errors_name_parameters_as_the_caller_spells_them(tmp_path, fsm_vs_mdp):
    """The library names its parameters in API terms; the command line spells the same error with its flags."""
    from groundhog.cli import option_name

    with pytest.raises(RecordError) as caught:
        record_study(fsm_vs_mdp, out=tmp_path, trials=0, run=RunOptions(progress=False))
    assert str(caught.value) == "`trials` must be positive, got 0"
    assert caught.value.spelled(option_name) == "--trials must be positive, got 0"
    with pytest.raises(RecordError, match=r"`workers` must be at least 1, got 0"):
        RunOptions(workers=0)
    with pytest.raises(RecordError, match=r"`engine` must be one of local, ray, got 'slurm'"):
        RunOptions(engine="slurm")
