"""How much a Groundhog Day result depends on its training set.

A Groundhog Day arm replays one set of K training trials, drawn once; a study with
``training_sets = R`` also records the arm against R − 1 further, independently drawn sets
(arms ``<arm>.set<r>``, :mod:`record.config.streams`). Here every set gets its own percent change
against the comparison's baseline (the same baseline trials for every set), and each cell of the
percent-change tables gets the median over the sets and a 90 % interval — the 5th and 95th
percentiles of the R per-set values (linear interpolation), an empirical spread, not a confidence
interval. Written as ``training_sets.md``, ``training_sets.csv`` (one line per set) and
``training_sets_summary.csv`` (one line per cell), and as a section of the report.
"""

from __future__ import annotations

import csv
import html
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from record.config import Study

from .escaping import markdown_text
from .percent_change import comparison_key, format_percent, percent_change
from .stats import STATISTIC_LABELS, STATISTICS, ArmStatistics

__all__ = ["SetCell", "training_set_cells", "training_sets_html", "training_sets_markdown", "write_training_sets"]


@dataclass(frozen=True)
class SetCell:
    """One cell of a percent-change table over training sets.

    Attributes:
        comparison: ``"<method> vs <baseline>"``; ``column`` and ``statistic`` as in the tables.
        baseline: the baseline's statistic; ``methods`` the method's, per training set (set 0 first).
        changes: the percent change of each set.
    """

    comparison: str
    column: str
    statistic: str
    baseline: float
    methods: tuple[float, ...]
    changes: tuple[float, ...]

    @property
    def median(self) -> float:
        return _quantile(self.changes, 0.5)

    @property
    def low(self) -> float:
        return _quantile(self.changes, 0.05)

    @property
    def high(self) -> float:
        return _quantile(self.changes, 0.95)


def _quantile(values: Sequence[float], q: float) -> float:
    finite = [v for v in values if not math.isnan(v)]
    return float(np.quantile(finite, q)) if finite else math.nan


def training_set_cells(study: Study, statistics: Mapping[str, ArmStatistics]) -> list[SetCell]:
    """Every cell whose method arm has further training sets with statistics (the sets present only)."""
    cells: list[SetCell] = []
    for comp in study.comparisons:
        for method in comp.methods:
            for column in study.column_labels:
                base = statistics.get(study.arm_for(comp.baseline, column).name)
                own = study.arm_for(method, column)
                sets = sorted((a for a in study.arms if a.base == own.name), key=lambda a: a.training_set)
                stats = [statistics[a.name] for a in sets if a.name in statistics]
                if base is None or len(stats) < 2 or sets[0].name not in statistics:
                    continue
                for stat in STATISTICS:
                    b = base.values[stat]
                    ms = tuple(s.values[stat] for s in stats)
                    cells.append(
                        SetCell(
                            comparison_key(method, comp.baseline),
                            column,
                            stat,
                            b,
                            ms,
                            tuple(percent_change(m, b) for m in ms),
                        )
                    )
    return cells


def write_training_sets(cells: Sequence[SetCell], study: Study, reports: Path, header: str) -> list[Path]:
    """``training_sets.md``, ``training_sets.csv`` and ``training_sets_summary.csv`` under ``reports``."""
    per_set, summary, md = (
        reports / "training_sets.csv",
        reports / "training_sets_summary.csv",
        reports / "training_sets.md",
    )
    with open(per_set, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["comparison", "column", "statistic", "training_set", "baseline", "method", "percent_change"])
        for c in cells:
            for r, (m, p) in enumerate(zip(c.methods, c.changes, strict=True)):
                w.writerow([c.comparison, c.column, c.statistic, r, repr(c.baseline), repr(m), repr(p)])
    with open(summary, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["comparison", "column", "statistic", "training_sets", "set0", "median", "p05", "p95"])
        for c in cells:
            w.writerow(
                [
                    c.comparison,
                    c.column,
                    c.statistic,
                    len(c.changes),
                    repr(c.changes[0]),
                    repr(c.median),
                    repr(c.low),
                    repr(c.high),
                ]
            )
    md.write_text(header + "\n" + training_sets_markdown(cells, study), encoding="utf-8")
    return [md, per_set, summary]


def _cell_text(c: SetCell) -> str:
    return f"{format_percent(c.median)} [{format_percent(c.low)}, {format_percent(c.high)}]"


def training_sets_markdown(cells: Sequence[SetCell], study: Study) -> str:
    """The section "Spread over training sets": per comparison, the cells' medians and intervals, and
    each set's percent change of the median U."""
    n = max((len(c.changes) for c in cells), default=0)
    out = [
        "## Spread over training sets",
        "",
        f"Each Groundhog Day arm against {n} independently drawn training sets (set 0 is the one of the "
        "percent-change tables). Per cell: the median percent change over the sets [5th, 95th percentile].",
        "",
    ]
    by_comparison: dict[str, list[SetCell]] = {}
    for c in cells:
        by_comparison.setdefault(c.comparison, []).append(c)
    columns = [(k, v) for k, v in study.column_labels.items() if any(c.column == k for c in cells)]
    for comparison, group in by_comparison.items():
        method, _, baseline = comparison.partition(" vs ")
        out.append(
            f"### {markdown_text(study.group_labels[method])} against {markdown_text(study.group_labels[baseline])}\n"
        )
        out.append("| Statistic | " + " | ".join(markdown_text(label) for _, label in columns) + " |")
        out.append("|---|" + "---:|" * len(columns))
        cell = {(c.column, c.statistic): c for c in group}
        for stat in STATISTICS:
            values = [_cell_text(cell[(col, stat)]) if (col, stat) in cell else "—" for col, _ in columns]
            out.append(f"| {STATISTIC_LABELS[stat]} | " + " | ".join(values) + " |")
        out.append("")
        out.append(f"Median U, percent change of each training set ({markdown_text(study.group_labels[method])}):\n")
        out.append("| Set | " + " | ".join(markdown_text(label) for _, label in columns) + " |")
        out.append("|---:|" + "---:|" * len(columns))
        for r in range(n):
            row = []
            for col, _ in columns:
                found = cell.get((col, "median"))
                row.append(format_percent(found.changes[r]) if found is not None and r < len(found.changes) else "—")
            out.append(f"| {r} | " + " | ".join(row) + " |")
        out.append("")
    return "\n".join(out)


def training_sets_html(cells: Sequence[SetCell], study: Study) -> str:
    """The report's section: the median-U cells with their spread over training sets."""
    rows = []
    for c in cells:
        if c.statistic != "median":
            continue
        method = c.comparison.partition(" vs ")[0]
        sets = ", ".join(format_percent(v) for v in c.changes)
        rows.append(
            f"<tr><td>{html.escape(study.group_labels[method])}</td>"
            f"<td>{html.escape(study.column_labels[c.column])}</td><td>{len(c.changes)}</td>"
            f"<td>{format_percent(c.changes[0])}</td><td>{format_percent(c.median)}</td>"
            f"<td>{format_percent(c.low)} to {format_percent(c.high)}</td>"
            f"<td class='sets'>{html.escape(sets)}</td></tr>"
        )
    return (
        "<h2>Spread over training sets</h2><p>Each Groundhog Day arm was evaluated against several "
        "independently drawn training sets; the tables above use set 0. Percent change of the median U "
        "against the baseline, per set, with the median over the sets and the range from their 5th to their "
        "95th percentile.</p><table><tr><th>Method</th><th>Column</th><th>Sets</th><th>Set 0</th>"
        "<th>Median over sets</th><th>90 % interval</th><th>Each set</th></tr>" + "".join(rows) + "</table>"
    )
