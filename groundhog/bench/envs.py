"""``groundhog bench envs``: steps per second of every Groundhog environment under a random policy,
with and without recording, beside Gymnasium's own CartPole-v1 measured in the same run."""

from __future__ import annotations

import shutil
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["bench_envs", "file_system"]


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


def _turns_per_second(make: Callable[[], object], steps: int, seed: int = 0) -> float:
    """Agent turns/s of ``steps`` random actions through the turn-based swarm env ``make()``."""
    env: Any = make()
    rng = np.random.default_rng(seed)
    actions = rng.integers(11, size=steps).tolist()
    env.reset(seed=seed)
    start = time.perf_counter()
    for a in actions:
        if not env.agents:
            env.reset()
        if env.truncations[env.agent_selection] or env.terminations[env.agent_selection]:
            env.step(None)
        else:
            env.step(a)
    env.close()
    return steps / (time.perf_counter() - start)


def file_system(path: Path) -> str:
    """The type of the file system ``path`` lies on (``ext4``, ``tmpfs``, …), from the mount table;
    ``unknown`` where there is none to read (not Linux)."""
    try:
        mounts = Path("/proc/self/mounts").read_text().splitlines()
    except OSError:
        return "unknown"
    where, best = str(path.resolve()), ("", "unknown")
    for line in mounts:
        fields = line.split()
        if len(fields) < 3:
            continue
        point = fields[1].replace("\\040", " ")
        inside = where == point or where.startswith(point.rstrip("/") + "/")
        if inside and len(point) >= len(best[0]):
            best = (point, fields[2])
    return best[1]


def bench_envs(steps: int, repeat: int, episodes_dir: Path | None = None) -> None:
    """Print the steps/s of every case; recorded episodes go to a temporary folder inside
    ``episodes_dir`` (default: the system's temporary folder), removed afterwards — recording's cost
    includes that file system's, so the bench says which it is."""
    import gymnasium

    import envs  # noqa: F401 - registers groundhog/*
    from envs import RecordAECEpisodes, RecordEpisodes
    from envs.swarm import env as swarm_env

    out = Path(tempfile.mkdtemp(prefix="groundhog-bench-envs-", dir=episodes_dir))
    print(
        f"\n## environments — a random policy, {steps:,} steps, resets included; recorded episodes in {out.parent} "
        f"({file_system(out)})"
    )
    runs = [0]

    def recorded(make: Callable[[], Any], wrapper: Any) -> Callable[[], object]:
        def made() -> object:
            runs[0] += 1
            return wrapper(make(), out / str(runs[0]))

        return made

    forage = lambda: gymnasium.make("groundhog/Forage-v0")  # noqa: E731
    traffic = lambda: gymnasium.make("groundhog/TrafficSignal-v0")  # noqa: E731
    swarm = lambda: swarm_env(study="swarm-both-ambiguities", arm="ate-b")  # noqa: E731
    cases: list[tuple[str, Callable[[], object], Callable[..., float]]] = [
        ("CartPole-v1 (gymnasium, reference)", lambda: gymnasium.make("CartPole-v1"), _steps_per_second),
        ("groundhog/Forage-v0", forage, _steps_per_second),
        ("groundhog/Forage-v0, recorded", recorded(forage, RecordEpisodes), _steps_per_second),
        ("groundhog/TrafficSignal-v0", traffic, _steps_per_second),
        ("groundhog/TrafficSignal-v0, recorded", recorded(traffic, RecordEpisodes), _steps_per_second),
        ("swarm, turn-based (agent turns)", swarm, _turns_per_second),
        ("swarm, turn-based, recorded", recorded(swarm, RecordAECEpisodes), _turns_per_second),
    ]
    try:
        for _label, make, rate_of in cases:  # warm-up: the compiled world functions load on first use
            rate_of(make, 1000)
        measured: dict[str, list[float]] = {label: [] for label, *_ in cases}
        for k in range(repeat):  # round by round, so that the machine's load falls on every case alike
            for label, make, rate_of in cases:
                measured[label].append(rate_of(make, steps, seed=k))
        rates = {label: statistics.median(values) for label, values in measured.items()}
    finally:
        shutil.rmtree(out, ignore_errors=True)
    reference = rates[cases[0][0]]
    for label, rate in rates.items():
        print(f"  {label:<40} {rate:>12,.0f} steps/s   ×{rate / reference:.2f} CartPole-v1")
    for name in ("groundhog/TrafficSignal-v0", "swarm, turn-based"):
        plain = rates[next(label for label, *_ in cases if label.startswith(name))]
        rec = rates[next(label for label, *_ in cases if label.startswith(name) and label.endswith("recorded"))]
        print(f"  {name}: recording costs ×{plain / rec:.2f}")
    plain, rec = rates[cases[1][0]], rates[cases[2][0]]
    print(
        f"  Forage-v0 at least as fast as CartPole-v1: {'met' if plain >= reference else 'NOT met'}; "
        f"recording costs ×{plain / rec:.2f} (target ≤ ×2: {'met' if plain / rec <= 2 else 'NOT met'})"
    )
