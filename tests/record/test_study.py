"""Study files: decoding, layering, and errors that name file, key and expected type."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from record.config import FSMPolicy, MDPPolicy, MultiModelMDPPolicy, load_study
from record.errors import ConfigError
from tests.conftest import STUDIES

GOOD = """
reproduces = "Table 4.5.2"
title = "t"
seed = 1
trials = 10

[defaults]
world = "foraging-fullmap"
steps = 20

[columns.T0]
label = "T0^t"
map = "5x5-t0"

[groups.fsm]
policy = { kind = "fsm" }

[groups.mdp]
policy = { kind = "mdp", model = "T1" }

[[comparisons]]
baseline = "fsm"
methods = ["mdp"]
"""


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "study.toml"
    p.write_text(text)
    return p


def test_bundled_studies_load_and_name_what_they_reproduce():
    expected = {"single-fsm-vs-mdp": "Table 4.5.2", "single-mmmdp-voting": "Table 4.7.2"}
    for path in sorted(STUDIES.glob("*.toml")):
        study = load_study(path)
        assert re.fullmatch(r"(Table|Figure) [A-Z0-9]+(\.[0-9]+)+", study.reproduces)
        assert study.name == path.stem
        if study.name in expected:
            assert study.reproduces == expected[study.name]


def test_single_robot_studies_match_the_dissertation_setup(fsm_vs_mdp, mmmdp_voting):
    assert [a.name for a in fsm_vs_mdp.arms] == [
        "fsm-T0",
        "fsm-T1",
        "fsm-T2",
        "mdp-T0",
        "mdp-T1",
        "mdp-T2",
        "mcts-T0",
        "mcts-T1",
        "mcts-T2",
    ]
    assert fsm_vs_mdp.trials == 1000
    for arm in fsm_vs_mdp.arms:
        assert arm.scenario.steps == 100 and arm.scenario.battery_size == 10
        assert len(arm.grid.robots) == 1
    assert isinstance(fsm_vs_mdp.arm("fsm-T1").scenario.policy, FSMPolicy)
    assert fsm_vs_mdp.arm("mdp-T2").scenario.policy == MDPPolicy(model="T0")
    wmv = mmmdp_voting.arm("wmv-T2").scenario.policy
    assert isinstance(wmv, MultiModelMDPPolicy) and wmv.arbitration == "wmv"
    assert wmv.models == ["T0", "T1", "T2", "T3", "T4"] and wmv.t2_west_grab == 0.5
    assert [c.baseline for c in mmmdp_voting.comparisons] == ["mv", "mv"]


def test_layers_merge_defaults_then_column_then_group(tmp_path):
    study = load_study(write(tmp_path, GOOD))
    arm = study.arm("mdp-T0")
    assert arm.scenario.steps == 20 and arm.scenario.map == "5x5-t0"
    assert arm.scenario.policy == MDPPolicy(model="T1")
    assert arm.column_label == "T0^t" and arm.group_label == "mdp"
    assert "steps = 20" in arm.scenario_toml and len(arm.scenario_sha256) == 64
    assert study.arm("fsm-T0").index == 0 and arm.index == 1


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (("trials = 10", 'trials = "ten"'), r"study.toml: Expected `int`, got `str` - at `\$.trials`"),
        (
            ("steps = 20", "steps = 20\nspeed = 3"),
            r"study.toml: Object contains unknown field `speed` - at `\$.defaults`",
        ),
        (('map = "5x5-t0"', "map = 5"), r"Expected `str`, got `int` - at `\$.columns.T0.map`"),
        (
            ('model = "T1"', 'model = "T9"'),
            r"Invalid value 'T9'; expected one of T0, T1, T2, T3, T4 - at `\$.groups.mdp.policy.model`",
        ),
        (
            ('kind = "fsm"', 'kind = "dqn"'),
            r"Invalid value 'dqn'; expected one of fsm, mdp, mm-mdp, mcts, external - at `\$.groups.fsm.policy.kind`",
        ),
        (("seed = 1", "seed = 1\nextra = true"), r"Object contains unknown field `extra`"),
        (
            ('reproduces = "Table 4.5.2"', 'reproduces = "table 4.5.2"'),
            r"`reproduces` must look like 'Table 4.5.2'",
        ),
        (('methods = ["mdp"]', 'methods = ["pomdp"]'), r"unknown group 'pomdp'"),
        (("steps = 20", "steps = -1"), r"steps must be positive, got -1"),
        (('map = "5x5-t0"', 'map = "nowhere"'), r"map 'nowhere': .*no such map; bundled maps: .*5x5-t0"),
        (('map = "5x5-t0"', 'map = "5x5-t9"'), r"map '5x5-t9': .*no such map; did you mean 5x5-t"),
        (('world = "foraging-fullmap"', 'world = "mars"'), r"unknown world 'mars'"),
    ],
)
def test_config_errors_name_file_key_and_type(tmp_path, change, message):
    old, new = change
    assert old in GOOD
    with pytest.raises(ConfigError, match=message) as info:
        load_study(write(tmp_path, GOOD.replace(old, new, 1)))
    assert str(tmp_path / "study.toml") in str(info.value)


def test_missing_required_policy_is_reported(tmp_path):
    text = GOOD.replace('policy = { kind = "fsm" }', 'label = "FSM"')
    with pytest.raises(ConfigError, match=r"missing required field `policy`"):
        load_study(write(tmp_path, text))


def test_not_toml(tmp_path):
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_study(write(tmp_path, "reproduces = "))


def test_the_differences_from_the_original_experiment_are_read_from_the_study_file():
    """World fixes, every switch set away from the original code (naming its arms) and the study's own
    notes; a study run as the original ran it has only its world's fixes."""
    from record.config.differences import WORLD_FIXES, study_differences

    air = study_differences(load_study(STUDIES / "air-hockey-sim.toml"))
    assert air[0] == WORLD_FIXES["groundhog-day"][0]
    robot_arms = "baseline-robot, individual-robot, recursive-robot"
    assert f"`footprint = 3` (the original code at HEAD: 1) in {robot_arms}; see docs/studies.md." in air
    assert any(d.startswith('`battery_rule = "after-move"`') for d in air)
    assert any(d.startswith('`avoidance = "bug"`') for d in air)
    assert air[-1].startswith("A simulation: the real experiment ran one robot")
    assert study_differences(load_study(STUDIES / "swarm-map-d.toml")) == []
    traffic = study_differences(load_study(STUDIES / "traffic-mm-pomdp.toml"))
    assert traffic[: len(WORLD_FIXES["traffic"])] == list(WORLD_FIXES["traffic"]) and len(traffic) == 4
