"""A resume does not read again the episodes it already found valid — unless the file or the run changed."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from record.config import load_study
from record.episode import StudyLayout
from record.errors import RecordError
from record.run import RunOptions, record_study
from record.run import plan as plan_module
from tests.conftest import STUDIES

ARMS = ["fsm-T0"]


@pytest.fixture
def recorded(tmp_path: Path):
    study = load_study(STUDIES / "single-fsm-vs-mdp.toml")
    record_study(study, out=tmp_path, trials=6, arms=ARMS, run=RunOptions(workers=1, progress=False))
    return study, tmp_path


def _reads(monkeypatch) -> list[str]:
    seen: list[str] = []
    real = plan_module.existing_status

    def counting(path, ctx, trial):
        seen.append(path.name)
        return real(path, ctx, trial)

    monkeypatch.setattr(plan_module, "existing_status", counting)
    return seen


def test_a_resume_reads_nothing_the_run_recorded_and_a_changed_file_is_read_again(recorded, monkeypatch) -> None:
    study, out = recorded
    cache = out / study.name / ".verified" / "fsm-T0.json"
    assert cache.exists()  # the recording run remembered what it committed
    reads = _reads(monkeypatch)
    report = record_study(study, out=out, trials=6, arms=ARMS, run=RunOptions(workers=1, progress=False))
    assert report.skipped == 6 and reads == []
    touched = StudyLayout.of(out, study.name).episode("fsm-T0", 3)
    os.utime(touched, ns=(0, 0))  # same bytes, another modification time: checked again
    record_study(study, out=out, trials=6, arms=ARMS, run=RunOptions(workers=1, progress=False))
    assert reads == [touched.name]
    cache.unlink()  # without the cache every file is read, once
    reads.clear()
    record_study(study, out=out, trials=6, arms=ARMS, run=RunOptions(workers=1, progress=False))
    record_study(study, out=out, trials=6, arms=ARMS, run=RunOptions(workers=1, progress=False))
    assert len(reads) == 6


def test_another_seed_misses_the_cache_and_is_still_refused(recorded, monkeypatch) -> None:
    study, out = recorded
    record_study(study, out=out, trials=6, arms=ARMS, run=RunOptions(workers=1, progress=False))  # fills the cache
    reads = _reads(monkeypatch)
    with pytest.raises(RecordError, match="another seed or scenario"):
        record_study(study, out=out, trials=6, arms=ARMS, seed=99, run=RunOptions(workers=1, progress=False))
    assert len(reads) == 6


def test_a_damaged_or_forged_cache_is_ignored(recorded, monkeypatch) -> None:
    study, out = recorded
    record_study(study, out=out, trials=6, arms=ARMS, run=RunOptions(workers=1, progress=False))
    cache = out / study.name / ".verified" / "fsm-T0.json"
    for text in ("not json", '{"version": 1, "key": "0", "files": {"trial-000000.mcap": [1, 2, 3]}}', "[]"):
        cache.write_text(text)
        reads = _reads(monkeypatch)
        report = record_study(study, out=out, trials=6, arms=ARMS, run=RunOptions(workers=1, progress=False))
        assert report.skipped == 6 and len(reads) == 6, text
        monkeypatch.undo()
