"""Issue 26, hole 3: two arms swapped consistently — folders, arm, group, column and episode id of
every file — in every world. Each file alone is honest (it is some arm's real episode), so
``validate`` and a plain ``replay verify`` pass it; the study is what tells: ``analyze`` lists the
swapped episodes invalid and ``replay verify --study`` refuses them."""

from __future__ import annotations

from pathlib import Path

import pytest

from analyze.tables.conversion import convert
from record.config import Arm, Study, load_study
from record.episode import ArmIdentity, StudyLayout, read_episode, verdict
from record.run import RunOptions, record_study
from replay import verify_episodes
from tests.conftest import STUDIES
from tests.support.forgery import forge, replace
from tests.support.studies import small_study

#: (study, the two arms swapped) per world; Groundhog Day arms of one study.
PAIRS = (
    ("single-fsm-vs-mdp.toml", ("fsm-T0", "mdp-T0")),
    ("swarm-map-d.toml", ("baseline-d", "ate-d")),
    ("gd-individual.toml", ("baseline-a", "baseline-b")),
    ("traffic", ("wmv-T1O0", "fsm-T1O0")),
)


def _as(arm: Arm):
    """An episode's records made to claim ``arm`` everywhere a name says so."""
    return lambda i: replace(
        i, arm=arm.name, group=arm.group, column=arm.column, episode_id=f"{i.study}/{arm.name}/{i.trial:06d}"
    )


@pytest.fixture(scope="module")
def swapped(tmp_path_factory) -> list[tuple[Study, list[Path]]]:
    out = []
    for name, (a, b) in PAIRS:
        honest = tmp_path_factory.mktemp("honest")
        path = small_study(tmp_path_factory.mktemp("traffic")) if name == "traffic" else STUDIES / name
        study = load_study(path)
        record_study(study, out=honest, trials=1, arms=[a, b], run=RunOptions(workers=1, progress=False))
        root = tmp_path_factory.mktemp("swapped")
        layout_in, layout_out = StudyLayout.of(honest, study.name), StudyLayout.of(root, study.name)
        files = []
        for src, dst in ((a, b), (b, a)):
            files.append(forge(layout_in.episode(src, 0), layout_out.episode(dst, 0), info=_as(study.arm(dst))))
        out.append((study, files))
    return out


def test_a_swapped_pair_is_well_formed_and_re_simulates(swapped):
    """What no file alone betrays: each is some arm's real episode."""
    for _study, files in swapped:
        for path in files:
            assert verdict(path).ok, verdict(path).reason
        assert all(r.ok for r in verify_episodes(files))


def test_analyze_and_verify_against_the_study_refuse_every_swapped_episode(swapped, tmp_path):
    worlds = set()
    for study, files in swapped:
        for path in files:
            info = read_episode(path).info
            worlds.add(info.world + ("/replay" if info.study.startswith("gd") else ""))
            identity = ArmIdentity.of(study.arm(info.arm))
            part = convert([(str(path), path.stat().st_size, 0)], tmp_path / f"{info.arm}.parquet", info.arm, identity)
            assert not part.trials and len(part.invalid) == 1
            assert f"not an episode of this study's arm {info.arm}" in part.invalid[0][1]
        for result in verify_episodes(files, study=study):
            assert not result.ok and result.error and "not of the study given" in result.error, result
    assert worlds == {"foraging-fullmap", "foraging-swarm", "foraging-swarm/replay", "traffic"}


def test_verify_against_the_study_passes_the_honest_episodes(tmp_path):
    study = load_study(STUDIES / "single-fsm-vs-mdp.toml")
    record_study(study, out=tmp_path, trials=1, arms=["fsm-T0"], run=RunOptions(workers=1, progress=False))
    [result] = verify_episodes([StudyLayout.of(tmp_path, study.name).episode("fsm-T0", 0)], study=study)
    assert result.ok, result
