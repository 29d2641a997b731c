"""Groundhog Day: the virtual swarm serves recorded states; training stages; the bundled studies."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from msgspec.structs import astuple

from record.config import load_study
from record.episode import check_episode, read_episode
from record.errors import RecordError
from record.run import RunOptions, VirtualSwarm, record_study
from tests.conftest import STUDIES

GD_STUDIES = sorted(p.stem for p in STUDIES.glob("*.toml") if p.stem.startswith(("gd-", "air-")))


@pytest.fixture(scope="module")
def prior(tmp_path_factory):
    """Six single-robot swarm episodes on map b (the baseline arm of gd-individual)."""
    out = tmp_path_factory.mktemp("prior")
    study = load_study(STUDIES / "gd-individual.toml")
    record_study(study, out=out, trials=6, arms=["baseline-b"], run=RunOptions(workers=1, progress=False))
    files = sorted((out / "gd-individual" / "episodes" / "baseline-b").glob("*.mcap"))
    return files, study.arm("individual-b")


@settings(max_examples=25, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_virtual_swarm_serves_exactly_the_recorded_states(prior, data):
    """Against a list-of-rows model: agent j at step t is robot 0 of episode j at step t, memory of t − 1."""
    files, arm = prior
    chosen = data.draw(st.lists(st.sampled_from(files), min_size=1, max_size=6, unique=True))
    swarm = VirtualSwarm(chosen, first_id=1, steps=300, map_text=arm.grid.to_text())
    rows = []  # the trivial model: (episode j, step t) → recorded row
    for f in chosen:
        steps = read_episode(f).steps()
        rows.append([(s.agents[0], steps[s.step - 1].agents[0].memory if s.step else None) for s in steps])
    for t in data.draw(st.lists(st.integers(0, 299), min_size=1, max_size=20)):
        served = swarm.at(t)
        assert len(served) == len(chosen)
        for j, (cell, seen, state) in enumerate(served):
            agent, memory = rows[j][t]
            assert cell == (agent.x, agent.y) and seen.id == 1 + j and seen.virtual
            assert (seen.has_food, seen.battery, seen.personality) == (agent.has_food, agent.battery, agent.personality)
            expected = (
                (-1, -1, -1, -1, -1)
                if memory is None
                else (
                    memory.last_success_x,
                    memory.last_success_y,
                    memory.last_failure_x,
                    memory.last_failure_y,
                    memory.last_approach_dir,
                )
            )
            assert astuple(seen.memory) == expected and astuple(state.memory) == expected


def test_refuses_other_maps_and_short_episodes(prior):
    files, arm = prior
    other = load_study(STUDIES / "gd-individual.toml").arm("individual-a")
    with pytest.raises(RecordError, match="recorded on another map"):
        VirtualSwarm(files[:1], first_id=1, steps=300, map_text=other.grid.to_text())
    with pytest.raises(RecordError, match="has 300 steps, the live trial 400"):
        VirtualSwarm(files[:1], first_id=1, steps=400, map_text=arm.grid.to_text())
    swarm = VirtualSwarm(files[:1], first_id=1, steps=400, map_text=arm.grid.to_text(), allow_short=True)
    assert swarm.state(0, 399) == swarm.state(0, 299)


def test_recursive_training_replays_the_earlier_trials(tmp_path):
    study = load_study(STUDIES / "gd-recursive-k.toml")
    report = record_study(
        study, out=tmp_path, trials=2, arms=["recursive-k4"], run=RunOptions(workers=1, progress=False)
    )
    assert report.training == 4 and report.recorded == 2
    training = sorted((tmp_path / study.name / "training" / "recursive-k4.training").glob("*.mcap"))
    replayed = [read_episode(f).info.replayed for f in training]
    assert [len(r) for r in replayed] == [0, 1, 2, 3]
    assert replayed[3][:2] == replayed[2][:2] and replayed[3][0].startswith(
        f"{study.name}/recursive-k4.training/000000"
    )
    live = check_episode(tmp_path / study.name / "episodes" / "recursive-k4" / "trial-000000.mcap")
    assert len(live.info.replayed) == 4 and live.info.agents == 1
    assert all(len(s.agents) == 5 and sum(a.virtual for a in s.agents) == 4 for s in live.steps())
    again = record_study(
        study, out=tmp_path, trials=2, arms=["recursive-k4"], run=RunOptions(workers=1, progress=False)
    )
    assert again.training == 0 and again.skipped == 2  # training and trials found, not redone


@pytest.mark.parametrize("name", GD_STUDIES)
def test_gd_study_records_and_analyses(tmp_path, name):
    from analyze.study import analyze_study

    study = load_study(STUDIES / f"{name}.toml")
    record_study(study, out=tmp_path, trials=2, run=RunOptions(workers=1, progress=False))
    result = analyze_study(study, out=tmp_path, trials=2, figures=False)
    assert all(result.missing[a] == 0 for a in result.missing)
    rows = {r.comparison for r in result.percent_change}
    assert len(rows) == len([m for c in study.comparisons for m in c.methods])
