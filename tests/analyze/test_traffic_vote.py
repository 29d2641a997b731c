"""The vote analysis rests on the episodes the statistics rest on: a file the conversion refused is
left out of it too, and the light decoding of ``/arbitration`` reads what the strict one reads."""

from __future__ import annotations

import csv
import shutil

import numpy as np

from analyze.study import analyze_study
from analyze.traffic_vote import trial_vote
from record.config import load_study
from record.episode import StudyLayout, read_episode
from record.run import RunOptions, record_study
from tests.support.forgery import forge, replace
from tests.support.studies import small_study

ARM = "wmv-T1O0"


def test_a_refused_episode_is_not_in_the_vote(tmp_path):
    study = load_study(small_study(tmp_path))
    out = tmp_path / "out"
    record_study(study, out=out, trials=3, arms=[ARM, "pomdp-T1O0"], run=RunOptions(workers=1, progress=False))
    arm_dir = StudyLayout.of(out, study.name).arm_dir(ARM)
    files = sorted(arm_dir.glob("*.mcap"))
    for path in files:  # the light decoding gives the strict decoding's figures
        arb = read_episode(path).decode_all("/arbitration")
        j = arb[0].models.index("T1/O0")
        weight, agree, leads = trial_vote(path, "T1/O0")
        assert weight.tolist() == [a.weights[j] for a in arb]
        assert agree.tolist() == [a.chosen == a.votes[j] for a in arb]
        assert leads == (int(np.argmax(arb[-1].weights)) == j)
    victim = files[1]
    shutil.copy(victim, tmp_path / "original.mcap")
    # a summary that does not add up: the conversion refuses the file (its /arbitration still reads)
    forge(
        tmp_path / "original.mcap",
        victim,
        summary=lambda s: replace(s, agents=[replace(a, U=a.U + 1) for a in s.agents]),
    )
    result = analyze_study(study, out=out, trials=3, figures=False)
    assert [p.name for p, _reason in result.arms[ARM].invalid] == [victim.name]
    rows = {r["arm"]: r for r in csv.DictReader((result.reports / "traffic_vote.csv").open())}
    assert int(rows[ARM]["trials"]) == 2  # the statistics' two episodes, not three
