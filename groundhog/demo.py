"""``groundhog demo``: record the two single-robot studies at a reduced trial count and analyse them."""

from __future__ import annotations

import time
from pathlib import Path

from analyze.study import analyze_study
from record.config import load_study, resolve_study
from record.run import RunOptions, record_study

__all__ = ["DEMO_STUDIES", "run_demo"]

DEMO_STUDIES = ("single-fsm-vs-mdp", "single-mmmdp-voting")


def run_demo(*, out: Path, trials: int = 100, workers: int | None = None, progress: bool = True) -> list[Path]:
    """Record and analyse :data:`DEMO_STUDIES` with ``trials`` trials per arm; return the report dirs."""
    started = time.perf_counter()
    reports = []
    for name in DEMO_STUDIES:
        study = load_study(resolve_study(name))
        rec = record_study(study, out=out, trials=trials, run=RunOptions(workers=workers, progress=progress))
        result = analyze_study(study, out=out, trials=trials, report=True)
        print(
            f"{study.name} ({study.reproduces}): {rec.recorded} trials recorded, "
            f"{rec.skipped} already present; tables, figures and report in {result.reports}"
        )
        reports.append(result.reports)
    print(f"demo finished in {time.perf_counter() - started:.1f} s. Start with:")
    for r in reports:
        print(f"  {r / 'report.html'}  (or {r / 'percent_change.md'})")
    return reports
