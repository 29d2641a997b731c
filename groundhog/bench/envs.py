"""``groundhog bench envs``: steps per second of every Groundhog environment under a random policy,
with and without recording, beside Gymnasium's own CartPole-v1 measured in the same run."""

from __future__ import annotations

import shutil
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

__all__ = ["bench_envs"]


def _steps_per_second(make: Callable[[], object], steps: int, seed: int = 0) -> float:
    """Steps/s of ``steps`` random actions (drawn beforehand) through ``make()``, resets included."""
    env = make()
    rng = np.random.default_rng(seed)
    actions = rng.integers(env.action_space.n, size=steps).tolist()  # type: ignore[attr-defined]
    env.reset(seed=seed)  # type: ignore[attr-defined]
    start = time.perf_counter()
    for a in actions:
        _obs, _r, terminated, truncated, _info = env.step(a)  # type: ignore[attr-defined]
        if terminated or truncated:
            env.reset()  # type: ignore[attr-defined]
    env.close()  # type: ignore[attr-defined] # (a recorder commits its last episodes here: timed too)
    return steps / (time.perf_counter() - start)


def bench_envs(steps: int, repeat: int) -> None:
    import gymnasium

    import envs  # noqa: F401 - registers groundhog/*
    from envs import RecordEpisodes

    print(f"\n## environments — a random policy, {steps:,} steps, resets included")
    out = Path(tempfile.mkdtemp(prefix="groundhog-bench-envs-"))
    runs = [0]

    def recorded() -> object:
        runs[0] += 1
        return RecordEpisodes(gymnasium.make("groundhog/Forage-v0"), out / str(runs[0]))

    cases: list[tuple[str, Callable[[], object]]] = [
        ("CartPole-v1 (gymnasium, reference)", lambda: gymnasium.make("CartPole-v1")),
        ("groundhog/Forage-v0", lambda: gymnasium.make("groundhog/Forage-v0")),
        ("groundhog/Forage-v0, recorded", recorded),
    ]
    rates = {}
    try:
        for _label, make in cases:  # warm-up: the compiled world functions load on first use
            _steps_per_second(make, 1000)
        for label, make in cases:
            rates[label] = statistics.median(_steps_per_second(make, steps, seed=k) for k in range(repeat))
    finally:
        shutil.rmtree(out, ignore_errors=True)
    reference = rates[cases[0][0]]
    for label, rate in rates.items():
        print(f"  {label:<40} {rate:>12,.0f} steps/s   ×{rate / reference:.2f} CartPole-v1")
    plain, rec = rates[cases[1][0]], rates[cases[2][0]]
    print(
        f"  Forage-v0 at least as fast as CartPole-v1: {'met' if plain >= reference else 'NOT met'}; "
        f"recording costs ×{plain / rec:.2f} (target ≤ ×2: {'met' if plain / rec <= 2 else 'NOT met'})"
    )
