"""The resilience report: a self-contained HTML file and LaTeX tables with intervals, tests and verdicts."""

from __future__ import annotations

import base64
import shutil
import subprocess
from html.parser import HTMLParser

import numpy as np
import pytest

from analyze.report import bootstrap_ci, column_evidence, verdict
from analyze.study import analyze_study


class _Collect(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.tags: dict[str, int] = {}
        self.images: list[str] = []
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.tags[tag] = self.tags.get(tag, 0) + 1
        if tag == "img":
            self.images.append(dict(attrs)["src"])

    def handle_data(self, data):
        self.text.append(data)


@pytest.fixture(scope="module")
def report(recorded_fsm_vs_mdp, fsm_vs_mdp, tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    shutil.copytree(recorded_fsm_vs_mdp / "single-fsm-vs-mdp", out / "single-fsm-vs-mdp")
    result = analyze_study(fsm_vs_mdp, out=out, trials=40, figures=False, report=True)
    return result.reports / "report.html", result.reports / "report.tex", fsm_vs_mdp


def test_the_html_report_holds_every_table_figure_and_verdict(report):
    html_path, _tex, study = report
    page = _Collect()
    page.feed(html_path.read_text())
    methods = sum(len(c.methods) for c in study.comparisons)
    columns = len(study.column_labels)
    assert page.tags["h2"] == methods + 1  # what is compared, then each comparison
    assert page.tags["table"] == 3 * methods + 2  # conditions, groups; per comparison three tables
    assert page.tags["caption"] == page.tags["table"]  # every table says what it holds
    assert len(page.images) == 2 * methods * columns  # eCDF and box plot per column
    for src in page.images:
        assert base64.b64decode(src.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"  # embedded, self-contained
    text = " ".join(page.text)
    assert text.count("study file sha256 " + study.sha256[:16]) >= methods
    assert "MDP is less resilient than FSM (baseline) under T2 t" in text  # stuck at -1943 every trial
    assert "under T2<sup>t</sup>" in html_path.read_text()  # the dissertation's T2^t, typeset
    assert "median difference in U" in text
    assert "Evidence: strong" in text
    assert "population standard deviation" in text  # Std is defined
    assert "true_model = " in text and "Each sample value is U, the episode's total reward" in text


def test_a_near_zero_baseline_shows_the_difference_in_u_and_no_percent_change():
    from analyze.percent_change import PercentChangeRow, percent_cell

    rng = np.random.default_rng(3)
    base = rng.normal(0.0, 5.0, 300)  # median ≈ 0 against a column range of hundreds
    method = rng.normal(400.0, 5.0, 300)
    e = column_evidence("c", base, method, rng)
    assert e.near_zero and abs(e.base_median) < 0.01 * e.column_range
    e.mwu_q = e.mwu_p
    words = verdict(e, "M", "B", "c")
    assert "percent change undefined: baseline near 0" in words and "more resilient" in words
    row = PercentChangeRow("M vs B", "c", "median", 0.2, 400.0, 199900.0)
    assert percent_cell(row, e.column_range) == "undefined† (+399.8 U)"
    far = PercentChangeRow("M vs B", "c", "median", 200.0, 400.0, 100.0)
    assert percent_cell(far, e.column_range) == "+100.00%"


def test_a_significant_test_is_never_called_no_difference():
    rng = np.random.default_rng(4)
    base = rng.normal(100.0, 10.0, 400)
    method = np.concatenate([base[:240] + 12.0, base[240:] - 45.0])  # median up, lower quartile down
    e = column_evidence("c", base, method, rng)
    e.mwu_q = 2e-5
    words = verdict(e, "M", "B", "c")
    assert not words.startswith("No clear difference")
    assert "differ under c (Mann–Whitney p (FDR) = 2e-05)" in words
    e.mwu_q = 0.6
    assert verdict(e, "M", "B", "c").startswith("No clear difference")


def test_latex_tables(report):
    _html, tex, study = report
    body = tex.read_text()
    assert body.count("\\begin{tabular}") == sum(len(c.methods) for c in study.comparisons)
    assert "Median 95\\,\\% CI" in body and "Mann--Whitney $p$ (FDR)" in body


def test_intervals_and_tests_behave():
    rng = np.random.default_rng(0)
    base = rng.normal(100, 10, 400)
    better = base + 20
    e = column_evidence("c", base, better, rng)
    assert e.median_ci[0] < e.median_pct < e.median_ci[1] and e.median_ci[0] > 0
    assert e.mwu_p < 1e-6 and e.ks_p < 1e-6
    same = column_evidence("c", base, rng.permutation(base), rng)
    assert same.median_ci[0] <= 0 <= same.median_ci[1] and same.mwu_p > 0.5
    lo, hi = bootstrap_ci(base, base, 0.25, np.random.default_rng(1))
    assert lo <= 0 <= hi


@pytest.mark.skipif(
    shutil.which("chromium") is None, reason="headless Chromium is not installed (apt-get install chromium)"
)
def test_the_report_renders_in_headless_chromium(report, tmp_path):
    html_path, _tex, _study = report
    # flags for a closed network: no background connections, a fresh profile
    quiet = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking"]
    quiet += ["--disable-component-update", "--disable-sync", "--no-first-run", f"--user-data-dir={tmp_path / 'p'}"]
    done = subprocess.run(
        ["chromium", *quiet, "--dump-dom", html_path.as_uri()], capture_output=True, text=True, timeout=120
    )
    source = html_path.read_text()
    assert done.returncode == 0
    # The rendered document keeps every table and figure (none failed to parse or load).
    assert done.stdout.count("<table") == source.count("<table") > 0
    assert done.stdout.count("<img") == source.count("<img") > 0
    shot = tmp_path / "report.png"
    subprocess.run(
        ["chromium", *quiet, "--window-size=1400,4000", f"--screenshot={shot}", html_path.as_uri()],
        capture_output=True,
        timeout=120,
        check=True,
    )
    with open(shot, "rb") as f:
        head = f.read(24)
    assert head[:8] == b"\x89PNG\r\n\x1a\n" and head[16:24] == (1400).to_bytes(4, "big") + (4000).to_bytes(4, "big")


def test_a_baseline_median_near_zero_is_flagged_and_the_verdict_says_to_read_the_difference_in_u():
    from analyze.report import verdict

    rng = np.random.default_rng(3)
    near = column_evidence("c", np.array([-40.0, -10.0, 0.0, 2.0, 30.0]), np.array([10.0, 20.0, 30.0, 40.0, 50.0]), rng)
    assert near.base_median == 0.0 and near.near_zero
    assert "percent change undefined: baseline near 0" in verdict(near, "M", "B", "c")
    assert "†" in _evidence_page(near) and "read the difference in U" in _evidence_page(near)
    far = column_evidence(
        "c", np.array([90.0, 95.0, 100.0, 105.0, 110.0]), np.array([10.0, 20.0, 30.0, 40.0, 50.0]), rng
    )
    assert not far.near_zero and "undefined" not in verdict(far, "M", "B", "c") and "†" not in _evidence_page(far)


def _evidence_page(cell) -> str:
    """The report page of one comparison holding only ``cell``."""
    from analyze.report import ComparisonEvidence
    from analyze.report.document import render_html
    from record.config import load_study
    from tests.conftest import STUDIES

    study = load_study(STUDIES / "single-fsm-vs-mdp.toml")
    comparison = ComparisonEvidence("", "mdp", "fsm", "M against B", cells=[cell])
    return render_html(study, [comparison], {}, {}, "provenance")


def test_a_swarm_reports_groups_say_which_robots_they_are():
    """The 'What is compared' table names each group's robots in words, not as a Python list."""
    from analyze.report.document import conditions
    from record.config import load_study
    from tests.conftest import STUDIES

    _columns, methods = conditions(load_study(STUDIES / "swarm-both-ambiguities.toml"))
    said = dict(methods)
    assert said["AT&E"] == "8 robots: AT&E search FSM with local interactions, heading E (personality 16)"
    assert all("[(" not in text for text in said.values()), said
