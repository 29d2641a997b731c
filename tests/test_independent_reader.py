"""Episodes pass an MCAP reader that shares no code with Groundhog (TypeScript @mcap/core + ajv)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from record.run import RunOptions, record_study
from tests.support.episodes import write_episode

HERE = Path(__file__).resolve().parent / "independent_reader"

pytestmark = pytest.mark.skipif(
    shutil.which("node") is None or shutil.which("npm") is None, reason="node and npm are not installed"
)


@pytest.fixture(scope="module")
def validator() -> Path:
    if not (HERE / "node_modules" / "@mcap" / "core").exists():
        subprocess.run(
            ["npm", "ci", "--no-audit", "--no-fund", "--ignore-scripts"],
            cwd=HERE,
            check=True,
            capture_output=True,
            timeout=600,
        )
    return HERE / "validate.mjs"


def run(validator: Path, *paths: Path) -> subprocess.CompletedProcess:
    return subprocess.run(["node", str(validator), *map(str, paths)], capture_output=True, text=True, timeout=600)


@pytest.mark.slow
def test_recorded_episodes_pass(validator, tmp_path, fsm_vs_mdp, mmmdp_voting):
    record_study(fsm_vs_mdp, out=tmp_path, trials=5, run=RunOptions(workers=1, progress=False))
    record_study(mmmdp_voting, out=tmp_path, trials=3, arms=["wmv", "hp"], run=RunOptions(workers=1, progress=False))
    done = run(validator, tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.strip().splitlines()[-1].startswith("63 valid, 0 invalid")


def test_swarm_and_foxglove_episodes_pass(validator, tmp_path):
    from record.config import load_study
    from tests.conftest import STUDIES

    study = load_study(STUDIES / "diverse-swarm-map-d.toml")
    record_study(study, out=tmp_path, trials=1, foxglove=True, run=RunOptions(workers=1, progress=False))
    done = run(validator, tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.strip().splitlines()[-1].startswith("2 valid, 0 invalid")


def test_defects_are_caught(validator, tmp_path):
    good = write_episode(tmp_path / "good.mcap", n=30)
    truncated = tmp_path / "truncated.mcap"
    truncated.write_bytes(good.read_bytes()[:-100])
    done = run(validator, good, truncated)
    assert done.returncode == 1
    lines = done.stdout.strip().splitlines()
    assert lines[0].startswith(str(truncated))
    assert lines[-1].startswith("1 valid, 1 invalid")


def test_imported_episodes_pass(validator, tmp_path):
    from record.importers import LegacyImportOptions, import_npz, import_ros2_bag
    from tests.record.test_ros2_bag import _bag
    from tests.support.legacy import npz_recording as _recording
    from tests.support.legacy import npz_results as _results

    bag, _, _ = _bag(tmp_path, steps=40)
    import_ros2_bag(bag, tmp_path / "out")
    _results(tmp_path / "r.npz", trials=2)
    import_npz(tmp_path / "r.npz", tmp_path / "out")
    _recording(tmp_path / "g.npz")
    import_npz(tmp_path / "g.npz", tmp_path / "out", LegacyImportOptions(map="25x25-a"))
    done = run(validator, tmp_path / "out")
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.strip().splitlines()[-1].startswith("5 valid, 0 invalid")
