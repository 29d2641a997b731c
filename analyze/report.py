"""The resilience report: one self-contained HTML file and a LaTeX table set per study.

For every comparison (a method group against its baseline group) and every column it gives the
dissertation's percent-change table, n per arm, bootstrap 95 % confidence intervals of the percent
change of the median and of the lower quartile (percentile intervals, 2000 resamples of both
arms, seeded), the two-sided Mann–Whitney U and two-sample Kolmogorov–Smirnov p-values with a
Benjamini–Hochberg false-discovery-rate correction across every test of the report, eCDF and box
plots on shared axes (embedded as PNG), and a verdict in words that follows the reading of
dissertation Appendix B: a method is *more resilient* than the baseline when its median and
lower quartile lie to the right (higher U) and its inter-quartile range is no wider (an eCDF at
least as steep); *less resilient* when both lie to the left; otherwise the evidence is mixed. The
strength of the evidence is stated from the intervals and the corrected p-values. Every table
and figure carries a provenance line: study file sha256, number of episodes, code version.
"""

from __future__ import annotations

import base64
import html
import math
import re
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from record.config import Study
from record.version import CODE_VERSION

from .escaping import latex_text
from .percent_change import comparison_key, format_percent, percent_change
from .plots import box_plot, ecdf_plot, shared_xlim
from .stats import STATISTIC_LABELS, STATISTICS, describe

__all__ = ["ColumnEvidence", "bootstrap_ci", "column_evidence", "write_report"]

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


def column_evidence(column: str, base: np.ndarray, method: np.ndarray, rng: np.random.Generator) -> ColumnEvidence:
    from scipy.stats import ks_2samp, mannwhitneyu

    db, dm = describe(base), describe(method)
    iqr = lambda u: float(np.quantile(u, 0.75) - np.quantile(u, 0.25))  # noqa: E731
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
        iqr_base=iqr(base),
        iqr_method=iqr(method),
        mwu_p=mwu,
        ks_p=ks,
        median_diff=float(dm["median"] - db["median"]),
        median_diff_ci=bootstrap_diff_ci(base, method, 0.5, rng),
        base_median=float(db["median"]),
    )


def _verdict(e: ColumnEvidence, method: str, baseline: str, column: str) -> str:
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
    caution = (
        f" Caution: the baseline's median ({e.base_median:.1f}) is near 0 against its inter-quartile range "
        f"({e.iqr_base:.1f}), so the percent changes are unstable; read the difference in U."
        if e.near_zero
        else ""
    )
    return _reading(e, method, baseline, column, right, left, steep, shift, spread, p) + caution


def _reading(
    e: ColumnEvidence,
    method: str,
    baseline: str,
    column: str,
    right: bool,
    left: bool,
    steep: bool,
    shift: str,
    spread: str,
    p: str,
) -> str:
    if right and steep:
        strength = "strong" if e.mwu_q < 0.01 else "moderate" if e.mwu_q < 0.05 else "weak"
        return (
            f"{method} is more resilient than {baseline} under {column}: {shift}; {spread}. Evidence: {strength} ({p})."
        )
    if right:
        return (
            f"{method} performs better than {baseline} under {column} ({shift}) but spreads wider "
            f"({spread}), so it is not more resilient by the dissertation's reading ({p})."
        )
    if left:
        strength = "strong" if e.mwu_q < 0.01 else "moderate" if e.mwu_q < 0.05 else "weak"
        return (
            f"{method} is less resilient than {baseline} under {column}: {shift}; {spread}. Evidence: {strength} ({p})."
        )
    return (
        f"No clear difference between {method} and {baseline} under {column}: the 95 % intervals of the "
        f"median and lower-quartile changes include 0 or disagree ({shift}; {spread}; {p})."
    )


_SUP = re.compile(r"\^([A-Za-z0-9]+)")


def label_html(text: str) -> str:
    """A label as HTML: escaped, with ``X^t`` (the dissertation's T0^t) as X<sup>t</sup>."""
    return _SUP.sub(r"<sup>\1</sup>", html.escape(text))


