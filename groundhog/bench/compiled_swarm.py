"""``groundhog bench swarm``: the compiled swarm trial loop against the code before it, in one run.

Each measurement runs in a fresh process the way a record run uses its processes (see
``_MEASURE``); the reference is the last commit before the compiled loops, extracted from the
checkout's git history (or a source tree given with ``--reference``) and measured in the same run,
so the ratio holds on a machine whose speed varies.
"""

from __future__ import annotations

import os
import shutil
import statistics
import tempfile
from pathlib import Path
from typing import Any

__all__ = ["REFERENCE_COMMIT", "REFERENCE_RATE_AT_TARGETS", "bench_swarm", "reference_rate", "reference_tree"]

#: The last commit before the compiled trial loops: ``bench swarm`` measures it as the reference.
REFERENCE_COMMIT = "59d13a7"
#: The reference's rate (agent-steps/s, AT&E, 8 agents) on the machine where issue 27 set its targets
#: (quoted): a run elsewhere is judged by its own reference rate against this one.
REFERENCE_RATE_AT_TARGETS = 33_900
TARGET_COMPILED_SWARM = 250_000  # agent-steps/s per core, 8 AT&E agents, recording included
TARGET_WORKER_RSS_MB = 150  # peak RSS of one worker recording them
_SWARM_CASES = (
    ("swarm-both-ambiguities", "ate-b", "AT&E, 8 agents"),
    ("swarm-both-ambiguities", "baseline-b", "baseline, 8 agents"),
    ("swarm-agent-count", "ate-n4", "AT&E, 4 agents"),
    ("swarm-agent-count", "ate-n12", "AT&E, 12 agents"),
    ("swarm-perception-range", "ate-pr3", "AT&E, 8 agents, perception 3"),
)
# One measurement in a fresh process, the way a record run uses its processes: the process (the
# runner) records one warm-up trial, which loads the compiled loops, then forks a worker that
# records TRIALS trials REPEAT times and reports its times and its peak RSS ("rss"); afterwards the
# runner records TRIALS trials once more itself, as `--workers 1` does, for a process that loads
# everything alone ("rss_alone"). Only the public API is used, so the same script measures the
# reference code.
_MEASURE = """
import json, os, pathlib, resource, shutil, sys, tempfile, time
from record import load_study, resolve_study
try:  # one entry point and one option record today; replay's entry point and keywords in the reference
    from record.run import RunOptions, record_study
    ONE = {"run": RunOptions(workers=1, progress=False)}
except ImportError:
    from replay import record_study
    ONE = {"workers": 1, "progress": False}
study, arm, trials, repeat = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
s = load_study(resolve_study(study))
t0 = time.perf_counter()
work = pathlib.Path(tempfile.mkdtemp(prefix="groundhog-bench-"))
record_study(s, out=work, trials=1, arms=[arm], **ONE)
first = time.perf_counter() - t0
read, write = os.pipe()
pid = os.fork()
if pid == 0:
    os.close(read)
    runs = []
    for k in range(repeat):
        t0 = time.perf_counter()
        record_study(s, out=work / str(k), trials=trials, arms=[arm], **ONE)
        runs.append(time.perf_counter() - t0)
    status = dict(line.split(":", 1) for line in open("/proc/self/status"))
    with os.fdopen(write, "w") as pipe:
        json.dump({"runs": runs, "rss": int(status["VmHWM"].split()[0]) / 1024}, pipe)
    os._exit(0)
os.close(write)
with os.fdopen(read) as pipe:
    worker = json.loads(pipe.read())
os.waitpid(pid, 0)
record_study(s, out=work / "alone", trials=trials, arms=[arm], **ONE)
shutil.rmtree(work, ignore_errors=True)
alone = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps({"first": first, **worker, "rss_alone": alone}))
"""


def reference_tree(reference: Path | None, commit: str = REFERENCE_COMMIT) -> Path | None:
    """A source tree of the reference code: ``reference`` as given, or ``commit`` extracted from
    this checkout's git history into a temporary folder (None outside a git checkout)."""
    import subprocess

    if reference is not None:
        return reference
    here = Path(__file__).resolve().parent
    target = Path(tempfile.mkdtemp(prefix="groundhog-reference-"))
    try:
        # the whole commit, from the checkout's top (run in a subfolder, git archive takes only that)
        top = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "--show-toplevel"], capture_output=True, text=True, check=True
        ).stdout.strip()
        archive = subprocess.run(["git", "-C", top, "archive", commit], capture_output=True, check=True)
        subprocess.run(["tar", "-x", "-C", str(target)], input=archive.stdout, check=True)
    except (OSError, subprocess.CalledProcessError):
        shutil.rmtree(target, ignore_errors=True)
        return None
    if not (target / "record" / "__init__.py").is_file():  # not the layout the measurement imports
        shutil.rmtree(target, ignore_errors=True)
        return None
    return target


