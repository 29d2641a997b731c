"""The benchmarks of Groundhog's own workloads: the speed and memory figures of BENCHMARKS.md.

Each figure is the median over ``repeat`` runs and is printed with its ratio to the reference
the issue names. References that cannot be re-run here (the dissertation's original Python code)
are quoted from the specification and marked "quoted"; a reference measured in the same run is
marked "measured".
"""

from __future__ import annotations

import os
import platform
import resource
import shutil
import statistics
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from record.episode import StudyLayout

from .compiled_swarm import bench_swarm
from .envs import bench_envs

__all__ = ["run_benchmarks"]

ORIGINAL_VI_SECONDS = 9 * 60  # "the original took about 9 minutes" per model
ORIGINAL_AGENT_STEPS = 3_900  # original single-robot simulator, no recording
ORIGINAL_SWARM_AGENT_STEPS = 390  # original swarm simulator: 6.2 s per 8-agent, 300-step trial
TARGET_AGENT_STEPS = 50_000  # per core, recording included
TARGET_ROWS = 300_000  # MCAP → Parquet agent-rows/s


def _median(fn: Callable[[], float], repeat: int) -> float:
    return statistics.median(fn() for _ in range(repeat))


def _peak_rss_mb() -> tuple[float, float]:
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    return own, children


def _machine() -> str:
    cpu = platform.processor() or platform.machine()
    return f"{platform.node()} · {cpu} · {os.cpu_count()} cores · Python {platform.python_version()}"


def bench_vi(repeat: int) -> None:
    from policies.fullmap import FullMapMDP, grab_model, value_iteration
    from record.config import data_dir, load_map
    from record.worlds import fullmap_knowledge

    knowledge = fullmap_knowledge(load_map(data_dir() / "maps" / "5x5-t0.txt"), battery_size=10, robot=0)
    print("\n## Value iteration (5x5 full-map MDP, 32000 states × 11 actions, original variant)")
    times = {}
    for model in ("T0", "T1", "T2", "T3", "T4"):

        def once(model=model) -> float:
            t0 = time.perf_counter()
            value_iteration(FullMapMDP(knowledge, grab_model(model)))  # includes building the model
            return time.perf_counter() - t0

        times[model] = _median(once, repeat)
    naive = _naive_vi_seconds(knowledge)
    for model, t in times.items():
        print(
            f"  {model}: {t:6.3f} s   ×{ORIGINAL_VI_SECONDS / t:,.0f} faster than the original (~540 s, quoted)"
            f"   ×{naive / t:,.0f} faster than a pure-Python loop VI (~{naive:,.0f} s, measured)"
        )


