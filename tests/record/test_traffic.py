"""The traffic-signal study (Appendix A): records, validates, re-simulates and analyses; the BUM."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from analyze.study import analyze_study
from record.config import load_study
from record.episode import check_episode, read_episode
from record.run import RunOptions, record_study
from replay.verify import verify_episode
from tests.conftest import STUDIES
from tests.support.studies import small_study


def test_the_bundled_study_has_every_scenario_and_decision_maker():
    study = load_study(STUDIES / "traffic-mm-pomdp.toml")
    assert study.reproduces == "Figure A.2.1" and len(study.arms) == 40
    assert {a.column for a in study.arms} == {f"{t}{o}" for t in ("T0", "T1", "T2", "T3", "T4") for o in ("O0", "O1")}
    assert {a.group for a in study.arms} == {"fsm", "pomdp", "mv", "wmv"}
    assert all(a.scenario.c_max == 5 and a.scenario.steps == 200 for a in study.arms)
    mv = study.arm("mv-T4O1").scenario
    assert mv.policy.models == [f"{t}/{o}" for t in ("T0", "T1", "T2", "T3") for o in ("O0", "O1")]


@pytest.mark.slow
def test_traffic_study_records_validates_re_simulates_and_analyses(tmp_path):
    study = load_study(small_study(tmp_path))
    report = record_study(study, out=tmp_path / "out", trials=2, run=RunOptions(workers=2, progress=False))
    assert report.recorded == 80
    episodes = sorted((tmp_path / "out" / study.name / "episodes").rglob("*.mcap"))
    for path in episodes[::7]:
        ep = check_episode(path)
        assert ep.info.world == "traffic" and "map.txt" not in ep.attachments
        steps = ep.decode_all("/traffic/step")
        assert len(steps) == 200 and sum(s.reward for s in steps) == ep.summary.agents[0].U
        assert all(s.reward == -(s.m + s.n) for s in steps)
        assert verify_episode(path).ok
    mm = check_episode(tmp_path / "out" / study.name / "episodes" / "wmv-T2O1" / "trial-000000.mcap")
    arb = mm.decode_all("/arbitration")
    assert len(arb) == 200 and len(arb[0].models) == 8 and len(arb[0].beliefs) == 8
    assert [a.chosen for a in arb] == [s.action for s in mm.decode_all("/traffic/step")]
    result = analyze_study(study, out=tmp_path / "out", trials=2, figures=True, report=True)
    csv = (result.reports / "percent_change.csv").read_text()
    for comparison in ("mv vs pomdp", "wmv vs pomdp", "fsm vs pomdp"):
        assert sum(line.startswith(comparison + ",") for line in csv.splitlines()) == 10 * 7  # columns × statistics
    figures = {p.name for p in (result.reports / "figures").glob("ecdf_column-*.png")}
    assert len(figures) == 10  # one eCDF per true-model scenario, with the four decision-makers
    _check_vote_analysis(tmp_path / "out" / study.name, result.reports)


def _check_vote_analysis(root: Path, reports: Path) -> None:
    """The vote analysis: one row per multi-model arm whose true model a decision-maker has (T4 has
    none), its figures computed from the episodes' own ``/arbitration`` records."""
    import csv

    rows = {r["arm"]: r for r in csv.DictReader((reports / "traffic_vote.csv").open())}
    assert sorted(rows) == sorted(f"{m}-T{t}O{o}" for m in ("mv", "wmv") for t in range(4) for o in range(2))
    assert (reports / "figures" / "traffic_bum.png").stat().st_size > 0
    page = (reports / "report.html").read_text()
    assert "<h2>The multi-model vote</h2>" in page and "alt='BUM weight of the true model" in page
    for arm, row in rows.items():
        truth = f"{arm[-4:-2]}/{arm[-2:]}"
        agree = steps = 0
        for path in sorted((root / "episodes" / arm).glob("*.mcap")):
            arb = read_episode(path).decode_all("/arbitration")
            j = arb[0].models.index(truth)
            agree += sum(a.chosen == a.votes[j] for a in arb)
            steps += len(arb)
            if arm.startswith("wmv"):  # two actions: a model holding more than half the weight decides the vote
                assert all(a.chosen == a.votes[j] for a in arb if a.weights[j] > 0.5)
        assert row["true_model"] == truth and int(row["trials"]) == 2
        assert float(row["agreement"]) == pytest.approx(agree / steps)


def _final_leaders(out: Path, study: str, arm: str) -> list[str]:
    leaders = []
    for path in sorted((out / study / "episodes" / arm).glob("*.mcap")):
        last = read_episode(path).decode_all("/arbitration")[-1]
        leaders.append(last.models[int(np.argmax(last.weights))])
    return leaders


@pytest.mark.parametrize("truth", ["T1O0", "T3O0"])
def test_the_bum_concentrates_on_the_true_model_and_not_under_t4(tmp_path, truth):
    study = load_study(small_study(tmp_path))
    arms = [f"wmv-{truth}", "wmv-T4O0"]
    record_study(study, out=tmp_path / "out", trials=20, arms=arms, run=RunOptions(workers=2, progress=False))
    known = Counter(_final_leaders(tmp_path / "out", study.name, arms[0]))
    true_pair = f"{truth[:2]}/{truth[2:]}"
    assert known[true_pair] >= 14, known  # the true model leads at the end of most trials
    unknown = Counter(_final_leaders(tmp_path / "out", study.name, "wmv-T4O0"))
    assert "T4/O0" not in unknown and len(unknown) >= 2, unknown  # no model is right: the lead is shared
