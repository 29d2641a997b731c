"""The report as one self-contained HTML page, rendered from ``report.html.j2`` (Jinja2, autoescaped).

Python prepares what each comparison shows — its percent-change table, the statistics of its arms,
its evidence, the figures as embedded PNG — and the template lays it out; nothing here builds
markup by hand except a label's superscript (the dissertation's ``T2^t``).
"""

from __future__ import annotations

import base64
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import jinja2
import numpy as np
from markupsafe import Markup, escape

from record.config import Study

from ..percent_change import format_percent
from ..stats import STATISTIC_LABELS, STATISTICS, describe
from .evidence import ComparisonEvidence

__all__ = ["Figure", "label_html", "render_html"]

_SUP = re.compile(r"\^([A-Za-z0-9]+)")


def label_html(text: str) -> Markup:
    """A label as HTML: escaped, with ``X^t`` (the dissertation's T0^t) as X<sup>t</sup>."""
    return Markup(_SUP.sub(r"<sup>\1</sup>", str(escape(text))))


@dataclass(frozen=True)
class Figure:
    """One column's figures of a comparison: its eCDF and box plot (PNG files) and what they show."""

    column: str
    baseline: str
    method: str
    counts: str
    pngs: tuple[Path, ...]

    @property
    def images(self) -> list[tuple[str, str]]:
        """(alt text, base64 PNG) of each figure, to embed."""
        kinds = ("eCDF", "box plot")
        return [
            (f"{kind} of U, {self.column}", base64.b64encode(p.read_bytes()).decode())
            for kind, p in zip(kinds, self.pngs, strict=False)
        ]


@cache
def _template() -> jinja2.Template:
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(Path(__file__).parent),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
    )
    env.filters["label"] = label_html
    env.filters["pct"] = format_percent
    env.filters["p"] = lambda v: f"{v:.2g}"
    return env.get_template("report.html.j2")


def _arm_rows(study: Study, samples: dict[str, np.ndarray], c: ComparisonEvidence) -> list[tuple]:
    rows = []
    for column, clabel in study.column_labels.items():
        for group in (c.baseline, c.method):
            u = samples.get(study.arm_for(group, column).name)
            if u is None or not len(u):
                continue
            d = describe(u)
            rows.append((f"{study.group_labels[group]}, {clabel}", len(u), [d[s] for s in STATISTICS]))
    return rows


def render_html(
    study: Study,
    comparisons: list[ComparisonEvidence],
    samples: dict[str, np.ndarray],
    figures: dict[str, list[Figure]],
    provenance: str,
    sections: Sequence[str] = (),
) -> str:
    """The page: per comparison its tables, verdicts and ``figures[comparison key]``, then the
    ``sections`` of study-specific analyses (HTML they escaped themselves), in order."""
    labels = dict(study.column_labels)
    views = []
    for c in comparisons:
        shown = {e.column for e in c.cells}
        keys = [k for k, v in labels.items() if v in shown]
        by = {(r.column, r.statistic): r.percent_change for r in c.rows}
        views.append(
            {
                "title": c.title,
                "columns": [labels[k] for k in keys],
                "percent": [(STATISTIC_LABELS[s], [by.get((k, s), math.nan) for k in keys]) for s in STATISTICS],
                "arms": _arm_rows(study, samples, c),
                "cells": c.cells,
                "figures": figures.get(c.key, []),
            }
        )
    return _template().render(
        study=study,
        comparisons=views,
        statistic_labels=[STATISTIC_LABELS[s] for s in STATISTICS],
        provenance=provenance,
        sections=[Markup(s) for s in sections],
    )
