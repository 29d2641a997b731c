"""A tabular Q-learner trained on groundhog/Forage-v0 under T0, then evaluated under T0, T1 and T2
beside the FSM and MDP robots of Table 4.5.2, ending in the resilience report.

    python docs/examples/q_learning.py --trials 100 --out out

Nothing here is part of Groundhog: it is what a user writes. The study file declares the Q-learner
as an external decision-maker by name; the code is handed to ``record_study`` (the command line
would be ``groundhog record q-vs-baselines.toml --policy q=mymodule:make_q``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium
import numpy as np

import envs  # noqa: F401 - registers groundhog/Forage-v0
from analyze import analyze_study
from record import load_study
from record.run import RunOptions, record_study

STUDY = """
reproduces = "Table 4.5.2"
title = "A Q-learner against the FSM and MDP robots"
seed = 452
trials = 100

[defaults]
world = "foraging-fullmap"
steps = 100
battery_size = 10
heading = 1

[columns.T0]
label = "T0^t"
map = "5x5-t0"
true_model = "T0^t"

[columns.T1]
label = "T1^t"
map = "5x5-t1"
true_model = "T1^t"

[columns.T2]
label = "T2^t"
map = "5x5-t2"
true_model = "T2^t"

[groups.fsm]
label = "FSM (baseline)"
policy = { kind = "fsm", selection = "weighted" }

[groups.mdp]
label = "MDP"
policy = { kind = "mdp", model = "T0" }

[groups.q]
label = "Q-learning (trained under T0)"
policy = { kind = "external", name = "q-learner" }

[[comparisons]]
name = "MDP and Q-learning vs FSM"
baseline = "fsm"
methods = ["mdp", "q"]
"""


def state(obs) -> tuple[int, ...]:
    return (int(obs["x"]), int(obs["y"]), int(obs["has_food"]), int(obs["battery"]), *map(int, obs["food"]))


class GreedyQ:
    """Acts greedily on a learned table; breaks ties with the trial's own random stream."""

    def __init__(self, q: dict) -> None:
        self.q = q
        self.rng = np.random.default_rng(0)

    def reset(self, *, rng: np.random.Generator) -> None:
        self.rng = rng

    def act(self, obs) -> int:
        values = self.q.get(state(obs))
        if values is None:
            return int(self.rng.integers(11))
        best = np.flatnonzero(values == values.max())
        return int(best[self.rng.integers(len(best))])


def make_q(observation_space, action_space, seed: int, episodes: int = 2000) -> GreedyQ:
    """Train by ε-greedy Q-learning on the T0 map (episodes end at a dead battery), deterministically from ``seed``."""
    env = gymnasium.make("groundhog/Forage-v0", study="single-fsm-vs-mdp", arm="fsm-T0", until="terminal")
    rng = np.random.default_rng(seed)
    q: dict[tuple[int, ...], np.ndarray] = {}
    for k in range(episodes):
        obs, _info = env.reset(seed=seed, options={"trial": k})
        epsilon = max(0.05, 1.0 - k / (0.8 * episodes))
        done = False
        while not done:
            s = state(obs)
            values = q.setdefault(s, np.zeros(action_space.n))
            a = int(rng.integers(action_space.n)) if rng.random() < epsilon else int(values.argmax())
            obs, reward, terminated, truncated, _info = env.step(a)
            target = reward + (0.0 if terminated else 0.95 * q.setdefault(state(obs), np.zeros(action_space.n)).max())
            values[a] += 0.2 * (target - values[a])
            done = terminated or truncated
    return GreedyQ(q)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=100)
    parser.add_argument("--out", type=Path, default=Path("out"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    study_file = args.out / "q-vs-baselines.toml"
    study_file.write_text(STUDY)
    study = load_study(study_file)
    record_study(study, out=args.out, trials=args.trials, policies={"q": make_q}, run=RunOptions(progress=False))
    result = analyze_study(study, out=args.out, trials=args.trials, report=True)
    print((result.reports / "percent_change.md").read_text())
    print(f"report: {result.reports / 'report.html'}")


main()
