"""``groundhog bench traffic-equivalence``: the traffic study recorded by the code before its trial
was compiled and by this code, arm by arm, shown to be the same experiment.

Groundhog 0.2 compiled the traffic trial and sums the POMDP controllers' products in one fixed
order (:mod:`policies.traffic.compiled`); 0.1 summed them in whatever order the machine's BLAS
chose. The world draws the same numbers in both, the fixed-time and single-POMDP arms record the
same messages, but a multi-model arm's BUM weights differ in their last bits and a vote between two
α-vectors that tie to single precision may go the other way, so its bytes change. This benchmark
records ``traffic-mm-pomdp`` at ``--trials`` with both codes (the reference from this checkout's
git history, commit :data:`REFERENCE_COMMIT`, or ``--reference DIR``), analyses both with
``analyze``, and prints per arm:

* the median U of each with its distribution-free 95 % interval (order statistics), and whether
  each median lies in the other's interval;
* two-sample Kolmogorov–Smirnov and Mann–Whitney p-values, Benjamini–Hochberg corrected over the
  arms, and the share of trials whose U is identical;
* for the multi-model arms, the vote analysis (``traffic_vote.csv``) of both, in points;

and whether this code's ``replay verify`` reproduces the reference's episodes (trial 0 of every
arm: an older version's traffic episodes re-simulate with that version's arithmetic).

The verdict line says whether no corrected p-value is below 0.05, every median lies in the other's
interval, every vote figure is within 1 point and every reference episode re-simulated.
"""

from __future__ import annotations

import csv
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from statistics import NormalDist

import numpy as np

from .compiled_swarm import reference_tree

__all__ = ["REFERENCE_COMMIT", "ArmComparison", "bench_traffic_equivalence", "compare_arms", "median_interval"]

#: The last commit before the compiled traffic trial (Groundhog 0.1.0).
REFERENCE_COMMIT = "d3db3ed"
STUDY = "traffic-mm-pomdp"
#: The vote figures of traffic_vote.csv compared, as shares (points = 100 × difference).
VOTE_FIGURES = ("agreement", "agreement_once_half", "reached_half", "leads_at_end")


def median_interval(u: np.ndarray, level: float = 0.95) -> tuple[float, float, float]:
    """The median of ``u`` and its distribution-free interval: the order statistics j, k around
    n / 2 ± z √n / 2 (the binomial(n, ½) normal approximation)."""
    x = np.sort(np.asarray(u, dtype=float))
    n = x.size
    z = float(NormalDist().inv_cdf(0.5 + level / 2))
    half = z * math.sqrt(n) / 2
    lo = max(0, math.floor(n / 2 - half))
    hi = min(n - 1, math.ceil(n / 2 + half))
    return float(np.median(x)), float(x[lo]), float(x[hi])


@dataclass(frozen=True)
class ArmComparison:
    """One arm recorded by both codes: U's medians and intervals, the tests, identical trials."""

    arm: str
    n: int
    median_ref: tuple[float, float, float]
    median_new: tuple[float, float, float]
    ks_p: float
    mw_p: float
    identical: float
    ks_q: float = 1.0
    mw_q: float = 1.0

    @property
    def medians_agree(self) -> bool:
        (m_r, lo_r, hi_r), (m_n, lo_n, hi_n) = self.median_ref, self.median_new
        return lo_n <= m_r <= hi_n and lo_r <= m_n <= hi_r


def compare_arms(reference: dict[str, np.ndarray], candidate: dict[str, np.ndarray]) -> list[ArmComparison]:
    """Per arm of both (U by trial, aligned by trial index): medians, KS and Mann–Whitney with their
    Benjamini–Hochberg q-values over the arms, the share of identical trials."""
    from scipy.stats import false_discovery_control, ks_2samp, mannwhitneyu

    rows = []
    for arm in sorted(set(reference) & set(candidate)):
        a, b = reference[arm], candidate[arm]
        n = min(a.size, b.size)
        same = bool(np.array_equal(a, b))
        ks = 1.0 if same else float(ks_2samp(a, b).pvalue)
        mw = 1.0 if same else float(mannwhitneyu(a, b, alternative="two-sided").pvalue)
        identical = float(np.mean(a[:n] == b[:n])) if n else float("nan")
        rows.append(ArmComparison(arm, n, median_interval(a), median_interval(b), ks, mw, identical))
    if not rows:
        return rows
    ks_q = false_discovery_control([r.ks_p for r in rows], method="bh")
    mw_q = false_discovery_control([r.mw_p for r in rows], method="bh")
    return [
        ArmComparison(r.arm, r.n, r.median_ref, r.median_new, r.ks_p, r.mw_p, r.identical, float(k), float(m))
        for r, k, m in zip(rows, ks_q, mw_q, strict=True)
    ]


def _record(out: Path, trials: int, workers: int, source: Path | None) -> float:
    env = dict(os.environ)
    if source is not None:
        env["PYTHONPATH"] = str(source)
    else:
        env.pop("PYTHONPATH", None)
    t0 = time.perf_counter()
    # (from a neutral folder: a checkout's own packages must not shadow the reference's)
    subprocess.run(
        [
            sys.executable,
            "-m",
            "groundhog",
            "record",
            STUDY,
            "--trials",
            str(trials),
            "--out",
            str(out),
            "--workers",
            str(workers),
            "--no-progress",
        ],
        check=True,
        env=env,
        cwd=tempfile.gettempdir(),
        stdout=subprocess.DEVNULL,
    )
    return time.perf_counter() - t0


