"""Analyse a recorded study: episodes → tables → statistics → percent-change tables and figures.

Everything is derived from the episode files under ``OUT/<study>/episodes`` (through the Parquet
cache of :mod:`analyze.tables.export`); nothing is simulated. Outputs go to ``OUT/<study>/reports``:

* ``percent_change.md`` and ``percent_change.csv`` — one table per comparison and method;
* ``statistics.md`` and ``statistics.csv`` — the statistics of every arm;
* ``figures/ecdf_<group>.{png,svg}``, ``figures/box_<group>.{png,svg}`` — per group, one curve or
  box per column (the original's layout), and ``figures/ecdf_column-<column>.{png,svg}``,
  ``figures/box_column-<column>.{png,svg}`` — per column, baseline against methods;
* ``summary.json`` — counts, missing and incomplete trials, and where everything is.
"""

from __future__ import annotations

import csv
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import polars as pl

from record.config import Arm, MultiModelPOMDPPolicy, Study, SwarmScenario, TrafficScenario
from record.episode import StudyLayout
from record.version import CODE_VERSION

from .errors import NoEpisodesError
from .escaping import markdown_text
from .percent_change import PercentChangeRow, comparison_key, percent_change, write_csv, write_markdown
from .plots import box_plot, ecdf_plot, shared_xlim
from .specialization import specialization_table, write_specialization
from .stats import STATISTIC_LABELS, STATISTICS, ArmStatistics, arm_statistics, trial_values
from .tables.export import ArmExport
from .tables.object_store import ObjectStore
from .tables.source import LocalTables, StoredTables, TableSource

__all__ = ["StudyAnalysis", "analyze_study", "comparison_titles", "percent_change_rows"]


@dataclass
class StudyAnalysis:
    """What :func:`analyze_study` produced.

    Attributes:
        study: the study name; ``reports`` the report directory.
        arms: per arm, the export result (episodes found, incomplete, invalid).
        statistics: per arm, its statistics.
        percent_change: every cell of every percent-change table.
        files: the files written.
        missing: per arm, how many of the expected trials have no complete episode.
    """

    study: str
    reports: Path
    arms: dict[str, ArmExport] = field(default_factory=dict)
    statistics: dict[str, ArmStatistics] = field(default_factory=dict)
    percent_change: list[PercentChangeRow] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)
    missing: dict[str, int] = field(default_factory=dict)
    #: The trials per arm the analysis was asked for (and uses: trials 0 … expected − 1).
    expected: int = 0

    @property
    def used(self) -> int:
        """The episodes the statistics rest on (each arm's trials below ``expected``)."""
        return sum(s.n for s in self.statistics.values())

    seconds: float = 0.0


