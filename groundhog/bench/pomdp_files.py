"""``groundhog bench pomdp --files DIR``: the POMDP solvers on a folder of standard ``.pomdp`` files.

For every file: how long it takes to read (or the reader's reason for refusing it), Perseus's
solve (time, stages, vectors, V(b0), the residual it stopped at), the average discounted reward
(ADR) of the policy in simulation with its standard error, and — for models small enough — the
exact solver's V(b0), which Perseus's lower bound must not exceed. Where the field has published
Perseus results (Spaan & Vlassis 2005) they are printed beside ours, and so are SARSOP's time and
lower bound where issue 27 quotes them (:data:`SARSOP`; not re-measured here).
"""

from __future__ import annotations

import queue
import resource
import time
from dataclasses import dataclass
from multiprocessing import Queue, get_context
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["PUBLISHED", "SARSOP", "Published", "Sarsop", "bench_pomdp_files"]


@dataclass(frozen=True)
class Published:
    """A published Perseus result on a standard file, and how it is scored."""

    adr: float
    #: Solve time reported in the paper (seconds, on the authors' 2005 machine), as quoted in the
    #: literature; not re-measured here.
    seconds: float | None
    #: Whether a simulated run ends on reaching a goal (Hallway, Hallway2 and Tag are scored so).
    stop_at_terminal: bool


#: Perseus's published average discounted rewards (Spaan & Vlassis 2005, JAIR 24), by file stem.
PUBLISHED = {
    "tiger-grid": Published(2.34, 104.0, False),
    "hallway": Published(0.51, 35.0, True),
    "hallway2": Published(0.35, 10.0, True),
    "tagavoid": Published(-6.17, 1670.0, True),
}


@dataclass(frozen=True)
class Sarsop:
    """SARSOP's result on a standard file as issue 27 quotes it: its solve time (seconds) and, for
    the large files, the lower bound at b0 it had reached by then."""

    seconds: float
    lower: float | None = None


#: SARSOP (AdaCompNUS/sarsop, built from its public source by the planners and run on the machine
#: issue 27's targets were set on), by file stem — quoted, not re-measured here. The issue asks of
#: the small files a solve within 10× SARSOP's time, of the large ones a lower bound within 1 % of
#: the best known value no later than SARSOP's.
SARSOP = {
    "tiger": Sarsop(0.01),
    "shuttle.95": Sarsop(0.01),
    "4x3.95": Sarsop(1.2),
    "hallway": Sarsop(213.0, 0.999),
    "hallway2": Sarsop(201.0, 0.374),
    "tiger-grid": Sarsop(315.0, 2.27),
    "tagavoid": Sarsop(208.0, -6.16),
}

#: Models up to this many states are also solved exactly (with a time limit).
EXACT_STATES = 12


def _exact(path: Path, time_limit: float, out: Queue) -> None:
    from policies.pomdp import solve_exact
    from record.importers import read_pomdp

    model = read_pomdp(path)
    exact = solve_exact(model, tol=1e-6, time_limit=time_limit)
    out.put((exact.policy.value(model.start_belief()), exact.epochs, exact.converged))


def _exact_within(path: Path, time_limit: float) -> tuple[float, int, bool] | None:
    """Exact value iteration in a child process, stopped after ``time_limit`` seconds whatever it is
    doing (the solver checks its limit only between epochs, and one epoch can explode)."""
    context = get_context("fork")
    out: Queue = context.Queue()
    child = context.Process(target=_exact, args=(path, time_limit, out), daemon=True)
    child.start()
    try:
        return out.get(timeout=time_limit + 5)
    except queue.Empty:
        return None
    finally:
        child.kill()
        child.join()


def _files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() == ".pomdp")