def label_latex(text: str) -> str:
    """A label as LaTeX: escaped, with ``X^t`` as X\textsuperscript{t}."""
    parts = _SUP.split(text)  # text, superscript, text, …
    return "".join(
        latex_text(p) if k % 2 == 0 else f"\\textsuperscript{{{latex_text(p)}}}" for k, p in enumerate(parts)
    )


def _bh(p: list[float]) -> list[float]:
    from scipy.stats import false_discovery_control

    arr = np.asarray(p, dtype=float)
    return false_discovery_control(arr, method="bh").tolist() if arr.size else []


def _png(path_stems: list[Path]) -> list[str]:
    out = []
    for stem in path_stems:
        if stem.suffix == ".png":
            out.append(base64.b64encode(stem.read_bytes()).decode())
    return out


def write_report(
    study: Study,
    samples: dict[str, np.ndarray],
    percent_rows: list,
    reports: Path,
    *,
    episodes: int,
    seed: int = 0,
    progress: bool = False,
    sections: Sequence[str] = (),
) -> list[Path]:
    """Write ``report.html`` and ``report.tex`` under ``reports``; returns their paths (``progress``:
    a bar on stderr over the comparisons' columns, whose bootstrap intervals and figures take the time;
    ``sections``: further HTML sections of study-specific analyses, appended in order)."""
    rng = np.random.default_rng(seed)
    provenance = (
        f"study file sha256 {study.sha256[:16]} · {episodes} episodes · {CODE_VERSION} · "
        f"{BOOTSTRAP} bootstrap resamples"
    )
    compared: list[tuple[str, str, str, list[ColumnEvidence]]] = []
    n_cells = sum(len(c.methods) for c in study.comparisons) * len(study.column_labels)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=2 * n_cells, desc=f"report {study.name}", unit="cell", dynamic_ncols=True)
    for comp in study.comparisons:
        for method in comp.methods:
            cells = []
            for column, clabel in study.column_labels.items():
                if bar is not None:
                    bar.update(1)
                b = samples.get(study.arm_for(comp.baseline, column).name)
                m = samples.get(study.arm_for(method, column).name)
                if b is None or m is None or not len(b) or not len(m):
                    continue
                cells.append(column_evidence(clabel, b, m, rng))
            compared.append((comp.name, method, comp.baseline, cells))
    # One false-discovery-rate correction across every test of the report.
    ps = [p for _n, _m, _b, cells in compared for e in cells for p in (e.mwu_p, e.ks_p)]
    qs = iter(_bh(ps))
    for _n, method, baseline, cells in compared:
        for e in cells:
            e.mwu_q, e.ks_q = next(qs), next(qs)
            e.verdict = _verdict(e, study.group_labels[method], study.group_labels[baseline], e.column)

    present = [s for s in samples.values() if len(s)]
    xlim = shared_xlim(present) if present else (0.0, 1.0)
    body = [
        f"<h1>{html.escape(study.title)}</h1>",
        f"<p>Study <code>{html.escape(study.name)}</code> reproduces {html.escape(study.reproduces)}.</p>",
        f"<p>{html.escape(study.description.strip())}</p>",
    ]
    tex = [
        "% Resilience tables generated by groundhog; needs \\usepackage{booktabs}",
        f"% {provenance}",
    ]
    with tempfile.TemporaryDirectory(prefix="groundhog-report-") as tmp:
        for k, (name, method, baseline, cells) in enumerate(compared):
            mlabel, blabel = study.group_labels[method], study.group_labels[baseline]
            title = f"{name + ': ' if name else ''}{mlabel} against {blabel}"
            body.append(f"<h2>{label_html(title)}</h2>")
            key = comparison_key(method, baseline)
            rows = [r for r in percent_rows if r.comparison == key]
            cols = [e.column for e in cells]
            body.append(_percent_table(rows, study, cols))
            body.append(_arm_table(study, samples, baseline, method))
            body.append(_evidence_table(cells))
            body.append("<ul class='verdicts'>" + "".join(f"<li>{label_html(e.verdict)}</li>" for e in cells) + "</ul>")
            for column, clabel in study.column_labels.items():
                if bar is not None:
                    bar.update(1)
                b = samples.get(study.arm_for(baseline, column).name)
                m = samples.get(study.arm_for(method, column).name)
                if b is None or m is None:
                    continue
                series = [(blabel, b), (mlabel, m)]
                stem = Path(tmp) / f"c{k}-{column}"
                counts = f"{len(b)} and {len(m)} episodes"
                pngs = _png(
                    ecdf_plot(
                        series,
                        title=f"{study.name}: {clabel}",
                        xlim=xlim,
                        path_stem=stem.with_name(stem.name + "-ecdf"),
                    )
                )
                pngs += _png(
                    box_plot(
                        series, title=f"{study.name}: {clabel}", xlim=xlim, path_stem=stem.with_name(stem.name + "-box")
                    )
                )
                body.append(
                    "<figure>"
                    + "".join(
                        f"<img alt='{html.escape(kind)} of U, {html.escape(clabel)}' src='data:image/png;base64,{p}'>"
                        for kind, p in zip(("eCDF", "box plot"), pngs, strict=False)
                    )
                    + f"<figcaption>{label_html(clabel)}: eCDF and box plot of U of {html.escape(blabel)} and "
                    f"{html.escape(mlabel)} ({counts})</figcaption></figure>"
                )
            body.append(f"<p class='prov'>{html.escape(provenance)}</p>")
            tex += _latex(title, rows, cells, study, cols, provenance)
    body += sections
    doc = (
        "<!doctype html><html lang='en'><head><meta charset='utf-8'>"
        f"<title>{html.escape(study.title)} — resilience report</title><style>"
        "body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em}"
        # cells wrap only between words ("[+215.83%, +442.64%]" after its comma), so wide tables fit the page
        "table{border-collapse:collapse;margin:1em 0}td,th{padding:3px 8px;border-bottom:1px solid #ccc;"
        "text-align:right}th:first-child,td:first-child{text-align:left}.n{white-space:nowrap}"
        "img{max-width:48%}"
        ".prov,figcaption{color:#555;font-size:90%}</style></head><body>" + "\n".join(body) + "</body></html>\n"
    )
    if bar is not None:
        bar.close()
    html_path = reports / "report.html"
    html_path.write_text(doc, encoding="utf-8")
    tex_path = reports / "report.tex"
    tex_path.write_text("\n".join(tex) + "\n", encoding="utf-8")
    return [html_path, tex_path]


