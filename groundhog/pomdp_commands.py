"""The ``pomdp`` verbs: ``solve`` a Cassandra ``.pomdp`` file into a pomdp-solve ``.alpha`` policy,
and ``simulate`` a policy for its average discounted reward."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from .verbs import Verb, bounded, warn

__all__ = ["VERBS"]


def _solve_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("model", type=Path, metavar="FILE.pomdp", help="a model in Cassandra's .pomdp format")
    p.add_argument("--out", type=Path, required=True, help="where to write the policy (pomdp-solve's .alpha format)")
    p.add_argument(
        "--method",
        "--solver",
        dest="method",
        choices=("perseus", "exact"),
        default="perseus",
        help="point-based Perseus (any size) or exact value iteration with incremental pruning (small)",
    )
    p.add_argument("--beliefs", type=bounded(1, 100_000), default=1000, help="Perseus: belief points sampled")
    p.add_argument(
        "--grow",
        action="store_true",
        help="Perseus: an anytime solve — once the --beliefs set converges, sample twice as many (the same walks "
        "and more) and go on from the vectors found, until --time-limit, --gap or --max-beliefs; ends with "
        "exit 0 when a set converged before the stop",
    )
    p.add_argument(
        "--max-beliefs",
        type=bounded(1, 1_000_000),
        default=100_000,
        help="Perseus with --grow: the largest belief set",
    )
    p.add_argument("--seed", type=bounded(0), default=0, help="Perseus: seed of the belief sampling")
    p.add_argument(
        "--init",
        choices=("floor", "blind"),
        default="floor",
        help="Perseus: the first vectors — 'floor' (default), the one vector min R / (1 - gamma), or 'blind', each "
        "action's value when taken for ever (as SARSOP starts): fewer stages, not always a higher value "
        "(BENCHMARKS.md)",
    )
    p.add_argument("--tol", type=bounded(1e-12, 1.0, kind=float), default=1e-6, help="convergence threshold")
    p.add_argument("--max-iterations", type=bounded(1, 10**6), default=5000, help="stages or epochs at most")
    p.add_argument(
        "--horizon",
        type=bounded(1, 10**6),
        metavar="H",
        help="exact: the H-step value function (any discount, 1 included) instead of iterating to convergence",
    )
    p.add_argument(
        "--time-limit",
        type=bounded(0.001, 10**7, kind=float),
        metavar="S",
        help="seconds after which no new stage or epoch starts (the policy so far is written; exit 1)",
    )
    p.add_argument(
        "--gap",
        type=bounded(0.0, 10**12, kind=float),
        metavar="G",
        help="Perseus: stop once V(b0) is within G of the upper bound (the fast informed bound, or the "
        "MDP's where the model is too large for it): the policy is then within G of the optimum at b0",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress lines on stderr")
    p.add_argument(
        "--allow-unnormalized",
        action="store_true",
        help="accept T and O rows that do not sum to 1 (as solvers that check nothing do)",
    )


def _sha256(path: Path) -> str:
    """The model file's sha256 (hashlib directly: the episode package, which has the dataset's file
    hash, takes longer to import than a small model takes to solve)."""
    import hashlib

    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def solve(args: argparse.Namespace) -> int:
    from policies.pomdp import grow_perseus, solve_exact, solve_perseus
    from record.importers import read_pomdp, write_alpha
    from record.replacing import replacing

    if args.horizon is not None and args.method != "exact":
        print("groundhog: error: --horizon goes with --method exact (Perseus values an endless run)", file=sys.stderr)
        return 2
    model = read_pomdp(args.model, allow_unnormalized=args.allow_unnormalized)
    if args.method == "perseus" and not model.discount < 1:
        print(
            f"groundhog: error: discount {model.discount:g}: Perseus values an endless run, which needs a discount "
            "below 1 (undiscounted, the value is unbounded); solve a finite horizon exactly instead: --method exact "
            "--horizon H",
            file=sys.stderr,
        )
        return 2
    b0 = model.start_belief()
    log: list[dict[str, float]] = []
    shown = [time.perf_counter()]
    started = time.perf_counter()

    def progress(iteration: int, vectors: int, value: float | None = None) -> None:
        log.append(
            {
                "iteration": iteration,
                "vectors": vectors,
                "seconds": round(time.perf_counter() - started, 3),
                **({"value": value} if value is not None else {}),
            }
        )
        if not args.no_progress and time.perf_counter() - shown[0] >= 5.0:
            shown[0] = time.perf_counter()
            at = f", V(b0) {value:.6f}" if value is not None else ""
            print(
                f"  {args.method} iteration {iteration}: {vectors} vectors{at}, {log[-1]['seconds']:.0f} s",
                file=sys.stderr,
                flush=True,
            )

    upper, bound = _upper_bound(model, b0, args.horizon)
    if args.gap is not None and args.method != "perseus":
        print(
            "groundhog: error: --gap goes with --method perseus (exact value iteration bounds nothing)", file=sys.stderr
        )
        return 2
    if args.grow and (args.method != "perseus" or args.max_beliefs < args.beliefs):
        print(
            "groundhog: error: --grow goes with --method perseus and a --max-beliefs of at least --beliefs",
            file=sys.stderr,
        )
        return 2
    reached = grown = False
    if args.method == "perseus":
        settings = dict(
            n_beliefs=args.beliefs,
            seed=args.seed,
            tol=args.tol,
            progress=progress,
            max_iterations=args.max_iterations,
            time_limit=args.time_limit,
            initial=args.init,
            target=upper - args.gap if args.gap is not None else None,
        )
        if args.grow:
            result = grow_perseus(model, max_beliefs=args.max_beliefs, **settings)
        else:
            result = solve_perseus(model, **settings)
        policy, iterations, converged, reached = result.policy, result.iterations, result.converged, result.reached
        detail = f"{result.beliefs} beliefs, residual {result.residual:.3g}"
        extra: dict[str, object] = {"beliefs": result.beliefs, "residual": result.residual}
        if args.grow:
            grown = any(r[4] for r in result.rounds)  # a set converged before the stop
            detail += f", {len(result.rounds)} belief sets from {args.beliefs}"
            extra["rounds"] = [
                {"beliefs": b, "stages": k, "value": v, "seconds": round(t, 3), "converged": c}
                for b, k, v, t, c in result.rounds
            ]
    else:
        exact = solve_exact(
            model,
            horizon=args.horizon,
            tol=args.tol,
            max_epochs=args.max_iterations,
            progress=progress,
            time_limit=args.time_limit,
        )
        policy, iterations, converged = exact.policy, exact.epochs, exact.converged
        detail = "exact value iteration" + (f", horizon {args.horizon}" if args.horizon else "")
        extra = {}
    seconds = time.perf_counter() - started
    write_alpha(policy, args.out)
    value = policy.value(b0)
    # Perseus starts below the optimum, so its vectors are values of policies: a lower bound. Exact
    # value iteration starts from 0, which bounds nothing when rewards can be negative.
    lower = value if args.method == "perseus" else None
    record = {
        "model": str(args.model),
        "model_sha256": _sha256(args.model),
        "method": args.method,
        "settings": {
            "beliefs": args.beliefs,
            "grow": args.grow,
            "max_beliefs": args.max_beliefs if args.grow else None,
            "seed": args.seed,
            "tol": args.tol,
            "max_iterations": args.max_iterations,
            "time_limit": args.time_limit,
            "horizon": args.horizon,
        },
        "states": model.n_states,
        "actions": model.n_actions,
        "observations": model.n_observations,
        "converged": converged,
        "iterations": iterations,
        "seconds": round(seconds, 3),
        "vectors": len(policy),
        "value_b0": value,
        "bounds_b0": {"lower": lower, "upper": upper, "upper_by": bound},
        "gap": args.gap,
        "gap_reached": reached,
        **extra,
        "log": log,
    }
    with replacing(_log_path(args.out)) as tmp:
        tmp.write_text(json.dumps(record, indent=1) + "\n")
    if grown:
        stop = "the gap" if reached else "the time limit" if not converged else "--max-beliefs or --max-iterations"
        state = f"grew its belief set to {result.beliefs} and stopped at {stop}"
    else:
        state = _state(args, converged, reached, seconds)
    print(
        f"{args.model.name}: {model.n_states} states, {model.n_actions} actions, {model.n_observations} "
        f"observations; {args.method} {state} after {iterations} iterations in {seconds:.1f} s ({detail}); "
        f"{len(policy)} vectors, V(b0) = {value:.6f} ({_bounds(lower, upper, bound)}) → {args.out}, log "
        f"{_log_path(args.out)}"
    )
    return 0 if converged or reached or grown else 1


def _state(args: argparse.Namespace, converged: bool, reached: bool, seconds: float) -> str:
    """How a solve on one belief set (or an exact one) ended, in words."""
    if converged:
        return "converged"
    if reached:
        return f"stopped within the gap {args.gap:g} of the upper bound"
    if args.time_limit and seconds >= args.time_limit:
        return f"NOT converged (time limit {args.time_limit:g} s)"
    return f"NOT converged ({args.max_iterations} iterations)"


#: What bounds the optimum from above, in words (``bounds_b0.upper_by`` in the log).
_BOUNDS = {"informed": "the fast informed bound", "mdp": "the underlying MDP's value"}


def _upper_bound(model, b0, horizon: int | None) -> tuple[float, str]:
    """The tighter upper bound at ``b0`` of the value solved for (an H-step solve's by H-step
    bounds) and which it is: the fast informed bound where the model is small enough, else the MDP's."""
    from policies.pomdp import informed_upper_bound, mdp_upper_bound

    upper, bound = float(b0 @ mdp_upper_bound(model, horizon=horizon)), "mdp"
    if model.discount < 1 or horizon is not None:
        Q = informed_upper_bound(model, horizon=horizon)
        if Q is not None and float((b0 @ Q).max()) < upper:
            upper, bound = float((b0 @ Q).max()), "informed"
    return upper, bound