def bench_pomdp_files(
    folder: Path,
    *,
    beliefs: int = 1000,
    tol: float = 1e-3,
    time_limit: float = 600.0,
    runs: int = 1000,
    steps: int = 251,
    seed: int = 0,
    exact_limit: float = 60.0,
    grow: bool = False,
) -> list[dict[str, object]]:
    """Solve and simulate every ``.pomdp`` file of ``folder``; print one block per file; return the rows.

    With ``grow`` each file SARSOP's lower bound is quoted for (the large ones, which the issue
    judges by the bound reached in SARSOP's time) is solved on a growing belief set from the blind
    policies (:func:`~policies.pomdp.grow_perseus`, from ``beliefs``) for as long as SARSOP took,
    with the time V(b0) first came within 1 % of that bound; the others as without ``grow`` (the
    small ones are judged by the time of a whole solve).
    """
    from policies.errors import GroundhogError
    from policies.pomdp import simulate
    from record.importers import read_pomdp

    print(f"\n## POMDP files in {folder}")
    print(
        f"  Perseus: {beliefs} beliefs"
        + f", tolerance {tol:g}, at most {time_limit:g} s"
        + (
            "; the files SARSOP's lower bound is quoted for: a growing set (doubled whenever one converges) from "
            "the blind policies, for SARSOP's time"
            if grow
            else ""
        )
        + f"; ADR: {runs} runs of "
        f"{steps} steps, seed {seed}; exact for models of ≤ {EXACT_STATES} states, at most "
        f"{exact_limit:g} s"
    )
    rows: list[dict[str, object]] = []
    for path in _files(folder):
        row: dict[str, object] = {"file": path.name}
        rows.append(row)
        t0 = time.perf_counter()
        try:
            model = read_pomdp(path)
        except GroundhogError as exc:
            row["refused"] = str(exc)
            print(f"  {path.name}: refused — {exc}")
            continue
        row["read_seconds"] = time.perf_counter() - t0
        S, A, Z = model.n_states, model.n_actions, model.n_observations
        b0 = model.start_belief()
        sarsop = SARSOP.get(path.stem.lower())
        grows = grow and sarsop is not None and sarsop.lower is not None
        limit = sarsop.seconds if grows and sarsop is not None else time_limit
        trace: list[tuple[float, float]] = []  # (seconds, V(b0)) after each stage
        try:
            solution = _solve(model, beliefs, seed, tol, limit, grows, trace)
        except GroundhogError as exc:
            row["refused"] = str(exc)
            print(f"  {path.name}: {S} states, {A} actions, {Z} observations; not solved — {exc}")
            continue
        policy = solution.policy
        value = policy.value(b0)
        row.update(
            seconds=solution.seconds,
            stages=solution.iterations,
            vectors=len(policy),
            value=value,
            converged=solution.converged,
            residual=solution.residual,
        )
        known = PUBLISHED.get(path.stem.lower())
        stop = known.stop_at_terminal if known is not None else False
        e = simulate(model, policy, runs=runs, steps=steps, rng=np.random.default_rng(seed), stop_at_terminal=stop)
        row.update(adr=e.adr, se=e.standard_error)
        state = "converged" if solution.converged else "NOT converged"
        print(
            f"  {path.name}: {S} states, {A} actions, {Z} observations; read {row['read_seconds']:.2f} s; Perseus "
            f"{solution.seconds:.1f} s, {solution.iterations} stages ({state}, residual {solution.residual:.2g}), "
            f"{len(policy)} vectors, V(b0) = {value:.4f}; ADR {e.adr:.4f} ± {e.standard_error:.4f}"
            + (" (runs end at the goal)" if stop else "")
        )
        if known is not None:
            gap = (e.adr - known.adr) / e.standard_error if e.standard_error > 0 else float("inf")
            within = "within" if abs(gap) <= 2 else "NOT within"
            quoted = f"; published time {known.seconds:g} s (2005 hardware)" if known.seconds else ""
            print(f"    published Perseus ADR {known.adr:g}: ours is {gap:+.1f} SE from it ({within} 2 SE){quoted}")
            row.update(published_adr=known.adr, published_seconds=known.seconds)
        if sarsop is not None:
            print("    " + _beside_sarsop(sarsop, solution.seconds, value))
            row.update(sarsop_seconds=sarsop.seconds, sarsop_lower=sarsop.lower)
            if sarsop.lower is not None:
                near = sarsop.lower - 0.01 * abs(sarsop.lower)
                when = next((t for t, v in trace if v >= near), None)
                row.update(within_1pc_seconds=when)
                print(
                    f"    V(b0) within 1 % of SARSOP's {sarsop.lower:g} (≥ {near:.4f}): "
                    + (
                        f"after {when:.1f} s — {'no later' if when <= sarsop.seconds else 'LATER'} than SARSOP's "
                        f"{sarsop.seconds:g} s"
                        if when is not None
                        else f"NOT reached in {solution.seconds:.1f} s"
                    )
                )
        if S <= EXACT_STATES:
            t0 = time.perf_counter()
            exact = _exact_within(path, exact_limit)
            if exact is None:
                print(f"    exact: stopped after {exact_limit:g} s (one epoch can take longer than the whole limit)")
            else:
                v, epochs, converged = exact
                row.update(exact_value=v, exact_converged=converged)
                if converged:
                    verdict = f"Perseus's lower bound {value:.6f} {'≤' if value <= v + 1e-6 else 'ABOVE'} exact"
                else:
                    verdict = "NOT converged: an epoch's value, not compared"
                print(
                    f"    exact: V(b0) = {v:.6f} after {epochs} epochs in {time.perf_counter() - t0:.1f} s; {verdict}"
                )
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"  {len(rows)} files, {sum('refused' in r for r in rows)} refused; peak RSS {peak:.0f} MB")
    return rows


def _solve(
    model: Any, beliefs: int, seed: int, tol: float, limit: float, grow: bool, trace: list[tuple[float, float]]
) -> Any:
    """Perseus on ``beliefs`` beliefs, or on a set growing from them (from the blind policies);
    ``trace`` gets (seconds, V(b0)) after every stage."""
    from policies.pomdp import grow_perseus, solve_perseus

    t0 = time.perf_counter()

    def stage(iteration: int, vectors: int, value: float) -> None:
        trace.append((time.perf_counter() - t0, value))

    if grow:
        return grow_perseus(
            model, n_beliefs=beliefs, seed=seed, tol=tol, time_limit=limit, initial="blind", progress=stage
        )
    return solve_perseus(model, n_beliefs=beliefs, seed=seed, tol=tol, time_limit=limit, progress=stage)


def _beside_sarsop(sarsop: Sarsop, seconds: float, value: float) -> str:
    """Perseus's time and lower bound set beside SARSOP's quoted ones."""
    ratio = seconds / sarsop.seconds
    line = f"SARSOP (quoted, issue 27): {sarsop.seconds:g} s; Perseus took ×{ratio:.1f} its time"
    if sarsop.lower is None:
        return line + f" (within 10×: {'yes' if ratio <= 10 else 'NO'})"
    better = "above" if value > sarsop.lower else "below"
    return line + f", its lower bound {value:.4f} {better} SARSOP's {sarsop.lower:g}"
