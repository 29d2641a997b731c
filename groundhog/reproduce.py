"""``groundhog reproduce``: every bundled study recorded, analysed and indexed in one command.

Studies record one after another (Groundhog Day studies record their own training episodes
before their evaluation arms), and each is analysed in a background process while the next one
records (:mod:`groundhog.analysis_lane`), the studies with the most episodes first, so that the
analysis left running alone at the end is a short one; with ``overlap=False``, each is analysed
right after its recording, in this process, in the order of what they reproduce. Recording skips
every episode already present and valid, so a second run — or a run after an interruption — only
does what is missing. The index (``OUT/index.md`` and ``OUT/index.html``) lists each study, in the
order of what they reproduce, with the table or figure it reproduces, its episode count, its
record and analysis times (which overlap: the total it states is the run's wall time) and links
to its reports.
"""

from __future__ import annotations

import html
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from analyze.escaping import markdown_text
from record.config import Study, data_dir, load_study
from record.config.differences import study_differences
from record.episode import StudyLayout
from record.errors import ConfigError
from record.run import RunOptions, record_study
from record.version import CODE_VERSION

from .analysis_lane import Analysed, AnalysisLane

if TYPE_CHECKING:
    from analyze.study import StudyAnalysis

__all__ = ["ReproducedStudy", "reproduce"]


@dataclass
class ReproducedStudy:
    """One study's run: what it reproduces, episodes recorded and skipped, times, report directory."""

    name: str
    reproduces: str
    title: str
    trials: int
    recorded: int
    skipped: int
    record_seconds: float
    analyze_seconds: float
    reports: Path
    interrupted: bool = False
    notes: list[str] = field(default_factory=list)
    #: What the study changes from the original experiment (:func:`record.config.differences.study_differences`).
    differences: list[str] = field(default_factory=list)
    #: Whether its resilience report (``report.html``) was written.
    report: bool = False
    #: Whether it was analysed (a run stopped early may leave a recorded study unanalysed).
    analysed: bool = False


def _order(study: Study) -> tuple:
    kind, _, number = study.reproduces.partition(" ")
    parts = tuple(int(p) if p.isdigit() else p for p in number.replace("A.", "99.").split("."))
    return (kind != "Table", parts, study.name)


def _studies(only: Sequence[str], training_sets: int | None = None) -> list[Study]:
    paths = sorted((data_dir() / "studies").glob("*.toml"))
    studies = [load_study(p, training_sets=training_sets) for p in paths]
    if only:
        wanted = set(only)
        chosen = [s for s in studies if s.name in wanted or s.reproduces in wanted]
        unknown = wanted - {s.name for s in chosen} - {s.reproduces for s in chosen}
        if unknown:
            raise ConfigError(
                "--only",
                f"no bundled study reproduces or is named {', '.join(sorted(unknown))}; see `groundhog studies`",
            )
        studies = chosen
    return sorted(studies, key=_order)


def reproduce(
    out: Path,
    *,
    trials: int | None = None,
    only: Sequence[str] = (),
    workers: int | None = None,
    progress: bool = True,
    figures: bool = True,
    report: bool = True,
    training_sets: int | None = None,
    overlap: bool | None = None,
) -> list[ReproducedStudy]:
    """Record and analyse the bundled studies (``only``: names or reproduced tables) — each with its
    resilience report unless ``report`` is False — and write the index, which links them.

    ``training_sets`` evaluates every Groundhog Day arm against that many training sets (default: each
    study's own ``training_sets``).

    ``overlap``: analyse each study in a background process while the next one records
    (:mod:`groundhog.analysis_lane`), or (False) here, right after its recording; the files are the
    same either way. By default the studies overlap when it is safe: when this process has not
    loaded polars, whose thread pool a forked process cannot use if its parent started it (a
    notebook that has already analysed something analyses here). True overlaps regardless: for a
    caller that knows it has run no polars query.
    """
    out = Path(out)
    started = time.perf_counter()
    done: list[ReproducedStudy] = []
    studies = {s.name: s for s in _studies(only, training_sets)}
    rank = {name: k for k, name in enumerate(studies)}  # the tables' order: the index's and the result's
    if overlap is None:
        overlap = "polars" not in sys.modules
    lane = (
        AnalysisLane(_analyze_study, out, workers=workers, figures=figures, report=report, training_sets=training_sets)
        if overlap
        else None
    )
    if lane is not None:
        lane.start()  # forked now, before this process records anything

    def here(item: ReproducedStudy) -> None:
        _analyse_here(studies[item.name], item, out, workers, figures, report)

    def analysed(results: list[Analysed]) -> None:
        nonlocal lane
        for a in results:
            item = next(d for d in done if d.name == a.name)
            if a.error is None:
                _fill(item, a.seconds, a.missing, report)
                continue
            # Analysed again here, so that the error is raised as a foreground analysis raises it;
            # if it is not raised again, the rest of the run analyses here.
            assert lane is not None
            rest = [d for d in done if d.name in lane.pending]
            lane.close()
            lane = None
            for d in [item, *rest]:
                here(d)
        if results:
            _write_index(out, done, time.perf_counter() - started, bool(overlap))

    try:
        for study in _recording_order(list(studies.values()), trials) if overlap else studies.values():
            n = trials if trials is not None else study.trials
            t0 = time.perf_counter()
            rec = record_study(study, out=out, trials=n, run=RunOptions(workers=workers, progress=progress))
            item = ReproducedStudy(
                study.name,
                study.reproduces,
                study.title,
                n,
                rec.recorded,
                rec.skipped,
                time.perf_counter() - t0,
                0.0,
                StudyLayout.of(out, study.name).reports,
                rec.interrupted,
                differences=study_differences(study),
            )
            done.append(item)
            done.sort(key=lambda d: rank[d.name])
            if rec.interrupted:
                break
            if lane is None:
                here(item)
                _write_index(out, done, time.perf_counter() - started, bool(overlap))
            else:
                lane.submit(study, n)
                analysed(lane.ready())
        while lane is not None and lane.pending and not any(d.interrupted for d in done):
            analysed(lane.wait())  # (an interrupted run does not wait: the lane is stopped below)
    finally:
        if lane is not None:
            lane.close()
    for item in done:
        if not item.interrupted and not item.analysed:
            item.notes.append("not analysed: the run stopped first")
    _write_index(out, done, time.perf_counter() - started, bool(overlap))
    return done


