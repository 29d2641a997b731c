"""Every bundled study records (one trial per arm), validates and analyses."""

from __future__ import annotations

import pytest

from analyze.study import analyze_study
from record.config import load_study
from record.episode import check_episode
from record.run import RunOptions, record_study
from tests.conftest import STUDIES

SWARM_STUDIES = sorted(p.stem for p in STUDIES.glob("*.toml") if p.stem.startswith(("swarm-", "diverse-")))


def test_every_table_of_the_swarm_chapters_has_a_study():
    reproduces = {load_study(STUDIES / f"{name}.toml").reproduces for name in SWARM_STUDIES}
    assert reproduces == {
        "Table 4.14.3",
        "Table 4.14.5",
        "Table 4.14.6",
        "Figure 4.14.9",
        "Table 4.14.7",
        "Table 4.14.8",
        "Table 4.14.9",
        "Table 4.16.1",
        "Table 4.16.2",
        "Table 4.16.3",
        "Table 4.16.4",
    }


@pytest.mark.parametrize(
    "name",
    [pytest.param(n, marks=pytest.mark.slow) if n.startswith("diverse-time-varying") else n for n in SWARM_STUDIES],
)
def test_study_records_validates_and_analyses(tmp_path, name):
    study = load_study(STUDIES / f"{name}.toml")
    for arm in study.arms:
        assert arm.scenario.steps == 300 and arm.scenario.battery_size == 50
    short = [a.name for a in study.arms]
    report = record_study(study, out=tmp_path, trials=1, arms=short, run=RunOptions(workers=1, progress=False))
    assert report.recorded == len(study.arms)
    for f in (tmp_path / name / "episodes").rglob("*.mcap"):
        ep = check_episode(f)
        assert ep.info.world == "foraging-swarm" and ep.summary.steps_run == 300
    result = analyze_study(study, out=tmp_path, trials=1, figures=False)
    assert (result.reports / "percent_change.csv").exists()
    if name.startswith("diverse"):
        assert (result.reports / "specialization.csv").exists()


# The studies whose re-simulation takes seconds (the rest keep the quick loop's coverage).
_SLOW_TO_RE_SIMULATE = {"single-mmmdp-voting", "air-hockey-sim", "gd-recursive", "gd-recursive-k"}


# The traffic study solves eight c_max = 5 POMDPs first (about a minute); tests/record/test_traffic.py
# re-simulates its episodes at c_max = 2 instead.
@pytest.mark.parametrize(
    "name",
    [
        pytest.param(name, marks=pytest.mark.slow) if name in _SLOW_TO_RE_SIMULATE else name
        for name in sorted(p.stem for p in STUDIES.glob("*.toml") if p.stem != "traffic-mm-pomdp")
    ],
)
def test_every_episode_of_every_study_re_simulates(tmp_path, name):
    """Acceptance: ``replay verify`` passes on every episode (one trial per arm, training included)."""
    from record.run import record_study as record_with_replay
    from replay.verify import verify_episode

    study = load_study(STUDIES / f"{name}.toml")
    record_with_replay(study, out=tmp_path, trials=1, run=RunOptions(workers=1, progress=False))
    episodes = sorted((tmp_path / name).rglob("*.mcap"))
    assert len(episodes) >= len(study.arms)
    for path in episodes:
        result = verify_episode(path)
        assert result.ok, f"{path}: {result.difference}"