def _measure(
    study: str, arm: str, trials: int, repeat: int, *, source: Path | None = None, env: dict[str, str] | None = None
) -> dict[str, Any]:
    import json
    import subprocess
    import sys

    environ = {**os.environ, **(env or {})}
    if source is not None:
        environ["PYTHONPATH"] = str(source)
    # (from a neutral folder: a checkout's own packages must not shadow the reference's)
    out = subprocess.run(
        [sys.executable, "-c", _MEASURE, study, arm, str(trials), str(repeat)],
        capture_output=True,
        text=True,
        check=True,
        env=environ,
        cwd=tempfile.gettempdir(),
    )
    result: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def bench_swarm(trials: int, repeat: int, workers: int | None, reference: Path | None = None) -> None:
    """Swarm trials in one worker, recording included: agent-steps/s, the ratio to the reference code
    measured in the same run, peak RSS of the worker, and the compiled loop's cold and warm start."""
    from record.config import load_study, resolve_study

    print(f"\n## Swarm trials, one worker, recording included ({trials} trials of 300 steps per measurement)")
    tree = reference_tree(reference)
    if tree is None:
        print("  reference: not measured (no git checkout with the reference commit; pass --reference DIR)")
    else:
        print(f"  reference: the code at {REFERENCE_COMMIT} (before the compiled loops), measured in this run")
    cold_dir = Path(tempfile.mkdtemp(prefix="groundhog-numba-cache-"))
    cold = _measure("swarm-both-ambiguities", "ate-b", 1, 1, env={"NUMBA_CACHE_DIR": str(cold_dir)})
    warm = _measure("swarm-both-ambiguities", "ate-b", 1, 1, env={"NUMBA_CACHE_DIR": str(cold_dir)})
    shutil.rmtree(cold_dir, ignore_errors=True)
    print(
        f"  start: first trial of a fresh process {cold['first']:.1f} s with an empty compile cache (compiling), "
        f"{warm['first']:.2f} s with it warm"
    )
    for study_name, arm, label in _SWARM_CASES:
        grid = load_study(resolve_study(study_name)).arm(arm).grid
        assert grid is not None
        steps = trials * 300 * len(grid.robots)
        now = _measure(study_name, arm, trials, repeat)
        rate = steps / statistics.median(now["runs"])
        line = (
            f"  {label:30s} {rate:9,.0f} agent-steps/s   peak RSS {now['rss']:4.0f} MB per worker "
            f"({now['rss_alone']:4.0f} MB recording alone)"
        )
        if tree is not None:
            ref_trials = max(2, trials // 8)
            ref = _measure(study_name, arm, ref_trials, repeat, source=tree)
            ref_rate = ref_trials * 300 * len(grid.robots) / statistics.median(ref["runs"])
            line += (
                f"   reference {ref_rate:7,.0f}/s (RSS {ref['rss']:4.0f} MB per worker, "
                f"{ref['rss_alone']:4.0f} alone): ×{rate / ref_rate:.1f}"
            )
        if arm == "ate-b":
            met = rate >= TARGET_COMPILED_SWARM and now["rss"] < TARGET_WORKER_RSS_MB
            line += (
                f"   targets {TARGET_COMPILED_SWARM:,}/s and < {TARGET_WORKER_RSS_MB} MB per worker: "
                f"{'met' if met else 'NOT met'}"
            )
        print(line)
    if tree is not None and reference is None:
        shutil.rmtree(tree, ignore_errors=True)


def reference_rate(trials: int = 20, repeat: int = 1) -> float | None:
    """The reference code's swarm rate on this machine now — agent-steps/s of AT&E with 8 agents,
    recording included, as :func:`bench_swarm` measures it — or None outside a git checkout. (4
    trials read 11,130/s where 100 trials, the median of 3, read 19,542/s in the same hour: the
    first trials of the reference are not its steady rate, so take 20.)"""
    from record.config import load_study, resolve_study

    tree = reference_tree(None)
    if tree is None:
        return None
    try:
        grid = load_study(resolve_study("swarm-both-ambiguities")).arm("ate-b").grid
        assert grid is not None
        ref = _measure("swarm-both-ambiguities", "ate-b", trials, repeat, source=tree)
        return trials * 300 * len(grid.robots) / statistics.median(ref["runs"])
    finally:
        shutil.rmtree(tree, ignore_errors=True)
