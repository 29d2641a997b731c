"""The resilience report: one self-contained HTML file and a LaTeX table set per study.

:mod:`.evidence` computes what the report says — per comparison and column the percent changes
with bootstrap intervals, the difference in U, Mann–Whitney and Kolmogorov–Smirnov tests with one
false-discovery-rate correction, and a verdict in words (dissertation Appendix B's reading) — and
:mod:`.document` (HTML, from a template) and :mod:`.latex` show it, with eCDF and box plots on
shared axes embedded as PNG. Every table and figure carries a provenance line: study file sha256,
number of episodes, code version.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from record.config import Study
from record.version import CODE_VERSION

from ..percent_change import PercentChangeRow
from ..plots import box_plot, ecdf_plot, shared_xlim
from .document import Figure, label_html, render_html
from .evidence import (
    BOOTSTRAP,
    ColumnEvidence,
    ComparisonEvidence,
    bootstrap_ci,
    bootstrap_diff_ci,
    column_evidence,
    resilience_evidence,
    verdict,
)
from .latex import label_latex, latex_tables

__all__ = [
    "BOOTSTRAP",
    "U_PER_ROBOT",
    "U_TOTAL",
    "ColumnEvidence",
    "ComparisonEvidence",
    "bootstrap_ci",
    "bootstrap_diff_ci",
    "column_evidence",
    "label_html",
    "label_latex",
    "resilience_evidence",
    "verdict",
    "write_report",
]


#: What a sample value of U is: a one-agent episode's return, or a swarm episode's mean over its robots.
U_TOTAL = "U, the episode's total reward"
U_PER_ROBOT = "U, the episode's total reward per robot (Σ U over its robots ÷ their number)"


def _axis(u_label: str) -> str:
    return "U per robot (Σ U ÷ robots)" if u_label == U_PER_ROBOT else "U (total reward)"


def _figures(
    study: Study,
    comparisons: list[ComparisonEvidence],
    samples: dict[str, np.ndarray],
    tmp: Path,
    step: Callable[[], None] | None,
    xlabel: str,
) -> dict[str, list[Figure]]:
    """Each comparison's eCDF and box plot per column, as PNG files under ``tmp`` — each column on an
    axis of its own (the two arms compared there share it), so no column is a sliver of another's."""
    out: dict[str, list[Figure]] = {}
    for k, c in enumerate(comparisons):
        mlabel, blabel = study.group_labels[c.method], study.group_labels[c.baseline]
        figures = out.setdefault(c.key, [])
        for column, clabel in study.column_labels.items():
            if step is not None:
                step()
            b = samples.get(study.arm_for(c.baseline, column).name)
            m = samples.get(study.arm_for(c.method, column).name)
            if b is None or m is None:
                continue
            series = [(blabel, b), (mlabel, m)]
            present = [u for _label, u in series if len(u)]
            xlim = shared_xlim(present) if present else (0.0, 1.0)
            stem = tmp / f"c{k}-{column}"
            title = f"{study.name}: {clabel}"
            ecdf, box = stem.with_name(stem.name + "-ecdf"), stem.with_name(stem.name + "-box")
            # PNG only: the page embeds them (the study's figures folder has the SVGs for a paper)
            files = ecdf_plot(series, title=title, xlim=xlim, path_stem=ecdf, xlabel=xlabel, formats=("png",))
            files += box_plot(series, title=title, xlim=xlim, path_stem=box, xlabel=xlabel, formats=("png",))
            pngs = tuple(files)
            figures.append(Figure(clabel, blabel, mlabel, f"{len(b)} and {len(m)} episodes", pngs))
    return out


def write_report(
    study: Study,
    samples: dict[str, np.ndarray],
    percent_rows: list[PercentChangeRow],
    reports: Path,
    *,
    episodes: int,
    seed: int = 0,
    progress: bool = False,
    sections: Sequence[str] = (),
    u_label: str = U_TOTAL,
) -> list[Path]:
    """Write ``report.html`` and ``report.tex`` under ``reports``; returns their paths (``progress``:
    a bar on stderr over the comparisons' columns, whose bootstrap intervals and figures take the time;
    ``sections``: further HTML sections of study-specific analyses, appended in order; ``u_label``:
    what each sample value is, for the axes and captions — :data:`U_TOTAL` or :data:`U_PER_ROBOT`)."""
    provenance = (
        f"study file sha256 {study.sha256[:16]} · {episodes} episodes · {CODE_VERSION} · "
        f"{BOOTSTRAP} bootstrap resamples"
    )
    bar = None
    if progress:
        from tqdm import tqdm

        n_cells = sum(len(c.methods) for c in study.comparisons) * len(study.column_labels)
        bar = tqdm(total=2 * n_cells, desc=f"report {study.name}", unit="cell", dynamic_ncols=True)
    step = (lambda: bar.update(1)) if bar is not None else None
    try:
        comparisons = resilience_evidence(study, samples, percent_rows, seed=seed, step=step)
        with tempfile.TemporaryDirectory(prefix="groundhog-report-") as tmp:
            figures = _figures(study, comparisons, samples, Path(tmp), step, _axis(u_label))
            page = render_html(study, comparisons, samples, figures, provenance, sections, u_label)
    finally:
        if bar is not None:
            bar.close()
    html_path = reports / "report.html"
    html_path.write_text(page, encoding="utf-8")
    tex_path = reports / "report.tex"
    tex_path.write_text(latex_tables(comparisons, study, provenance), encoding="utf-8")
    return [html_path, tex_path]