def _analysed(out: Path, trials: int, workers: int) -> tuple[dict[str, np.ndarray], dict[str, dict[str, float]]]:
    """U by arm (trial order) and the vote figures by arm, from ``analyze`` of the study under ``out``."""
    import polars as pl

    from analyze.study import analyze_study
    from record.config import load_study, resolve_study
    from record.episode import StudyLayout

    study = load_study(resolve_study(STUDY))
    analyze_study(study, out=out, trials=trials, figures=False, workers=workers)
    layout = StudyLayout.of(out, study.name)
    frame = pl.read_parquet(layout.table_glob("episodes"), hive_partitioning=True)
    frame = frame.group_by("arm", "trial").agg(pl.col("U").sum()).sort("arm", "trial")
    u = {str(arm): part["U"].to_numpy() for (arm,), part in frame.group_by("arm", maintain_order=True)}
    votes: dict[str, dict[str, float]] = {}
    with open(layout.reports / "traffic_vote.csv", encoding="utf-8") as f:
        for row in csv.DictReader(f):
            n = float(row["trials"])
            figures: dict[str, float] = {}
            for key in VOTE_FIGURES:
                if row[key] not in ("", "nan"):  # counts of trials become shares
                    figures[key] = float(row[key]) / (n if key in ("reached_half", "leads_at_end") else 1.0)
            votes[row["arm"]] = figures
    return u, votes


def _verify_old(out: Path) -> tuple[int, int]:
    """Re-simulate trial 0 of every arm recorded under ``out`` with this code (an episode of an
    older version with that version's arithmetic); how many reproduce, of how many."""
    from record.episode import StudyLayout
    from record.run import Resources
    from replay.verify import verify_episode

    resources = Resources()
    paths = sorted(StudyLayout.of(out, STUDY).episodes.glob("*/trial-000000.mcap"))
    return sum(verify_episode(p, resources=resources).ok for p in paths), len(paths)


def bench_traffic_equivalence(trials: int, workers: int | None, reference: Path | None = None) -> bool:
    """Record, analyse and compare (see the module); print the table; True when equivalent."""
    n_workers = workers or os.cpu_count() or 1
    print(f"\n## Traffic equivalence: {STUDY} × {trials} trials, the code before its compiled trial against this")
    tree = reference_tree(reference, REFERENCE_COMMIT)
    if tree is None:
        print("  reference: not available (no git checkout with the reference commit; pass --reference DIR)")
        return False
    work = Path(tempfile.mkdtemp(prefix="groundhog-bench-equivalence-"))
    try:
        t_ref = _record(work / "reference", trials, n_workers, tree)
        t_new = _record(work / "candidate", trials, n_workers, None)
        print(f"  recorded: reference {t_ref:.0f} s, this code {t_new:.0f} s ({n_workers} processes)")
        verified, checked = _verify_old(work / "reference")
        print(
            f"  replay verify by this code of trial 0 of every arm the reference recorded: {verified} of {checked} "
            "reproduced"
        )
        u_ref, v_ref = _analysed(work / "reference", trials, n_workers)
        u_new, v_new = _analysed(work / "candidate", trials, n_workers)
    finally:
        shutil.rmtree(work, ignore_errors=True)
        if reference is None:
            shutil.rmtree(tree, ignore_errors=True)
    rows = compare_arms(u_ref, u_new)
    print("\n| Arm | Median U, reference [95 %] | Median U, this code [95 %] | KS q | MW q | identical U |")
    print("|---|---:|---:|---:|---:|---:|")
    for r in rows:
        (m1, lo1, hi1), (m2, lo2, hi2) = r.median_ref, r.median_new
        print(
            f"| {r.arm} | {m1:.0f} [{lo1:.0f}, {hi1:.0f}] | {m2:.0f} [{lo2:.0f}, {hi2:.0f}] | "
            f"{r.ks_q:.3f} | {r.mw_q:.3f} | {r.identical:.1%} |"
        )
    worst = 0.0
    print("\n| Arm | " + " | ".join(VOTE_FIGURES) + " |")
    print("|---|" + "---:|" * len(VOTE_FIGURES))
    for arm in sorted(set(v_ref) & set(v_new)):
        cells = []
        for key in VOTE_FIGURES:
            a, b = v_ref[arm].get(key), v_new[arm].get(key)
            if a is None or b is None:
                cells.append("–")
                continue
            worst = max(worst, abs(a - b) * 100)
            cells.append(f"{a:.1%} → {b:.1%}")
        print(f"| {arm} | " + " | ".join(cells) + " |")
    significant = [r.arm for r in rows if min(r.ks_q, r.mw_q) < 0.05]
    outside = [r.arm for r in rows if not r.medians_agree]
    ok = not significant and not outside and worst <= 1.0 and len(rows) == len(u_ref) == len(u_new)
    ok = ok and verified == checked > 0
    print(
        f"\n  {len(rows)} arms: {len(significant)} with a corrected p < 0.05, {len(outside)} with a median outside "
        f"the other's interval; vote figures at most {worst:.2f} points apart — "
        f"{'equivalent' if ok else 'NOT shown equivalent'}"
    )
    if 100 / trials > 1.0:
        print(f"  (one trial is {100 / trials:.1f} points of a vote figure at {trials} trials: judge at --trials 1000)")
    return ok