#: Marks a percent change whose baseline median is near 0 (explained under the table).
_NEAR_ZERO = "<sup title='baseline median near 0: read the difference in U'>†</sup>"


def _n(number: str) -> str:
    """A number that never breaks across lines (a cell may wrap between its numbers, not inside one)."""
    return f"<span class='n'>{number}</span>"


def _percent_table(rows: list, study: Study, cols: list[str]) -> str:
    by = {(r.column, r.statistic): r.percent_change for r in rows}
    labels = dict(study.column_labels)
    keys = [k for k, v in labels.items() if v in cols]
    out = ["<table><tr><th>Statistic</th>" + "".join(f"<th>{label_html(labels[k])}</th>" for k in keys) + "</tr>"]
    for stat in STATISTICS:
        cells = "".join(f"<td>{format_percent(by.get((k, stat), math.nan))}</td>" for k in keys)
        out.append(f"<tr><td>{STATISTIC_LABELS[stat]}</td>{cells}</tr>")
    return "".join(out) + "</table>"


def _arm_table(study: Study, samples: dict[str, np.ndarray], baseline: str, method: str) -> str:
    head = (
        "<table><tr><th>Arm</th><th>n</th>" + "".join(f"<th>{STATISTIC_LABELS[s]}</th>" for s in STATISTICS) + "</tr>"
    )
    rows = []
    for column, clabel in study.column_labels.items():
        for group in (baseline, method):
            u = samples.get(study.arm_for(group, column).name)
            if u is None or not len(u):
                continue
            d = describe(u)
            label = f"{study.group_labels[group]}, {clabel}"
            rows.append(
                f"<tr><td>{label_html(label)}</td><td>{len(u)}</td>"
                + "".join(f"<td>{d[s]:.2f}</td>" for s in STATISTICS)
                + "</tr>"
            )
    return head + "".join(rows) + "</table>"


