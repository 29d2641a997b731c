"""``groundhog bench export``'s conversion figures: agent-rows per CPU-second, this code against the
code of the day issue 27 set its target, measured in the same run on the same episodes.

Each measurement runs in a fresh process (``_MEASURE``) that converts one arm's episodes into its
tables with one process, as ``analyze`` does on one core: a warm-up conversion (it loads or compiles
the parsers), then ``repeat`` timed ones, each from no tables; the CPU time of the process is the
figure (``time.process_time``), so a busy machine slows the wall clock, not the figure, much. The
reference is a source tree of :data:`REFERENCE_COMMIT` extracted from the checkout's git history (or
a tree given with ``--reference``); it reads the same files, and its rows are counted to show that
both converted all of them.
"""

from __future__ import annotations

import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from record.episode import StudyLayout

__all__ = ["REFERENCE_COMMIT", "TARGET_ROWS_PER_CPU_SECOND", "bench_conversion"]

#: The code issue 27 measured its ~370,000 rows per CPU-second on (2026-12-21).
REFERENCE_COMMIT = "487d645"
TARGET_ROWS_PER_CPU_SECOND = 1_000_000  # issue 27: MCAP → Parquet, one core

#: (study, arm, label): a 300-step swarm of 8 robots (2,400 rows an episode: the case the target
#: was set on) and the single robot (100 rows an episode, where per-file costs weigh most).
CASES = (
    ("swarm-both-ambiguities", "ate-b", "AT&E swarm, 8 robots, 300 steps"),
    ("single-fsm-vs-mdp", "mdp-T1", "single robot, 100 steps"),
)

# One measurement: argv = study folder, arm, repeat, mode ("trusted": as `analyze` converts this
# user's own episodes where the code knows them; "checked": every episode checked in full).
_MEASURE = """
import inspect, json, pathlib, shutil, sys, time
from analyze.tables.export import export_arms
from record.episode import StudyLayout
root, arm, repeat, mode = pathlib.Path(sys.argv[1]), sys.argv[2], int(sys.argv[3]), sys.argv[4]
layout = StudyLayout(root)
options = {}
if mode == "trusted" and "trusted" in inspect.signature(export_arms).parameters:
    from record import load_study, resolve_study
    from record.run.plan import trusted_files
    from record.run.trial import TrialContext
    study = load_study(resolve_study(root.name))
    a = study.arm(arm)
    context = TrialContext(study.name, a, study.seed if a.seed is None else a.seed)
    options["trusted"] = {arm: trusted_files(layout, context)}
else:
    mode = "checked"
times, rows = [], 0
for k in range(repeat + 1):
    shutil.rmtree(layout.tables, ignore_errors=True)
    t0 = time.process_time()
    result = export_arms(layout, [arm], workers=1, **options)[0]
    if k:
        times.append(time.process_time() - t0)
    rows = result.rows
shutil.rmtree(layout.tables, ignore_errors=True)
print(json.dumps({"times": times, "rows": rows, "mode": mode}))
"""


def _measure(root: Path, arm: str, repeat: int, mode: str, source: Path | None) -> dict:
    environ = dict(os.environ)
    if source is not None:
        environ["PYTHONPATH"] = str(source)
    out = subprocess.run(
        [sys.executable, "-c", _MEASURE, str(root), arm, str(repeat), mode],
        capture_output=True,
        text=True,
        check=True,
        env=environ,
        cwd=tempfile.gettempdir(),  # a checkout's own packages must not shadow the reference's
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def _record(study_name: str, arm: str, trials: int) -> StudyLayout:
    from record.config import load_study, resolve_study
    from record.run import RunOptions, record_study

    study = load_study(resolve_study(study_name))
    out = Path(tempfile.mkdtemp(prefix="groundhog-bench-export-"))
    record_study(study, out=out, trials=trials, arms=[arm], run=RunOptions(progress=False))
    return StudyLayout.of(out, study.name)


def bench_conversion(trials: int, repeat: int, reference: Path | None = None) -> None:
    """Print agent-rows per CPU-second of each case's conversion by this code (as ``analyze`` runs,
    and checking every episode) and by the reference, with the ratio and the verdict."""
    from .compiled_swarm import reference_tree

    tree = reference_tree(reference, REFERENCE_COMMIT)
    print(
        f"\n## MCAP → Parquet, agent-rows per CPU-second (one process; {trials} episodes per case; medians of "
        f"{repeat} rounds, each measuring every run once; the ratio is the median of the rounds' ratios)"
    )
    if tree is None:
        print(f"  (no reference: not a git checkout with {REFERENCE_COMMIT}; give one with --reference)")
    try:
        for study_name, arm, label in CASES:
            layout = _record(study_name, arm, trials)
            try:
                runs = (("this code", "trusted", None), ("every check", "checked", None)) + (
                    (("reference", "trusted", tree),) if tree is not None else ()
                )
                # Round by round (each round measures every run once): a change of the machine's
                # speed falls on all of them alike, and the ratio is taken within each round.
                rates: dict[str, list[float]] = {name: [] for name, _m, _s in runs}
                counted: dict[str, int] = {}
                for _round in range(repeat):
                    for name, mode, source in runs:
                        got = _measure(layout.root, arm, 1, mode, source)
                        rates[name].append(got["rows"] / got["times"][0])
                        counted[name] = got["rows"]
                rate, rows = statistics.median(rates["this code"]), counted["this code"]
                line = f"  {label:34s} {rate:10,.0f} rows/CPU-s ({rows:,} rows)"
                if "reference" in rates:
                    pairs = zip(rates["this code"], rates["reference"], strict=True)
                    ratio = statistics.median(a / b for a, b in pairs)
                    ref_rows = counted["reference"]
                    same = "" if ref_rows == rows else f"; the reference converted {ref_rows:,} rows"
                    line += f"   reference {statistics.median(rates['reference']):10,.0f} (×{ratio:.2f}{same})"
                verdict = "met" if rate >= TARGET_ROWS_PER_CPU_SECOND else "NOT met"
                print(f"{line}   target {TARGET_ROWS_PER_CPU_SECOND:,}: {verdict}")
                every = statistics.median(rates["every check"])
                print(f"  {'':34s} {every:10,.0f} rows/CPU-s checking every episode in full")
            finally:
                shutil.rmtree(layout.root.parent, ignore_errors=True)
    finally:
        if tree is not None and reference is None:
            shutil.rmtree(tree, ignore_errors=True)
