"""Files as the original simulator wrote them (``numpy.savez``): results and recordings."""

from __future__ import annotations

import numpy as np

from record.config import load_map, resolve_map


def npz_results(path, trials=5, robots=2):
    rng = np.random.default_rng(0)
    arrays = {
        "num_food_retrieved": rng.integers(0, 5, (trials, robots)),
        "num_times_home_visited": rng.integers(0, 5, (trials, robots)),
        "total_distance_traversed": rng.integers(0, 300, (trials, robots)),
        "total_reward": rng.normal(100, 50, (trials, robots)),
        "battery_died": rng.random((trials, robots)) < 0.2,
    }
    np.savez(path, **arrays)
    return arrays


def npz_recording(path, trials=3, written=2, T=30, map_name="25x25-a"):
    """A recording as the original writes it: uninitialised rows after ``last_trial_written``."""
    grid = load_map(resolve_map(map_name))
    rng = np.random.default_rng(1)
    shape = (trials, 1, T)
    x0, y0 = grid.home[0]
    walk = np.cumsum(rng.integers(-1, 2, (trials, 1, T, 2)), axis=2)
    arrays = {
        "x": np.clip(x0 + walk[..., 0], 0, grid.width - 1),
        "y": np.clip(y0 + walk[..., 1], 0, grid.height - 1),
        "has_food": rng.random(shape) < 0.3,
        "battery": rng.integers(0, 50, shape),
        "last_successful_food_x": rng.integers(-1, 25, shape),
        "last_successful_food_y": rng.integers(-1, 25, shape),
        "last_failed_food_x": rng.integers(-1, 25, shape),
        "last_failed_food_y": rng.integers(-1, 25, shape),
        "last_approach_dir": rng.integers(-1, 9, shape),
        "robot_id": np.array([0]),
        "personality": np.array([16]),
        "last_trial_written": np.array([written - 1]),
    }
    arrays["x"][written:] = -999_999  # never written (np.empty garbage in the original)
    np.savez(path, **arrays)
    return arrays, grid
