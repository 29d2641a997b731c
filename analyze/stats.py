"""Per-arm statistics of the trial performance (dissertation §4.5, Appendix B; spec §8).

The performance of a trial is U for a single robot and the normalised Ū = Σ U / N for N agents.
Over the trials of an arm: max, upper quartile, mean, median, lower quartile, min and the
population standard deviation; quantiles interpolate linearly (numpy's default), as the
original analysis did.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import polars as pl

__all__ = ["STATISTICS", "STATISTIC_LABELS", "ArmStatistics", "describe", "trial_values"]

#: Statistic keys in table order.
STATISTICS = ("max", "upper_quartile", "mean", "median", "lower_quartile", "min", "std")
STATISTIC_LABELS = {
    "max": "Max",
    "upper_quartile": "Upper quartile",
    "mean": "Mean",
    "median": "Median",
    "lower_quartile": "Lower quartile",
    "min": "Min",
    "std": "Std",
}


@dataclass(frozen=True)
class ArmStatistics:
    """Summary of one arm's trials.

    Attributes:
        n: trials.
        values: statistic key → value of U (Ū for swarms).
        food_delivered_mean: mean food delivered per robot-trial.
        battery_died_percent: percent of robot-trials whose battery died.
        distance_mean, home_visits_mean: per robot-trial means.
    """

    n: int
    values: dict[str, float]
    food_delivered_mean: float
    battery_died_percent: float
    distance_mean: float
    home_visits_mean: float


def trial_values(episodes: pl.DataFrame) -> pl.DataFrame:
    """One row per (arm, trial): ``U`` = Σ U / number of agents."""
    return (
        episodes.group_by(["arm", "trial"])
        .agg((pl.col("U").sum() / pl.col("n_agents").first()).alias("U"))
        .sort(["arm", "trial"])
    )


def describe(u: np.ndarray) -> dict[str, float]:
    """The seven statistics of a sample (linear quantiles, population std)."""
    u = np.asarray(u, dtype=float)
    if u.size == 0:
        return {k: float("nan") for k in STATISTICS}
    return {
        "max": float(np.max(u)),
        "upper_quartile": float(np.quantile(u, 0.75)),
        "mean": float(np.mean(u)),
        "median": float(np.median(u)),
        "lower_quartile": float(np.quantile(u, 0.25)),
        "min": float(np.min(u)),
        "std": float(np.std(u, ddof=0)),
    }


def arm_statistics(episodes: pl.DataFrame) -> dict[str, ArmStatistics]:
    """Statistics of every arm in an episodes table (one row per episode × agent)."""
    per_trial = trial_values(episodes)
    out: dict[str, ArmStatistics] = {}
    for arm in sorted(episodes["arm"].unique().to_list()):
        u = per_trial.filter(pl.col("arm") == arm)["U"].to_numpy()
        rows = episodes.filter(pl.col("arm") == arm)
        out[arm] = ArmStatistics(
            n=int(u.size),
            values=describe(u),
            food_delivered_mean=float(rows["food_delivered"].mean()),
            battery_died_percent=float(rows["battery_died"].cast(pl.Float64).mean() * 100.0),
            distance_mean=float(rows["distance"].mean()),
            home_visits_mean=float(rows["home_visits"].mean()),
        )
    return out