def _recording_order(studies: list[Study], trials: int | None) -> list[Study]:
    """The studies with the most episodes first (in the tables' order among equals): the last
    analysis runs beside no recording, so the longest ones go where a recording follows them."""
    return sorted(studies, key=lambda s: -len(s.arms) * (trials if trials is not None else s.trials))


def _analyze_study(study: Study, **options: Any) -> StudyAnalysis:
    from analyze.study import analyze_study  # loads polars: not in this process while the lane may fork

    return analyze_study(study, **options)


def _analyse_here(
    study: Study, item: ReproducedStudy, out: Path, workers: int | None, figures: bool, report: bool
) -> None:
    t0 = time.perf_counter()
    result = _analyze_study(study, out=out, trials=item.trials, workers=workers, figures=figures, report=report)
    _fill(item, time.perf_counter() - t0, result.missing, report)


def _fill(item: ReproducedStudy, seconds: float, missing: Mapping[str, int], report: bool) -> None:
    item.analysed = True
    item.report = report
    item.analyze_seconds = seconds
    for arm, n in missing.items():
        if n:
            item.notes.append(f"arm {arm}: {n} trials missing")


def _write_index(out: Path, done: list[ReproducedStudy], total: float, overlapped: bool) -> None:
    how = (
        "each study analysed in the background while the next one recorded"
        if overlapped
        else "each study analysed after its recording"
    )
    lines = [
        "# Reproduced studies",
        "",
        f"{CODE_VERSION}; {len(done)} studies; {total / 60:.1f} minutes in all ({how}).",
        "",
        "| reproduces | study | trials per arm | episodes recorded (already present) | record | analyse | reports |",
        "|---|---|---:|---:|---:|---:|---|",
    ]
    for d in done:
        rel = d.reports.relative_to(out)
        lines.append(
            f"| {markdown_text(d.reproduces)} | {d.name} — {markdown_text(d.title)} | {d.trials} | "
            f"{d.recorded} ({d.skipped}) | "
            f"{d.record_seconds:.1f} s | {d.analyze_seconds:.1f} s | "
            + (f"[report]({rel}/report.html), " if d.report else "")
            + f"[table]({rel}/percent_change.md), "
            f"[statistics]({rel}/statistics.md), [figures]({rel}/figures) |"
            + (" " + markdown_text("; ".join(d.notes)) if d.notes else "")
        )
    lines += [
        "",
        "## Differences from the original experiments",
        "",
        "What each study changes from the experiment it reproduces: fixes every study of its world carries, "
        "scenario keys set away from the original code, and the study file's own notes.",
        "",
    ]
    for d in done:
        lines.append(f"### {markdown_text(d.reproduces)} — {d.name}")
        lines.append("")
        lines += [f"* {markdown_text(x)}" for x in d.differences] or ["* none: run as the original code ran it."]
        lines.append("")
    (out / "index.md").write_text("\n".join(lines) + "\n")
    rows = "\n".join(
        f"<tr><td>{html.escape(d.reproduces)}</td><td>{html.escape(d.name)} — {html.escape(d.title)}</td>"
        f"<td>{d.trials}</td><td>{d.recorded} ({d.skipped})</td><td>{d.record_seconds:.1f} s</td>"
        f"<td>{d.analyze_seconds:.1f} s</td><td>"
        + (f"<a href='{d.reports.relative_to(out)}/report.html'>report</a> · " if d.report else "")
        + f"<a href='{d.reports.relative_to(out)}/percent_change.md'>table</a> · "
        f"<a href='{d.reports.relative_to(out)}/statistics.md'>statistics</a> · "
        f"<a href='{d.reports.relative_to(out)}/figures/'>figures</a></td></tr>"
        for d in done
    )
    differences = "".join(
        f"<h3>{html.escape(d.reproduces)} — {html.escape(d.name)}</h3><ul>"
        + (
            "".join(f"<li>{html.escape(x)}</li>" for x in d.differences)
            or "<li>none: run as the original code ran it.</li>"
        )
        + "</ul>"
        for d in done
    )
    (out / "index.html").write_text(
        "<!doctype html><html><head><meta charset='utf-8'><title>Reproduced studies</title>"
        "<style>body{font-family:sans-serif}td,th{padding:4px 8px;border-bottom:1px solid #ddd}</style></head>"
        f"<body><h1>Reproduced studies</h1><p>{html.escape(CODE_VERSION)}; {len(done)} studies; "
        f"{total / 60:.1f} minutes in all ({how}).</p>"
        "<table><tr><th>reproduces</th><th>study</th><th>trials per arm</th>"
        f"<th>recorded (present)</th><th>record</th><th>analyse</th><th>reports</th></tr>{rows}</table>"
        f"<h2>Differences from the original experiments</h2>{differences}</body></html>\n"
    )