def analyze_study(
    study: Study,
    *,
    out: Path,
    trials: int | None = None,
    figures: bool = True,
    workers: int | None = None,
    report: bool = False,
    progress: bool = False,
    tables_from: ObjectStore | None = None,
) -> StudyAnalysis:
    """Analyse the episodes of ``study`` recorded under ``OUT/<study>``.

    Args:
        study: the decoded study.
        out: output root (the same as for ``record``).
        trials: the trials per arm to analyse — trials 0 … trials − 1 of each arm, the rest left out —
            and to report missing (default: the study's).
        figures: also draw the figures.
        workers: processes converting arms to Parquet in parallel (default: one per core).
        report: also write the resilience report (``report.html``, ``report.tex``; :mod:`analyze.report`).
        progress: show a progress bar on stderr while the report is written.
        tables_from: analyse the tables that :meth:`ObjectStore.upload` put on an object store
            instead of converting the episodes under ``out`` (the reports are still written under
            ``OUT/<study>/reports``; the analyses that read episodes themselves — the traffic vote,
            the diverse swarms' specialization — need the episodes and are left out).

    Raises:
        NoEpisodesError: no arm of a comparison has a complete episode.
    """
    started = time.perf_counter()
    layout = StudyLayout.of(out, study.name)
    source: TableSource = StoredTables(tables_from) if tables_from is not None else LocalTables(layout)
    expected = study.trials if trials is None else trials
    result = StudyAnalysis(study=study.name, reports=layout.reports, expected=expected)
    tables = source.read(study, workers=workers)
    layout.derived(layout.reports)  # a real folder with no links in it: nothing written there can escape
    for exp in tables.exports:
        result.arms[exp.arm] = exp
        result.missing[exp.arm] = expected - len({t for t in exp.trials if t < expected})
    recorded = [a for a in study.arms if a.name in tables.frames]
    needed = {
        study.arm_for(g, c).name
        for comp in study.comparisons
        for g in (comp.baseline, *comp.methods)
        for c in study.column_labels
    }
    if not needed & set(tables.frames):
        raise NoEpisodesError(
            f"study {study.name}: no complete episode for any arm under {source.where}: record the study into "
            f"{out} first"
        )
    # Arms without episodes are reported as missing; their table cells stay empty.
    episodes = pl.concat([tables.frames[a.name] for a in recorded])
    result.statistics = arm_statistics(episodes.to_arrow(), trials=expected)
    per_trial = trial_values(episodes.filter(pl.col("trial") < expected))  # exactly the trials asked for
    samples = {a: per_trial.filter(pl.col("arm") == a)["U"].to_numpy() for a in result.statistics}
    result.percent_change = percent_change_rows(study, result.statistics)
    spread_html = _write_tables(study, result)
    from .report import U_PER_ROBOT, U_TOTAL

    several = episodes.height > 0 and bool((episodes["n_agents"] > 1).any())
    u_label = U_PER_ROBOT if several else U_TOTAL
    if figures:
        result.files += _figures(study, result, samples, layout.figures, u_label)
    sections = _traffic_vote(study, recorded, layout, expected, workers, result) if source.has_episodes else []
    sections += spread_html
    if report:
        from .report import write_report

        result.files += write_report(
            study,
            samples,
            result.percent_change,
            layout.reports,
            episodes=result.used,
            progress=progress,
            sections=sections,
            u_label=u_label,
        )
    if source.has_episodes:
        _specialization(study, recorded, layout, expected, result)
    result.seconds = time.perf_counter() - started
    summary = layout.reports / "summary.json"
    summary.write_text(json.dumps(_summary(study, result), indent=2) + "\n", encoding="utf-8")
    result.files.append(summary)
    return result


def comparison_titles(study: Study) -> list[tuple[str, str]]:
    """Every (comparison key, title) of the study, in table order."""
    titles: list[tuple[str, str]] = []
    for comp in study.comparisons:
        for method in comp.methods:
            title = f"{study.group_labels[method]} against {study.group_labels[comp.baseline]}"
            titles.append((comparison_key(method, comp.baseline), f"{comp.name}: {title}" if comp.name else title))
    return titles


def percent_change_rows(study: Study, statistics: dict[str, ArmStatistics]) -> list[PercentChangeRow]:
    """Every cell of every percent-change table: each method against its baseline, per column and
    statistic (cells whose arms have no episodes are left out)."""
    rows: list[PercentChangeRow] = []
    for comp in study.comparisons:
        for method in comp.methods:
            key = comparison_key(method, comp.baseline)
            for column in study.column_labels:
                base = statistics.get(study.arm_for(comp.baseline, column).name)
                meth = statistics.get(study.arm_for(method, column).name)
                if base is None or meth is None:
                    continue
                for stat in STATISTICS:
                    b, m = base.values[stat], meth.values[stat]
                    rows.append(PercentChangeRow(key, column, stat, b, m, percent_change(m, b)))
    return rows


def _write_tables(study: Study, result: StudyAnalysis) -> list[str]:
    """The percent-change and statistics tables (Markdown and CSV); returns the report's HTML
    sections of the training-set spread, if any."""
    reports = result.reports
    columns = list(study.column_labels.items())
    pct_md = reports / "percent_change.md"
    header = _header(study, result)
    spread_md, spread_html = _training_sets(study, result, header)
    pct_md.write_text(
        header
        + "\n## Percent change against the baseline\n\n"
        + write_markdown(result.percent_change, comparisons=comparison_titles(study), columns=columns)
        + spread_md,
        encoding="utf-8",
    )
    pct_csv = reports / "percent_change.csv"
    write_csv(result.percent_change, pct_csv)
    stats_md, stats_csv = _write_statistics(study, result, reports, header)
    result.files += [pct_md, pct_csv, stats_md, stats_csv]
    return spread_html


