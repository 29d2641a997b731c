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

from ..percent_change import PercentChangeRow, comparison_key, format_percent, near_zero, percent_change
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
    #: The baseline's lower quartile of U, and the lower quartile's change in U with its interval.
    base_lq: float = math.nan
    lq_diff: float = math.nan
    lq_diff_ci: tuple[float, float] = (math.nan, math.nan)
    #: The range of U over both arms of the column (max − min).
    column_range: float = math.nan

    @property
    def near_zero(self) -> bool:
        """The baseline's median is near 0 — within 1 % of the column's range of U, or within a
        tenth of its inter-quartile range: a percent change then divides by almost nothing and
        swings wildly; the report shows it as undefined and the difference in U is the one to read."""
        return near_zero(self.base_median, self.column_range, self.iqr_base)

    @property
    def lq_near_zero(self) -> bool:
        """The same for the baseline's lower quartile."""
        return near_zero(self.base_lq, self.column_range, self.iqr_base)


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
        base_lq=float(db["lower_quartile"]),
        lq_diff=float(dm["lower_quartile"] - db["lower_quartile"]),
        lq_diff_ci=bootstrap_diff_ci(base, method, 0.25, rng),
        column_range=float(max(np.max(base), np.max(method)) - min(np.min(base), np.min(method))),
    )


def _strength(q: float) -> str:
    return "strong" if q < 0.01 else "moderate" if q < 0.05 else "weak"


def _change(pct: float, ci: tuple[float, float], diff: float, diff_ci: tuple[float, float], zero: bool) -> str:
    """A change in words: the percent change with its interval and the change in U — or, against a
    near-zero baseline, the change in U alone (the percent change is undefined)."""
    units = f"{diff:+.1f} U [{diff_ci[0]:+.1f}, {diff_ci[1]:+.1f}]"
    if zero:
        return f"{units} (percent change undefined: baseline near 0)"
    return f"{format_percent(pct)} [{format_percent(ci[0])}, {format_percent(ci[1])}] ({units})"


def verdict(e: ColumnEvidence, method: str, baseline: str, column: str) -> str:
    """The reading of one column in words (with the numbers it rests on). The direction is read from
    the 95 % intervals of the median's and lower quartile's changes (in U where the baseline is near
    0); the strength from the FDR-corrected Mann–Whitney p it quotes — so a significant test is never
    called "no difference"."""
    med_lo, med_hi = e.median_diff_ci if e.near_zero else e.median_ci
    lq_lo, lq_hi = e.lq_diff_ci if e.lq_near_zero else e.lq_ci
    right = med_lo > 0 and lq_lo > 0
    left = med_hi < 0 and lq_hi < 0
    steep = e.iqr_method <= e.iqr_base
    shift = (
        f"median {_change(e.median_pct, e.median_ci, e.median_diff, e.median_diff_ci, e.near_zero)}, "
        f"lower quartile {_change(e.lq_pct, e.lq_ci, e.lq_diff, e.lq_diff_ci, e.lq_near_zero)}"
    )
    spread = f"inter-quartile range {e.iqr_method:.1f} against {e.iqr_base:.1f}"
    p = f"Mann–Whitney p (FDR) = {e.mwu_q:.2g}"
    differ = e.mwu_q < 0.05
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
    elif differ:
        reading = (
            f"The distributions of U of {method} and {baseline} differ under {column} ({p}), but not as a "
            f"shift of both the median and the lower quartile one way ({shift}; {spread}): neither is more "
            "resilient by the dissertation's reading."
        )
    else:
        reading = (
            f"No clear difference between {method} and {baseline} under {column}: the 95 % intervals of the "
            f"median and lower-quartile changes include 0 or disagree, and the test finds none ({shift}; "
            f"{spread}; {p})."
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