def _bounds(lower: float | None, upper: float, bound: str) -> str:
    if lower is None:
        return f"{_BOUNDS[bound]} bounds the optimum by {upper:.6f}"
    return (
        f"the optimal discounted value at b0 lies in [{lower:.6f}, {upper:.6f}]: this policy's value and "
        f"{_BOUNDS[bound]}; an endless discounted run, not `pomdp simulate --stop-at-terminal`'s figure"
    )


def _log_path(out: Path) -> Path:
    """The solver's log beside its policy: ``POLICY.alpha`` → ``POLICY.alpha.json``."""
    return out.with_name(out.name + ".json")


def _simulate_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("model", type=Path, metavar="FILE.pomdp", help="the model the policy was solved for")
    p.add_argument("policy", type=Path, metavar="POLICY.alpha", help="α-vectors in pomdp-solve's .alpha format")
    p.add_argument("--runs", type=bounded(1, 10**7), default=1000, help="episodes simulated")
    p.add_argument("--steps", type=bounded(1, 10**6), default=250, help="steps per episode")
    p.add_argument("--seed", type=bounded(0), default=0, help="seed of the simulation")
    p.add_argument(
        "--stop-at-terminal",
        action="store_true",
        help="end a run on entering a goal state (one that resets to the start belief, or absorbs "
        "without reward), as Hallway and Tag are usually scored",
    )