def _specialization(study: Study, recorded: list[Arm], layout: StudyLayout, trials: int, result: StudyAnalysis) -> None:
    """The diverse swarms' specialization table (:mod:`analyze.specialization`), if any arm is diverse."""
    diverse = [
        a.name for a in recorded if isinstance(a.scenario, SwarmScenario) and len(set(a.scenario.personalities)) > 1
    ]
    if not diverse:
        return
    rows = specialization_table(layout, diverse, trials=trials)
    if rows:
        labels = {a.name: f"{a.group_label}, {a.column_label}" for a in study.arms}
        result.files += write_specialization(rows, labels=labels, layout=layout)


def _traffic_vote(
    study: Study, recorded: list[Arm], layout: StudyLayout, trials: int, workers: int | None, result: StudyAnalysis
) -> list[str]:
    """The vote analysis of the multi-model traffic arms (:mod:`analyze.traffic_vote`); its report section."""
    voting = [
        (a.name, a.scenario.policy.arbitration, f"{a.scenario.true_transition}/{a.scenario.true_observation}")
        for a in recorded
        if isinstance(a.scenario, TrafficScenario) and isinstance(a.scenario.policy, MultiModelPOMDPPolicy)
    ]
    if not voting:
        return []
    from .traffic_vote import vote_html, vote_summary, write_vote_analysis

    invalid = {arm: {path.name for path, _reason in export.invalid} for arm, export in result.arms.items()}
    votes = vote_summary(layout, voting, trials=trials, workers=workers, invalid=invalid)
    if not votes:
        return []
    labels = {a.name: f"{a.group_label}, {a.column_label}" for a in study.arms}
    files = write_vote_analysis(votes, labels=labels, layout=layout)
    result.files += files
    return [vote_html(votes, labels=labels, figure=next((f for f in files if f.suffix == ".png"), None))]


def _training_sets(study: Study, result: StudyAnalysis, header: str) -> tuple[str, list[str]]:
    """The spread of the Groundhog Day arms over training sets (:mod:`analyze.training_sets`): written
    to its own files; returned as a Markdown section and an HTML section for the report."""
    if not any(a.training_set for a in study.arms):
        return "", []
    from .training_sets import training_set_cells, training_sets_html, training_sets_markdown, write_training_sets

    cells = training_set_cells(study, result.statistics)
    if not cells:
        return "", []
    result.files += write_training_sets(cells, study, result.reports, header)
    return "\n" + training_sets_markdown(cells, study), [training_sets_html(cells, study)]


def _header(study: Study, result: StudyAnalysis) -> str:
    n = result.used
    lines = [
        f"# {markdown_text(study.title)}",
        "",
        f"Study `{study.name}` — reproduces {markdown_text(study.reproduces)}. "
        f"{n} episodes; study file sha256 `{study.sha256[:16]}`; {CODE_VERSION}.",
        "",
    ]
    problems = [
        f"* arm `{arm}`: {result.missing[arm]} of the expected trials missing"
        + (f", {len(e.incomplete)} incomplete (.partial)" if e.incomplete else "")
        + (f", {len(e.invalid)} invalid" if e.invalid else "")
        + (f", {e.unverifiable} summary-only imports whose numbers no check can recompute" if e.unverifiable else "")
        for arm, e in result.arms.items()
        if result.missing[arm] or e.incomplete or e.invalid or e.unverifiable
    ]
    if problems:
        lines += ["**Not every trial is present:**", "", *problems, ""]
    return "\n".join(lines)