def _evidence_table(cells: list[ColumnEvidence]) -> str:
    head = (
        "<table><tr><th>Column</th><th>n (base, method)</th><th>median Δ [95 % CI]</th>"
        "<th>median difference in U [95 % CI]</th>"
        "<th>lower quartile Δ [95 % CI]</th><th>IQR (base, method)</th><th>Mann–Whitney p (FDR)</th>"
        "<th>KS p (FDR)</th></tr>"
    )
    rows = "".join(
        f"<tr><td>{label_html(e.column)}</td><td>{e.n_base}, {e.n_method}</td>"
        f"<td>{_n(format_percent(e.median_pct))} [{_n(format_percent(e.median_ci[0]))}, "
        f"{_n(format_percent(e.median_ci[1]))}]{_NEAR_ZERO if e.near_zero else ''}</td>"
        f"<td>{_n(f'{e.median_diff:+.1f}')} [{_n(f'{e.median_diff_ci[0]:+.1f}')}, "
        f"{_n(f'{e.median_diff_ci[1]:+.1f}')}]</td>"
        f"<td>{_n(format_percent(e.lq_pct))} [{_n(format_percent(e.lq_ci[0]))}, {_n(format_percent(e.lq_ci[1]))}]</td>"
        f"<td>{e.iqr_base:.1f}, {e.iqr_method:.1f}</td><td>{_n(f'{e.mwu_p:.2g}')} ({_n(f'{e.mwu_q:.2g}')})</td>"
        f"<td>{_n(f'{e.ks_p:.2g}')} ({_n(f'{e.ks_q:.2g}')})</td></tr>"
        for e in cells
    )
    note = (
        "<p class='prov'>† The baseline's median is within a tenth of its inter-quartile range of 0: the "
        "percent change divides by almost nothing; read the difference in U.</p>"
        if any(e.near_zero for e in cells)
        else ""
    )
    return head + rows + "</table>" + note


def _latex(
    title: str, rows: list, cells: list[ColumnEvidence], study: Study, cols: list[str], provenance: str
) -> list[str]:
    by = {(r.column, r.statistic): r.percent_change for r in rows}
    labels = dict(study.column_labels)
    keys = [k for k, v in labels.items() if v in cols]
    fmt = lambda v: latex_text(format_percent(v))  # noqa: E731
    out = [
        "\\begin{table}[ht]",
        "\\centering",
        f"\\caption{{{label_latex(title)}}}",
        "\\begin{tabular}{l" + "r" * len(keys) + "}",
        "\\toprule",
        "Statistic & " + " & ".join(label_latex(labels[k]) for k in keys) + " \\\\",
        "\\midrule",
    ]
    for stat in STATISTICS:
        out.append(
            f"{STATISTIC_LABELS[stat]} & " + " & ".join(fmt(by.get((k, stat), math.nan)) for k in keys) + " \\\\"
        )
    out.append("\\midrule")
    out.append(
        "Median 95\\,\\% CI & " + " & ".join(f"[{fmt(e.median_ci[0])}, {fmt(e.median_ci[1])}]" for e in cells) + " \\\\"
    )
    out.append(
        "Lower quartile 95\\,\\% CI & " + " & ".join(f"[{fmt(e.lq_ci[0])}, {fmt(e.lq_ci[1])}]" for e in cells) + " \\\\"
    )
    out.append(
        "Median difference in $U$ & "
        + " & ".join(f"{e.median_diff:+.1f} [{e.median_diff_ci[0]:+.1f}, {e.median_diff_ci[1]:+.1f}]" for e in cells)
        + " \\\\"
    )
    out.append("Mann--Whitney $p$ (FDR) & " + " & ".join(f"{e.mwu_q:.2g}" for e in cells) + " \\\\")
    out += [
        "\\bottomrule",
        "\\end{tabular}",
        f"\\par\\smallskip{{\\footnotesize {latex_text(provenance)}}}",
        "\\end{table}",
        "",
    ]
    return out
