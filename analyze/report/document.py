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
import msgspec
import numpy as np
from markupsafe import Markup, escape

from record.config import AgentGroup, Study
from record.errors import RecordError

from ..percent_change import format_percent, percent_cell
from ..stats import STATISTIC_LABELS, STATISTICS, describe
from .evidence import ComparisonEvidence

__all__ = ["Figure", "conditions", "label_html", "render_html"]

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


#: A reference to the developers' specification in a map's comment ("(spec foraging.md §2.3)").
_SPEC_NOTE = re.compile(r"\s*\(?\b[Ss]pec\s+\S+\.md\s*§[\d.]*\d\)?\.?")
#: Scenario keys that say nothing about the condition itself.
_BOOKKEEPING = frozenset({"world", "policy", "agents"})


def _map_note(study: Study, name: str) -> str:
    """What a map file's leading comment says the map is (its first comment lines joined), or ""."""
    from record.config import resolve_map

    try:
        text = resolve_map(name, relative_to=study.path.parent).read_text(encoding="utf-8")
    except (OSError, ValueError, RecordError):
        return ""
    lead: list[str] = []
    for line in text.splitlines():
        if not line.startswith(";"):
            break
        lead.append(line[1:].strip())
    note = _SPEC_NOTE.sub("", " ".join(lead))
    return note if len(note) <= 300 else note[:299] + "…"


def _value(value: object) -> str:
    """A scenario value in words: tables as ``key value, …`` (nested in parentheses), lists joined."""
    if isinstance(value, dict):
        text = ", ".join(f"{k} {_value(v) if isinstance(v, dict | list) else v}" for k, v in value.items())
    elif isinstance(value, list):
        text = "[" + ", ".join(f"({_value(v)})" if isinstance(v, dict) else str(v) for v in value) + "]"
    else:
        text = str(value)
    return text if len(text) <= 300 else text[:299] + "…"


def conditions(study: Study) -> tuple[list[tuple[str, list[tuple[str, str]]]], list[tuple[str, str]]]:
    """What the report's columns and groups are: for each column its label and the scenario keys in
    which the columns differ (a map with what its file says it is); for each group its label and its
    decision-maker (the ``policy`` table, or the robots' personalities)."""
    first = {a.column: a for a in reversed(study.arms)}
    groups = {a.group: a for a in reversed(study.arms)}
    resolved = {c: msgspec.to_builtins(a.scenario) for c, a in first.items()}
    keys = sorted({k for sc in resolved.values() for k in sc} - _BOOKKEEPING)
    varying = [k for k in keys if len({_value(sc.get(k)) for sc in resolved.values()}) > 1]
    columns = []
    for column, label in study.column_labels.items():
        sc = resolved.get(column, {})
        rows = [(k, _value(sc.get(k))) for k in varying]
        notes = {v: _map_note(study, v) for k, v in rows if k == "map"}  # each map file read once
        rows = [(k, f"{v} — {notes[v]}" if k == "map" and notes[v] else v) for k, v in rows]
        columns.append((label, rows))
    methods = []
    for group, label in study.group_labels.items():
        scenario = groups[group].scenario if group in groups else None
        sc = msgspec.to_builtins(scenario) if scenario is not None else {}
        robots = getattr(scenario, "agents", None)
        if "policy" not in sc and isinstance(robots, list) and all(isinstance(g, AgentGroup) for g in robots):
            methods.append((label, "; ".join(g.words() for g in robots)))
            continue
        maker = sc.get("policy") if "policy" in sc else sc.get("agents")
        methods.append((label, _value(maker) if maker is not None else ""))
    return columns, methods


def render_html(
    study: Study,
    comparisons: list[ComparisonEvidence],
    samples: dict[str, np.ndarray],
    figures: dict[str, list[Figure]],
    provenance: str,
    sections: Sequence[str] = (),
    u_label: str = "U, the episode's total reward",
) -> str:
    """The page: what the columns and groups are, per comparison its tables, verdicts and
    ``figures[comparison key]``, then the ``sections`` of study-specific analyses (HTML they
    escaped themselves), in order; ``u_label`` says what each sample value of U is."""
    labels = dict(study.column_labels)
    views = []
    for c in comparisons:
        shown = {e.column for e in c.cells}
        keys = [k for k, v in labels.items() if v in shown]
        by = {(r.column, r.statistic): r for r in c.rows}
        ranges = {e.column: e.column_range for e in c.cells}
        percent = [
            (STATISTIC_LABELS[s], [percent_cell(by.get((k, s)), ranges.get(labels[k], math.nan)) for k in keys])
            for s in STATISTICS
        ]
        views.append(
            {
                "title": c.title,
                "columns": [labels[k] for k in keys],
                "percent": percent,
                "undefined": any("undefined" in v for _label, values in percent for v in values),
                "arms": _arm_rows(study, samples, c),
                "cells": c.cells,
                "figures": figures.get(c.key, []),
            }
        )
    columns, methods = conditions(study)
    return _template().render(
        conditions=columns,
        methods=methods,
        u_label=u_label,
        study=study,
        comparisons=views,
        statistic_labels=[STATISTIC_LABELS[s] for s in STATISTICS],
        provenance=provenance,
        sections=[Markup(s) for s in sections],
    )