def _write_statistics(study: Study, result: StudyAnalysis, reports: Path, header: str) -> tuple[Path, Path]:
    md = [header, "## Statistics of U per arm", ""]
    cols = [
        "Arm",
        "Group",
        "Column",
        "n",
        *(STATISTIC_LABELS[s] for s in STATISTICS),
        "Food delivered",
        "Battery died %",
        "Distance",
        "Home visits",
    ]
    md.append("| " + " | ".join(cols) + " |")
    md.append("|---|---|---|" + "---:|" * (len(cols) - 3))
    csv_path = reports / "statistics.csv"
    with open(csv_path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(
            [
                "arm",
                "group",
                "column",
                "n",
                *STATISTICS,
                "food_delivered_mean",
                "battery_died_percent",
                "distance_mean",
                "home_visits_mean",
            ]
        )
        for arm in study.arms:
            s = result.statistics.get(arm.name)
            if s is None:
                continue
            vals = [s.values[k] for k in STATISTICS]
            extra = [s.food_delivered_mean, s.battery_died_percent, s.distance_mean, s.home_visits_mean]
            w.writerow([arm.name, arm.group, arm.column, s.n, *map(repr, vals), *map(repr, extra)])
            md.append(
                f"| {arm.name} | {markdown_text(arm.group_label)} | {markdown_text(arm.column_label)} | {s.n} | "
                + " | ".join(f"{v:.2f}" for v in vals)
                + " | "
                + " | ".join(f"{v:.2f}" for v in extra)
                + " |"
            )
    md_path = reports / "statistics.md"
    md_path.write_text("\n".join(md) + "\n", encoding="utf-8")
    return md_path, csv_path


def _figures(
    study: Study, result: StudyAnalysis, samples: dict[str, np.ndarray], fig_dir: Path, u_label: str
) -> list[Path]:
    """Per group, its columns on one axis (to compare the conditions); per column, the compared
    groups on that column's own axis."""
    from .report import U_PER_ROBOT

    xlabel = "U per robot (Σ U ÷ robots)" if u_label == U_PER_ROBOT else "U (total reward)"
    files: list[Path] = []
    for group, glabel in study.group_labels.items():
        series = [
            (clabel, samples[study.arm_for(group, col).name])
            for col, clabel in study.column_labels.items()
            if study.arm_for(group, col).name in samples
        ]
        if not series or not any(len(u) for _label, u in series):
            continue
        xlim = shared_xlim([u for _label, u in series if len(u)])
        title, stem = f"{study.name}: {glabel}", fig_dir / f"ecdf_{group}"
        files += ecdf_plot(series, title=title, xlim=xlim, path_stem=stem, xlabel=xlabel)
        files += box_plot(series, title=title, xlim=xlim, path_stem=fig_dir / f"box_{group}", xlabel=xlabel)
    groups_in_comparisons: list[str] = []
    for comp in study.comparisons:
        for g in (comp.baseline, *comp.methods):
            if g not in groups_in_comparisons:
                groups_in_comparisons.append(g)
    for col, clabel in study.column_labels.items():
        series = [
            (study.group_labels[g], samples[study.arm_for(g, col).name])
            for g in groups_in_comparisons
            if study.arm_for(g, col).name in samples
        ]
        if not series or not any(len(u) for _label, u in series):
            continue
        xlim = shared_xlim([u for _label, u in series if len(u)])
        title = f"{study.name}: {clabel}"
        ecdf, box = fig_dir / f"ecdf_column-{col}", fig_dir / f"box_column-{col}"
        files += ecdf_plot(series, title=title, xlim=xlim, path_stem=ecdf, xlabel=xlabel)
        files += box_plot(series, title=title, xlim=xlim, path_stem=box, xlabel=xlabel)
    return files


def _summary(study: Study, result: StudyAnalysis) -> dict:
    return {
        "study": study.name,
        "reproduces": study.reproduces,
        "study_sha256": study.sha256,
        "code_version": CODE_VERSION,
        "arms": {
            arm: {
                "episodes": e.episodes,
                "missing": result.missing[arm],
                "incomplete": [str(p) for p in e.incomplete],
                "invalid": [[str(p), r] for p, r in e.invalid],
                "unverifiable": e.unverifiable,
            }
            for arm, e in result.arms.items()
        },
        "files": [str(p.relative_to(result.reports)) for p in result.files],
        "seconds": round(result.seconds, 3),
    }