def _naive_vi_seconds(knowledge, sample: int = 2000, sweeps: int = 41) -> float:
    """Time a per-state, per-action Python backup (the original's structure) on ``sample`` states."""
    from policies.fullmap import FullMapMDP, grab_model

    mdp = FullMapMDP(knowledge, grab_model("T0"))
    out = mdp.outcomes()
    n1, p1, r1 = out.next1.tolist(), out.p1.tolist(), out.r1.tolist()
    n2, p2, r2 = out.next2.tolist(), out.p2.tolist(), out.r2.tolist()
    V = [0.0] * mdp.num_states
    states = range(0, mdp.num_states, mdp.num_states // sample)
    t0 = time.perf_counter()
    for s in states:
        best = -float("inf")
        for a in range(11):
            q = p1[s][a] * (r1[s][a] + 0.9 * V[n1[s][a]]) + p2[s][a] * (r2[s][a] + 0.9 * V[n2[s][a]])
            if q >= best:
                best = q
    per_state = (time.perf_counter() - t0) / len(states)
    return per_state * mdp.num_states * sweeps


def bench_record(trials: int, repeat: int, workers: int | None) -> dict[str, StudyLayout]:
    from record.config import load_study, resolve_study
    from record.run import RunOptions, record_study

    print(f"\n## Trial throughput, recording included ({trials} trials of 100 steps per measurement)")
    dirs: dict[str, StudyLayout] = {}
    cases = [
        ("single-fsm-vs-mdp", "mdp-T1", "MDP robot"),
        ("single-fsm-vs-mdp", "fsm-T1", "FSM baseline"),
        ("single-mmmdp-voting", "wmv-T1", "MM-MDP (WMV)"),
    ]
    for study_name, arm, label in cases:
        study = load_study(resolve_study(study_name))
        runs = []
        for _ in range(repeat):
            tmp = Path(tempfile.mkdtemp(prefix="groundhog-bench-"))
            t0 = time.perf_counter()
            record_study(study, out=tmp, trials=trials, arms=[arm], run=RunOptions(workers=1, progress=False))
            runs.append(time.perf_counter() - t0)
            if arm in dirs:
                shutil.rmtree(tmp)
            else:
                dirs[arm] = StudyLayout.of(tmp, study.name)
        t = statistics.median(runs)
        rate = trials * 100 / t
        print(
            f"  {label:14s} 1 process: {rate:9,.0f} agent-steps/s  ({t / trials * 1e3:.2f} ms/trial)"
            f"   ×{rate / ORIGINAL_AGENT_STEPS:,.1f} the original's {ORIGINAL_AGENT_STEPS:,} (quoted, no recording)"
            f"   target {TARGET_AGENT_STEPS:,}/core: {'met' if rate >= TARGET_AGENT_STEPS else 'NOT met'}"
        )
    n_workers = workers or os.cpu_count() or 1
    if n_workers > 1:
        study = load_study(resolve_study("single-fsm-vs-mdp"))
        runs = []
        for _ in range(repeat):
            tmp = Path(tempfile.mkdtemp(prefix="groundhog-bench-"))
            t0 = time.perf_counter()
            record_study(
                study, out=tmp, trials=trials, arms=["mdp-T1"], run=RunOptions(workers=n_workers, progress=False)
            )
            runs.append(time.perf_counter() - t0)
            shutil.rmtree(tmp)
        t = statistics.median(runs)
        print(f"  MDP robot      {n_workers} processes: {trials * 100 / t:9,.0f} agent-steps/s")
    own, children = _peak_rss_mb()
    print(f"  peak RSS: runner {own:,.0f} MB, largest worker {children:,.0f} MB")
    return dirs


def _unseen_swarm(*args: Any, **kwargs: Any) -> Any:
    """A virtual swarm served and recorded as usual, but far off the map, so nobody perceives it."""
    from record.run import load_virtual_swarm

    swarm = load_virtual_swarm(*args, **kwargs)
    swarm._frames = [([((-1000, -1000), seen) for _cell, seen in frame], steps) for frame, steps in swarm._frames]
    return swarm


def bench_replay(trials: int, repeat: int) -> None:
    from unittest import mock

    from record.config import load_study, resolve_study
    from record.run import RunOptions, record_study

    print(f"\n## Groundhog Day: live single-robot trial with 0, 4, 8, 12 virtual agents ({trials} trials, 1 process)")
    print("  total = the live trials as run (the robot listens to its virtual neighbours and acts differently);")
    print("  serving = the same virtual agents served and recorded but out of everyone's sight (the engine's cost)")
    study = load_study(resolve_study("gd-individual-k"))
    work = Path(tempfile.mkdtemp(prefix="groundhog-bench-gd-"))
    # training episodes first (not timed)
    record_study(study, out=work, trials=1, arms=["individual"], run=RunOptions(workers=1, progress=False))
    times: dict[tuple[int, str], float] = {}
    arms = (("baseline-k4", 0), ("individual-k4", 4), ("individual-k8", 8), ("individual-k12", 12))
    for arm, k in arms:
        for mode in ("total", "serving") if k else ("total",):
            runs = []
            for _ in range(repeat):
                shutil.rmtree(StudyLayout.of(work, study.name).episodes, ignore_errors=True)
                t0 = time.perf_counter()
                one = RunOptions(workers=1, progress=False)
                if mode == "total":
                    record_study(study, out=work, trials=trials, arms=[arm], run=one)
                else:  # the same run in this process, with the virtual swarm moved out of sight
                    with mock.patch("record.run.runner.load_virtual_swarm", _unseen_swarm):
                        record_study(study, out=work, trials=trials, arms=[arm], run=one)
                runs.append(time.perf_counter() - t0)
            times[k, mode] = statistics.median(runs)
    base = times[0, "total"]
    print(f"  no virtual agents : {base / trials * 1e3:6.2f} ms/trial")
    for _arm, k in arms[1:]:
        total, serving = times[k, "total"] / base, times[k, "serving"] / base
        print(
            f"  {k:2d} virtual agents : total {times[k, 'total'] / trials * 1e3:6.2f} ms/trial ×{total:.2f} "
            f"({(total - 1) * 100:+.0f} %)   serving ×{serving:.2f} ({(serving - 1) * 100:+.0f} %; target ≤ +20 %: "
            f"{'met' if serving <= 1.2 else 'NOT met'})"
        )
    shutil.rmtree(work, ignore_errors=True)


def _trusted(layout: StudyLayout, arm: str) -> dict[str, dict[str, list[int]]]:
    """What ``analyze`` trusts of an arm this bench recorded (:func:`record.run.plan.trusted_files`)."""
    from record.config import load_study, resolve_study
    from record.run.plan import trusted_files
    from record.run.trial import TrialContext

    study = load_study(resolve_study(layout.root.name))
    a = study.arm(arm)
    return {arm: trusted_files(layout, TrialContext(study.name, a, a.seed if a.seed is not None else study.seed))}


def bench_export(dirs: dict[str, StudyLayout], repeat: int, workers: int | None) -> None:
    from analyze.tables.export import export_arms

    print("\n## MCAP → Parquet conversion (episodes and steps tables)")
    for arm, layout in dirs.items():
        rows = 0
        for label, trusted in (("every check", {}), ("as analyze runs", _trusted(layout, arm))):

            def once(arm: str = arm, layout: StudyLayout = layout, trusted: dict = trusted) -> float:
                nonlocal rows
                shutil.rmtree(layout.tables, ignore_errors=True)
                t0 = time.perf_counter()
                result = export_arms(layout, [arm], workers=1, trusted=trusted)[0]
                elapsed = time.perf_counter() - t0
                rows = result.rows
                return elapsed

            t = _median(once, repeat)
            rate = rows / t
            verdict = "met" if rate >= TARGET_ROWS else "NOT met"
            print(
                f"  {arm:8s} {rows:8,d} rows: {rate:9,.0f} agent-rows/s (1 process, {label:15s})   "
                f"×{rate / TARGET_ROWS:.2f} of the {TARGET_ROWS:,} target: {verdict}"
            )
    n_workers = workers or os.cpu_count() or 1
    if n_workers > 1 and len(dirs) > 1:
        total = 0

        def pooled() -> float:
            nonlocal total
            t0 = time.perf_counter()
            results = []
            for layout in dirs.values():
                shutil.rmtree(layout.tables, ignore_errors=True)
            for arm, layout in dirs.items():  # each arm lies in its own study folder
                results += export_arms(layout, [arm], workers=n_workers, trusted=_trusted(layout, arm))
            elapsed = time.perf_counter() - t0
            total = sum(r.rows for r in results)
            return elapsed

        t = _median(pooled, repeat)
        rate = total / t
        print(
            f"  all arms {total:8,d} rows: {rate:9,.0f} agent-rows/s ({n_workers} processes, as `analyze` runs)"
            f"   ×{rate / TARGET_ROWS:.2f} of the target: {'met' if rate >= TARGET_ROWS else 'NOT met'}"
        )
    own, children = _peak_rss_mb()
    print(f"  peak RSS: {own:,.0f} MB (largest worker {children:,.0f} MB)")
    if "mdp-T1" in dirs:
        bench_minari(dirs["mdp-T1"], repeat)


TARGET_MINARI_SECONDS = 10.0  # issue 24: export and import of 1,000 single-robot episodes, each


def bench_minari(layout: StudyLayout, repeat: int) -> None:
    """Minari export and import of the recorded single-robot arm (a private Minari store)."""
    from analyze import open_dataset
    from record.importers import MinariImportOptions, import_minari

    root = layout.root.parent
    n = sum(1 for _ in layout.arm_dir("mdp-T1").glob("*.mcap"))
    store = Path(tempfile.mkdtemp(prefix="groundhog-bench-minari-"))
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(store)
    try:
        open_dataset(root).catalog()  # the catalog is brought up to date outside the timing
        runs = [0]

        def export() -> float:
            runs[0] += 1
            t0 = time.perf_counter()
            open_dataset(root).to_minari(f"bench/export-v{runs[0]}", "arm = 'mdp-T1'", author_email="bench@localhost")
            return time.perf_counter() - t0

        def back() -> float:
            out = Path(tempfile.mkdtemp(prefix="groundhog-bench-minari-in-"))
            t0 = time.perf_counter()
            import_minari("bench/export-v1", out, MinariImportOptions(study="back"))
            elapsed = time.perf_counter() - t0
            shutil.rmtree(out, ignore_errors=True)
            return elapsed

        t_out, t_in = _median(export, repeat), _median(back, repeat)
    finally:
        if old is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = old
        shutil.rmtree(store, ignore_errors=True)
    per_1000 = 1000 / max(n, 1)
    for label, t in (("export", t_out), ("import", t_in)):
        est = t * per_1000
        print(
            f"  Minari {label} of {n} episodes: {t:.2f} s ({n * 100 / t:,.0f} steps/s); 1,000 episodes ≈ {est:.1f} s "
            f"(target < {TARGET_MINARI_SECONDS:.0f} s: {'met' if est < TARGET_MINARI_SECONDS else 'NOT met'})"
        )


REFERENCE_PERSEUS_SECONDS = 150  # "a reference numpy Perseus took about 2.5 minutes for one policy" (quoted)
TARGET_TRAFFIC_SOLVE_SECONDS = 600  # the 8 traffic policies at c_max = 5, in all
TARGET_TRAFFIC_STUDY_SECONDS = 300  # the 40,000-trial study on 2 cores
TARGET_TRAFFIC_TRIAL_MS = 1.0  # issue 27: a multi-model traffic trial, compiled
TRAFFIC_KINDS = (("fixed-time", "fsm-T0O0"), ("single POMDP", "pomdp-T1O1"), ("MM-POMDP, WMV", "wmv-T4O1"))


TARGET_POMDP_STARTUP_SECONDS = 1.0  # `pomdp solve`'s own start, the interpreter's included (issue 27)


def _pomdp_startup(model: Path, repeat: int) -> None:
    """``groundhog pomdp solve`` on a small model in a fresh process: its wall time less the solve
    time it reports — the command's start (interpreter, imports, reading, writing) — beside a bare
    interpreter's start, medians of ``repeat`` (at least 3)."""
    import json
    import subprocess
    import sys

    folder = Path(tempfile.mkdtemp(prefix="groundhog-bench-startup-"))
    starts, bare = [], []
    try:
        for k in range(max(3, repeat)):
            out = folder / f"m{k}.alpha"
            command = [sys.executable, "-m", "groundhog", "pomdp", "solve", str(model), "--out", str(out)]
            t0 = time.perf_counter()
            subprocess.run([*command, "--no-progress"], check=True, capture_output=True)
            wall = time.perf_counter() - t0
            log = json.loads(out.with_name(out.name + ".json").read_text())
            starts.append(wall - float(log["seconds"]))
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-c", "pass"], check=True)
            bare.append(time.perf_counter() - t0)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    start = statistics.median(starts)
    verdict = "met" if start < TARGET_POMDP_STARTUP_SECONDS else "NOT met"
    print(
        f"  `pomdp solve {model.name}` start-up (wall less its solve): {start:.2f} s "
        f"(a bare `python -c pass` {statistics.median(bare):.2f} s); target < {TARGET_POMDP_STARTUP_SECONDS:.0f} s: "
        f"{verdict}"
    )


def bench_pomdp(repeat: int) -> Path:
    """Tiger exactly, then the eight traffic decision-makers at c_max = 5 (fresh cache each run)."""
    from policies.pomdp import solve_exact
    from record.config import data_dir
    from record.importers import read_pomdp
    from record.run import PolicyCache

    print("\n## POMDP solvers")
    tiger_file = data_dir() / "pomdp" / "tiger.95.pomdp"
    _pomdp_startup(tiger_file, repeat)
    tiger = read_pomdp(tiger_file)
    t0 = time.perf_counter()
    sol = solve_exact(tiger, tol=1e-9)
    print(
        f"  Tiger, exact incremental pruning to 1e-9: {time.perf_counter() - t0:.2f} s, {sol.epochs} epochs, "
        f"{len(sol.policy)} vectors, V(b0) = {sol.policy.value(tiger.start_belief()):.7f} (19.3713684)"
    )
    pairs = [(t, o) for t in ("T0", "T1", "T2", "T3") for o in ("O0", "O1")]
    print("  traffic c_max = 5, Perseus (1000 beliefs, tolerance 1e-6), one policy per decision-maker:")
    totals = []
    keep = Path(tempfile.mkdtemp(prefix="groundhog-bench-pomdp-"))
    for r in range(repeat):
        root = keep if r == repeat - 1 else Path(tempfile.mkdtemp(prefix="groundhog-bench-pomdp-"))
        cache = PolicyCache(root)
        total = 0.0
        for t, o in pairs:
            t0 = time.perf_counter()
            model, policy = cache.traffic_policy(t, o, c_max=5, discount=0.95)
            dt = time.perf_counter() - t0
            total += dt
            if r == repeat - 1:
                print(
                    f"    {t}/{o}: {dt:6.1f} s  {len(policy):4d} vectors  V(uniform) = "
                    f"{policy.value(model.uniform_belief()):.4f}"
                )
        totals.append(total)
        if root != keep:
            shutil.rmtree(root, ignore_errors=True)
    total = statistics.median(totals)
    per = total / len(pairs)
    print(
        f"  all 8: {total:.1f} s (target < {TARGET_TRAFFIC_SOLVE_SECONDS} s: "
        f"{'met' if total < TARGET_TRAFFIC_SOLVE_SECONDS else 'NOT met'}); {per:.1f} s per policy, "
        f"×{REFERENCE_PERSEUS_SECONDS / per:.1f} faster than the quoted reference Perseus "
        f"({REFERENCE_PERSEUS_SECONDS} s per policy)"
    )
    print("  V*(uniform) of T0/O0 at c_max = 5 lies in [-25.962, -25.379] (reference solvers)")
    return keep


def bench_traffic(trials: int, workers: int | None, cache_dir: Path | None) -> None:
    """Record the whole traffic study (policies solved beforehand, not timed)."""
    from record.config import load_study, resolve_study
    from record.run import RunOptions, record_study

    study = load_study(resolve_study("traffic-mm-pomdp"))
    n_workers = workers or os.cpu_count() or 1
    print(f"\n## Traffic study: {len(study.arms)} arms × {trials} trials × 200 steps, {n_workers} processes")
    work = Path(tempfile.mkdtemp(prefix="groundhog-bench-traffic-"))
    old = os.environ.get("GROUNDHOG_CACHE")
    if cache_dir is not None:
        os.environ["GROUNDHOG_CACHE"] = str(cache_dir)
    try:
        record_study(
            study, out=work, trials=1, run=RunOptions(workers=1, progress=False)
        )  # solve (or load) the policies
        shutil.rmtree(StudyLayout.of(work, study.name).episodes)
        t0 = time.perf_counter()
        record_study(study, out=work, trials=trials, run=RunOptions(workers=n_workers, progress=False))
        dt = time.perf_counter() - t0
    finally:
        if cache_dir is not None:
            if old is None:
                os.environ.pop("GROUNDHOG_CACHE", None)
            else:
                os.environ["GROUNDHOG_CACHE"] = old
    n = trials * len(study.arms)
    scaled = dt * 1000 / trials
    verdict = "met" if scaled < TARGET_TRAFFIC_STUDY_SECONDS else "NOT met"
    print(
        f"  {n:,} trials in {dt:.1f} s ({n / dt:,.0f} trials/s); at 1000 trials per arm ≈ {scaled:.0f} s "
        f"(target < {TARGET_TRAFFIC_STUDY_SECONDS} s on 2 cores: {verdict})"
    )
    own, children = _peak_rss_mb()
    print(f"  peak RSS: {own:,.0f} MB (largest worker {children:,.0f} MB)")
    _traffic_trials(study, work, max(10, trials // 4))
    shutil.rmtree(work, ignore_errors=True)


def _traffic_trials(study: Any, work: Path, trials: int) -> None:
    """Per trial in one process, compiled against the reference (0.1's NumPy arithmetic, step by
    step), the medians of ``trials`` trials of each kind of controller, measured side by side."""
    from record.run import Resources, TrialContext, run_trial

    print(f"  per trial, one process (medians of {trials}; reference: Groundhog 0.1's step-by-step NumPy trial):")
    resources = Resources()
    for label, arm in TRAFFIC_KINDS:
        times: dict[bool, list[float]] = {False: [], True: []}
        for reference in (False, True):
            ctx = TrialContext(study.name, study.arm(arm), study.seed, reference=reference)
            run_trial(ctx, 0, work / f"warm-{reference}.mcap", resources)  # compile or load, build the controller
            for t in range(trials):
                t0 = time.perf_counter()
                run_trial(ctx, t, work / f"{arm}-{reference}-{t}.mcap", resources)
                times[reference].append(time.perf_counter() - t0)
        new, old = statistics.median(times[False]) * 1000, statistics.median(times[True]) * 1000
        verdict = (
            f" (target ≤ {TARGET_TRAFFIC_TRIAL_MS:g} ms: {'met' if new <= TARGET_TRAFFIC_TRIAL_MS else 'NOT met'})"
        )
        print(
            f"    {label:14s} {new:6.2f} ms, reference {old:6.2f} ms: ×{old / new:.1f}"
            + (verdict if "MM" in label else "")
        )


ORIGINAL_REPRODUCE_MINUTES = 85  # every bundled study at 1000 trials before the compiled loops (issue 11, quoted)
TARGET_REPRODUCE_MINUTES = 10  # issue 27: every bundled study at 1000 trials, cold, 2 cores (was 15, issue 11)
TARGET_REPRODUCE_RSS_MB = 1500


def bench_reproduce(trials: int, workers: int | None) -> None:
    """``groundhog reproduce --trials N`` in a fresh output folder, timed, with the peak resident
    memory of the whole process tree (sampled 4× a second) and of its largest process, and the
    reference swarm code's rate on this machine measured before and after the run, so a slow or
    busy machine's time can be judged by the ratio (the range the two readings give)."""
    import subprocess
    import sys

    from ..process_tree import TreeMemory

    out = Path(tempfile.mkdtemp(prefix="groundhog-bench-reproduce-"))
    command = [
        sys.executable,
        "-m",
        "groundhog",
        "reproduce",
        "--trials",
        str(trials),
        "--out",
        str(out),
        "--no-progress",
    ] + (["--workers", str(workers)] if workers else [])
    print(f"\n## Every bundled study, `groundhog reproduce --trials {trials}` ({workers or os.cpu_count()} workers)")
    from .compiled_swarm import REFERENCE_RATE_AT_TARGETS, reference_rate

    # The machine's speed before and after the run: one reading alone, taken at one moment of a
    # 20-minute run on a shared machine, judged two runs of the same code 40 % apart.
    before = reference_rate(repeat=3)
    t0 = time.perf_counter()
    cpu0 = os.times()
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, text=True)
    with TreeMemory(proc.pid) as memory:
        lines = proc.communicate()[0].splitlines()
    dt = time.perf_counter() - t0
    cpu1 = os.times()
    cpu = (cpu1.children_user - cpu0.children_user) + (cpu1.children_system - cpu0.children_system)
    if proc.returncode:
        print(f"  reproduce failed (exit {proc.returncode})")
    for line in lines:
        if line.startswith(("Table", "Figure")):
            print("  " + line)
    minutes = dt / 60
    scaled = minutes * 1000 / trials
    verdict = "met" if scaled < TARGET_REPRODUCE_MINUTES else "NOT met"
    print(
        f"  wall {minutes:.1f} min, CPU {cpu / dt:.0%} of one core; at 1000 trials ≈ {scaled:.1f} min "
        f"(target < {TARGET_REPRODUCE_MINUTES} min: {verdict}; ×{ORIGINAL_REPRODUCE_MINUTES / scaled:.1f} "
        f"against ~{ORIGINAL_REPRODUCE_MINUTES} min before the compiled loops, quoted)"
    )
    after = reference_rate(repeat=3)
    if before is None or after is None:
        print("  reference swarm rate: not measured (no git checkout with the reference commit)")
    else:
        judged = sorted(scaled * r / REFERENCE_RATE_AT_TARGETS for r in (before, after))
        print(
            f"  this machine runs the reference swarm code (bench swarm's; medians of 3) at {before:,.0f} "
            f"agent-steps/s before the run and {after:,.0f} after, {REFERENCE_RATE_AT_TARGETS:,} where the targets "
            f"were set (quoted): judged there, this run's {scaled:.1f} min at 1000 trials would be "
            f"≈ {judged[0]:.1f}–{judged[1]:.1f} min (target < {TARGET_REPRODUCE_MINUTES} min by that ratio: "
            f"{'met' if judged[1] < TARGET_REPRODUCE_MINUTES else 'NOT met'})"
        )
    peak = memory.peak_sum / 2**20
    rss_verdict = "met" if peak < TARGET_REPRODUCE_RSS_MB else "NOT met"
    print(
        f"  peak RSS of all processes together {peak:,.0f} MB (target < {TARGET_REPRODUCE_RSS_MB} MB: "
        f"{rss_verdict}); largest single process {memory.peak_process / 2**20:,.0f} MB"
    )
    shutil.rmtree(out, ignore_errors=True)


TARGET_VALIDATE_SECONDS = 30  # 10,000 episodes on 2 cores


def bench_validate(trials: int, workers: int | None) -> None:
    """``groundhog datasets validate`` over the episodes of two swarm studies (14 arms × ``trials``),
    in a subprocess; the per-episode cost of the compiled and the strict path measured side by side."""
    import subprocess
    import sys

    from record.config import load_study, resolve_study
    from record.episode import catalog_path
    from record.episode.validation import verdict
    from record.run import RunOptions, record_study

    n_workers = workers or 2
    out = Path(tempfile.mkdtemp(prefix="groundhog-bench-validate-"))
    for name in ("swarm-both-ambiguities", "swarm-time-varying"):
        record_study(
            load_study(resolve_study(name)), out=out, trials=trials, run=RunOptions(workers=workers, progress=False)
        )
    files = sorted(out.rglob("*.mcap"))
    print(f"\n## `groundhog datasets validate` on {len(files):,} swarm episodes ({n_workers} workers)")
    sample = files[:: max(1, len(files) // 200)][:200]
    for path in sample[:3]:
        verdict(path, compiled=True)  # compile or load the parser once
    per = {}
    for compiled in (False, True):
        t0 = time.process_time()
        for path in sample:
            verdict(path, compiled=compiled)
        per[compiled] = (time.process_time() - t0) / len(sample) * 1000
    print(
        f"  per episode, one core: strict decoder {per[False]:.2f} ms, compiled /step parse {per[True]:.2f} ms "
        f"(×{per[False] / per[True]:.2f}, measured)"
    )
    command = [
        sys.executable,
        "-m",
        "groundhog",
        "datasets",
        "validate",
        str(out),
        "--quiet",
        "--workers",
        str(n_workers),
    ]
    walls = []
    for _ in range(3):
        catalog_path(out).unlink(missing_ok=True)  # validate afresh each time
        t0 = time.perf_counter()
        subprocess.run(command, check=False, stdout=subprocess.DEVNULL)
        walls.append(time.perf_counter() - t0)
    wall = statistics.median(walls)
    scaled = wall * 10_000 / len(files)
    verdict_text = "met" if scaled < TARGET_VALIDATE_SECONDS else "NOT met"
    print(
        f"  wall {wall:.1f} s (median of 3), {len(files) / wall:,.0f} episodes/s; at 10,000 episodes ≈ "
        f"{scaled:.1f} s (target < {TARGET_VALIDATE_SECONDS} s on 2 cores: {verdict_text})"
    )
    own, children = _peak_rss_mb()
    print(f"  peak RSS: this process {own:.0f} MB, largest child {children:.0f} MB")
    shutil.rmtree(out, ignore_errors=True)


def run_benchmarks(
    what: Sequence[str],
    *,
    trials: int = 500,
    repeat: int = 3,
    workers: int | None = None,
    reference: Path | None = None,
    episodes_dir: Path | None = None,
) -> None:
    """Run the selected benchmarks (``vi``, ``record``, ``export``, ``swarm``, ``replay``, ``pomdp``,
    ``traffic``, ``envs`` or ``all``; ``reproduce``, ``validate`` and ``traffic-equivalence`` only when
    named); print the figures."""
    chosen = {"vi", "record", "export", "swarm", "replay", "pomdp", "traffic", "envs"} if "all" in what else set(what)
    print(f"# groundhog bench — {time.strftime('%Y-%m-%d')} — {_machine()}")
    print(f"medians of {repeat} runs; numpy {np.__version__}")
    if "vi" in chosen:
        bench_vi(repeat)
    dirs: dict[str, StudyLayout] = {}
    if "record" in chosen or "export" in chosen:
        dirs = bench_record(trials, repeat, workers)
    if "export" in chosen:
        from .conversion import bench_conversion

        bench_export(dirs, repeat, workers)
        bench_conversion(max(50, trials // 5), repeat, reference)
    if "swarm" in chosen:
        bench_swarm(max(20, trials // 5), repeat, workers, reference)
    if "replay" in chosen:
        bench_replay(max(10, trials // 10), repeat)
    solved = bench_pomdp(repeat) if "pomdp" in chosen else None
    if "traffic" in chosen:
        bench_traffic(max(10, trials * 2), workers, solved)
    if "envs" in chosen:
        bench_envs(max(10_000, trials * 100), repeat, episodes_dir)
    if "reproduce" in what:
        bench_reproduce(trials, workers)
    if "validate" in what:
        bench_validate(trials, workers)
    if "traffic-equivalence" in what:
        from .traffic_equivalence import bench_traffic_equivalence

        bench_traffic_equivalence(trials, workers, reference)
    if solved is not None:
        shutil.rmtree(solved, ignore_errors=True)
    for d in dirs.values():
        shutil.rmtree(d.root.parent, ignore_errors=True)
