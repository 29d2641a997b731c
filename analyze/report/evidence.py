"""What the resilience report says about each comparison, computed apart from how it is shown.

For every comparison (a method group against its baseline group) and every column: n per arm,
the percent change of the median and of the lower quartile with bootstrap 95 % intervals
(percentile intervals, 2000 resamples of both arms, seeded), the median's change in U with its
interval, the inter-quartile ranges, the two-sided Mann–Whitney U and two-sample
Kolmogorov–Smirnov p-values with one Benjamini–Hochberg false-discovery-rate correction across
every test of the report, and a verdict in words that follows the reading of dissertation
Appendix B: a method is *more resilient* than the baseline when its median and lower quartile lie
to the right (higher U) and its inter-quartile range is no wider (an eCDF at least as steep);
*less resilient* when both lie to the left; otherwise the evidence is mixed. The strength of the
evidence is stated from the intervals and the corrected p-values.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from record.config import Study

from ..percent_change import PercentChangeRow, comparison_key, format_percent, percent_change
from ..stats import describe

__all__ = [
    "BOOTSTRAP",
    "ColumnEvidence",
    "ComparisonEvidence",
    "bootstrap_ci",
    "bootstrap_diff_ci",
    "column_evidence",
    "resilience_evidence",
    "verdict",
]

BOOTSTRAP = 2000


@dataclass
class ColumnEvidence:
    """Everything the report says about one (comparison, column) cell."""

    column: str
    n_base: int
    n_method: int
    median_pct: float
    median_ci: tuple[float, float]
    lq_pct: float
    lq_ci: tuple[float, float]
    iqr_base: float
    iqr_method: float
    mwu_p: float
    ks_p: float
    #: The median's change in units of U (method − baseline) and its 95 % interval: beside the
    #: percent change, which explodes when the baseline's median is near 0.
    median_diff: float = math.nan
    median_diff_ci: tuple[float, float] = (math.nan, math.nan)
    mwu_q: float = math.nan
    ks_q: float = math.nan
    verdict: str = ""
    #: The baseline's median U.
    base_median: float = math.nan

    @property
    def near_zero(self) -> bool:
        """The baseline's median is within a tenth of its inter-quartile range of 0: a percent change
        then divides by almost nothing and swings wildly, so the difference in U is the one to read."""
        return abs(self.base_median) <= 0.1 * self.iqr_base


@dataclass
class ComparisonEvidence:
    """One comparison of the report: its groups, title, percent-change cells and per-column evidence."""

    name: str
    method: str
    baseline: str
    title: str
    rows: list[PercentChangeRow] = field(default_factory=list)
    cells: list[ColumnEvidence] = field(default_factory=list)

    @property
    def key(self) -> str:
        return comparison_key(self.method, self.baseline)


def _pct(x: np.ndarray, base: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        return (x - base) / np.abs(base) * 100.0


def bootstrap_ci(
    base: np.ndarray, method: np.ndarray, q: float, rng: np.random.Generator, resamples: int = BOOTSTRAP
) -> tuple[float, float]:
    """95 % percentile interval of the percent change of the q-quantile (both samples resampled)."""
    b = base[rng.integers(len(base), size=(resamples, len(base)))]
    m = method[rng.integers(len(method), size=(resamples, len(method)))]
    pct = _pct(np.quantile(m, q, axis=1), np.quantile(b, q, axis=1))
    pct = pct[np.isfinite(pct)]
    if pct.size == 0:
        return math.nan, math.nan
    lo, hi = np.percentile(pct, [2.5, 97.5])
    return float(lo), float(hi)


def bootstrap_diff_ci(
    base: np.ndarray, method: np.ndarray, q: float, rng: np.random.Generator, resamples: int = BOOTSTRAP
) -> tuple[float, float]:
    """95 % percentile interval of the difference of the q-quantiles (method − baseline)."""
    b = base[rng.integers(len(base), size=(resamples, len(base)))]
    m = method[rng.integers(len(method), size=(resamples, len(method)))]
    lo, hi = np.percentile(np.quantile(m, q, axis=1) - np.quantile(b, q, axis=1), [2.5, 97.5])
    return float(lo), float(hi)


def _iqr(u: np.ndarray) -> float:
    return float(np.quantile(u, 0.75) - np.quantile(u, 0.25))


def column_evidence(column: str, base: np.ndarray, method: np.ndarray, rng: np.random.Generator) -> ColumnEvidence:
    """The evidence of one column: ``method``'s U against ``base``'s (draws from ``rng``)."""
    from scipy.stats import ks_2samp, mannwhitneyu

    db, dm = describe(base), describe(method)
    if len(base) > 1 and len(method) > 1 and (np.ptp(base) > 0 or np.ptp(method) > 0 or base[0] != method[0]):
        mwu = float(mannwhitneyu(method, base, alternative="two-sided").pvalue)
        ks = float(ks_2samp(method, base).pvalue)
    else:
        mwu = ks = 1.0
    return ColumnEvidence(
        column=column,
        n_base=len(base),
        n_method=len(method),
        median_pct=percent_change(dm["median"], db["median"]),
        median_ci=bootstrap_ci(base, method, 0.5, rng),
        lq_pct=percent_change(dm["lower_quartile"], db["lower_quartile"]),
        lq_ci=bootstrap_ci(base, method, 0.25, rng),
        iqr_base=_iqr(base),
        iqr_method=_iqr(method),
        mwu_p=mwu,
        ks_p=ks,
        median_diff=float(dm["median"] - db["median"]),
        median_diff_ci=bootstrap_diff_ci(base, method, 0.5, rng),
        base_median=float(db["median"]),
    )


def _strength(q: float) -> str:
    return "strong" if q < 0.01 else "moderate" if q < 0.05 else "weak"


def verdict(e: ColumnEvidence, method: str, baseline: str, column: str) -> str:
    """The reading of one column in words (with the numbers it rests on)."""
    right = e.median_ci[0] > 0 and e.lq_ci[0] > 0
    left = e.median_ci[1] < 0 and e.lq_ci[1] < 0
    steep = e.iqr_method <= e.iqr_base
    shift = (
        f"median {format_percent(e.median_pct)} [{format_percent(e.median_ci[0])}, "
        f"{format_percent(e.median_ci[1])}] ({e.median_diff:+.1f} U [{e.median_diff_ci[0]:+.1f}, "
        f"{e.median_diff_ci[1]:+.1f}]), lower quartile {format_percent(e.lq_pct)} "
        f"[{format_percent(e.lq_ci[0])}, {format_percent(e.lq_ci[1])}]"
    )
    spread = f"inter-quartile range {e.iqr_method:.1f} against {e.iqr_base:.1f}"
    p = f"Mann–Whitney p (FDR) = {e.mwu_q:.2g}"
    if right and steep:
        reading = (
            f"{method} is more resilient than {baseline} under {column}: {shift}; {spread}. "
            f"Evidence: {_strength(e.mwu_q)} ({p})."
        )
    elif right:
        reading = (
            f"{method} performs better than {baseline} under {column} ({shift}) but spreads wider "
            f"({spread}), so it is not more resilient by the dissertation's reading ({p})."
        )
    elif left:
        reading = (
            f"{method} is less resilient than {baseline} under {column}: {shift}; {spread}. "
            f"Evidence: {_strength(e.mwu_q)} ({p})."
        )
    else:
        reading = (
            f"No clear difference between {method} and {baseline} under {column}: the 95 % intervals of the "
            f"median and lower-quartile changes include 0 or disagree ({shift}; {spread}; {p})."
        )
    if e.near_zero:
        reading += (
            f" Caution: the baseline's median ({e.base_median:.1f}) is near 0 against its inter-quartile range "
            f"({e.iqr_base:.1f}), so the percent changes are unstable; read the difference in U."
        )
    return reading


def _bh(p: list[float]) -> list[float]:
    from scipy.stats import false_discovery_control

    arr = np.asarray(p, dtype=float)
    return false_discovery_control(arr, method="bh").tolist() if arr.size else []


def resilience_evidence(
    study: Study,
    samples: dict[str, np.ndarray],
    percent_rows: Sequence[PercentChangeRow],
    *,
    seed: int = 0,
    step: Callable[[], None] | None = None,
) -> list[ComparisonEvidence]:
    """Every comparison's evidence, with one FDR correction across all its tests and the verdicts
    (``step`` is called once per column looked at, for a progress bar)."""
    rng = np.random.default_rng(seed)
    out: list[ComparisonEvidence] = []
    for comp in study.comparisons:
        for method in comp.methods:
            title = f"{study.group_labels[method]} against {study.group_labels[comp.baseline]}"
            found = ComparisonEvidence(
                comp.name, method, comp.baseline, f"{comp.name}: {title}" if comp.name else title
            )
            found.rows = [r for r in percent_rows if r.comparison == found.key]
            for column, clabel in study.column_labels.items():
                if step is not None:
                    step()
                b = samples.get(study.arm_for(comp.baseline, column).name)
                m = samples.get(study.arm_for(method, column).name)
                if b is None or m is None or not len(b) or not len(m):
                    continue
                found.cells.append(column_evidence(clabel, b, m, rng))
            out.append(found)
    # One false-discovery-rate correction across every test of the report.
    qs = iter(_bh([p for c in out for e in c.cells for p in (e.mwu_p, e.ks_p)]))
    for c in out:
        for e in c.cells:
            e.mwu_q, e.ks_q = next(qs), next(qs)
            e.verdict = verdict(e, study.group_labels[c.method], study.group_labels[c.baseline], e.column)
    return out
