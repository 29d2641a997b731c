"""Percent-change tables of a method against a baseline (the dissertation's tables).

``pct(x, base) = (x − base) / |base| × 100``. The absolute value keeps the sign meaning
"better/worse" for negative baselines; a zero baseline gives ±∞ (0 against 0 gives NaN).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from .escaping import markdown_text
from .stats import STATISTIC_LABELS, STATISTICS

__all__ = [
    "CSV_COLUMNS",
    "PercentChangeRow",
    "comparison_key",
    "format_percent",
    "near_zero",
    "percent_cell",
    "percent_change",
    "write_csv",
    "write_markdown",
]

CSV_COLUMNS = ("comparison", "column", "statistic", "baseline", "method", "percent_change")


def comparison_key(method: str, baseline: str) -> str:
    """How a comparison of group ``method`` against group ``baseline`` is keyed in every table and report."""
    return f"{method} vs {baseline}"


def percent_change(x: float, base: float) -> float:
    """``(x − base) / |base| × 100``; ±inf for a zero baseline, NaN for 0 against 0."""
    if base == 0.0:
        if x == 0.0:
            return math.nan
        return math.inf if x > 0 else -math.inf
    return (x - base) / abs(base) * 100.0


def format_percent(value: float) -> str:
    """Two decimals with a sign; ∞ for infinities."""
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "∞" if value > 0 else "−∞"
    return f"{value:+.2f}%"


def near_zero(base: float, column_range: float, iqr: float = 0.0) -> bool:
    """Whether a percent change against ``base`` says nothing: ``|base|`` within 1 % of the
    column's range of U (or within a tenth of the baseline's inter-quartile range)."""
    return abs(base) <= max(0.01 * column_range, 0.1 * iqr)


def percent_cell(row: PercentChangeRow | None, column_range: float) -> str:
    """A percent-change table cell: the percent change, or — against a baseline near 0 — "undefined"
    and the difference in U, the one to read (marked † for the table's note)."""
    if row is None:
        return "nan"
    if not math.isnan(column_range) and near_zero(row.baseline, column_range):
        return f"undefined† ({row.method - row.baseline:+.1f} U)"
    return format_percent(row.percent_change)


@dataclass(frozen=True)
class PercentChangeRow:
    """One cell of a percent-change table, with the values it compares."""

    comparison: str
    column: str
    statistic: str
    baseline: float
    method: float
    percent_change: float


def write_csv(rows: Sequence[PercentChangeRow], path: Path) -> None:
    """Long format: one line per (comparison, column, statistic)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(CSV_COLUMNS)
        for r in rows:
            w.writerow(
                [
                    r.comparison,
                    r.column,
                    r.statistic,
                    repr(r.baseline),
                    repr(r.method),
                    repr(r.percent_change),
                ]
            )


def write_markdown(
    rows: Sequence[PercentChangeRow],
    *,
    comparisons: Sequence[tuple[str, str]],
    columns: Sequence[tuple[str, str]],
) -> str:
    """The dissertation's layout: per comparison, statistics down, columns across.

    Args:
        rows: the cells.
        comparisons: ``(key, title)`` of each comparison, in order.
        columns: ``(key, label)`` of each column, in order.
    """
    cell = {(r.comparison, r.column, r.statistic): r for r in rows}
    out: list[str] = []
    for key, title in comparisons:
        out.append(f"### {markdown_text(title)}\n")
        out.append("| Statistic | " + " | ".join(markdown_text(label) for _, label in columns) + " |")
        out.append("|---|" + "---:|" * len(columns))
        for stat in STATISTICS:
            values = []
            for col, _ in columns:
                r = cell.get((key, col, stat))
                values.append(format_percent(r.percent_change) if r else "—")
            out.append(f"| {STATISTIC_LABELS[stat]} | " + " | ".join(values) + " |")
        out.append("")
    return "\n".join(out)