def simulate(args: argparse.Namespace) -> int:
    import numpy as np

    from policies.pomdp import simulate as run
    from record.importers import read_alpha, read_pomdp

    model = read_pomdp(args.model)
    policy = read_alpha(args.policy, model.n_states, model.n_actions)
    e = run(
        model,
        policy,
        runs=args.runs,
        steps=args.steps,
        rng=np.random.default_rng(args.seed),
        stop_at_terminal=args.stop_at_terminal,
    )
    v0 = policy.value(model.start_belief())
    ends = (
        "each run ending at its first goal state, so the rewards after it count 0 (a lower figure than V(b0), "
        "which values an endless run)"
        if args.stop_at_terminal
        else f"each run {e.steps} steps long (V(b0) values an endless run: the two agree as the steps grow)"
    )
    print(
        f"{args.model.name} with {args.policy.name}: average discounted reward {e.adr:.4f} ± "
        f"{e.standard_error:.4f} (standard error; {e.runs} runs, {ends}); the policy's own V(b0) = {v0:.4f}"
    )
    if not args.stop_at_terminal:
        left, enough = truncation(model.discount, float(np.abs(model.reward.values).max()), e.steps, v0)
        if enough is not None:
            warn(
                f"{e.steps} steps leave up to {left:.4g} of the discounted reward uncounted (γ^{e.steps} · max|R| / "
                f"(1 − γ)), more than 1 % of |V(b0)|: the average can differ from V(b0) by up to that much; "
                f"--steps {enough} would bound it below 1 %"
            )
    return 0


def truncation(discount: float, max_reward: float, steps: int, value: float) -> tuple[float, int | None]:
    """How much discounted reward a run of ``steps`` steps can leave out (γ^H · max|R| / (1 − γ)),
    and the steps that would make it at most 1 % of ``|value|`` (None: it already is, or γ = 1)."""
    import math

    if not 0 < discount < 1 or max_reward == 0:
        return 0.0, None
    left = discount**steps * max_reward / (1 - discount)
    target = 0.01 * max(abs(value), 1e-12)
    if left <= target:
        return left, None
    return left, math.ceil(math.log(target * (1 - discount) / max_reward) / math.log(discount))


VERBS = (
    Verb(
        ("pomdp", "solve"),
        "solve a .pomdp file into an .alpha policy (Perseus or exact)",
        "Read a model in Cassandra's .pomdp format (as pomdp-solve, SARSOP and pomdp-py write it), solve it with "
        "point-based Perseus or exact value iteration, and write the α-vectors in pomdp-solve's .alpha format, "
        "with the solver's log and the bounds on the optimal value at the start belief in POLICY.alpha.json. "
        "Exit 1 if it did not converge.",
        _solve_args,
        solve,
        defaults=True,
    ),
    Verb(
        ("pomdp", "simulate"),
        "the average discounted reward of an .alpha policy on its model",
        "Simulate RUNS episodes of STEPS steps from the model's start belief, the policy acting on its "
        "Bayes-updated belief, and print the average discounted reward (ADR) with its standard error (the figure "
        "point-based solvers are compared by). ADR is not V(b0), the value `pomdp solve` prints: V(b0) discounts "
        "an endless run, while a run here lasts STEPS steps — or, with --stop-at-terminal, ends at its first goal "
        "state (Hallway, Tag), where V(b0) would go on collecting reward after each reset; that ADR is lower.",
        _simulate_args,
        simulate,
        defaults=True,
    ),
)
