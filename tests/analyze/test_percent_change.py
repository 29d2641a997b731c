"""The percent-change formula and the statistics (spec foraging.md §8)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from analyze.percent_change import format_percent, percent_change
from analyze.stats import describe


@pytest.mark.parametrize(
    ("method", "base", "expected"),
    [
        (-20, 40, -150.0),
        (-50, -200, 75.0),
        (0, 12.5, -100.0),
        (110, 100, 10.0),
        (-1943, -77, -2423.376623376623),
    ],
)
def test_examples_from_the_spec(method, base, expected):
    assert percent_change(method, base) == pytest.approx(expected)


def test_zero_baseline_gives_infinity_and_zero_against_zero_nan():
    assert percent_change(5.0, 0.0) == math.inf
    assert percent_change(-5.0, 0.0) == -math.inf
    assert math.isnan(percent_change(0.0, 0.0))
    assert format_percent(math.inf) == "∞" and format_percent(-math.inf) == "−∞"
    assert format_percent(-150.0) == "-150.00%" and format_percent(2.345) == "+2.35%"


@given(st.floats(-1e6, 1e6), st.floats(-1e6, 1e6).filter(lambda b: abs(b) > 1e-3))
def test_sign_means_better(method, base):
    """Positive exactly when the method's value is higher, whatever the baseline's sign."""
    pct = percent_change(method, base)
    assert (pct > 0) == (method > base)
    assert (pct < 0) == (method < base)


@given(st.lists(st.integers(-3000, 1000), min_size=1, max_size=200))
def test_statistics_use_linear_quantiles_and_population_std(values):
    u = np.array(values, dtype=float)
    s = describe(u)
    assert s["upper_quartile"] == pytest.approx(np.quantile(u, 0.75))
    assert s["lower_quartile"] == pytest.approx(np.quantile(u, 0.25))
    assert s["median"] == pytest.approx(np.median(u))
    assert s["std"] == pytest.approx(np.std(u, ddof=0), abs=1e-9)
    assert s["min"] <= s["lower_quartile"] <= s["median"] <= s["upper_quartile"] <= s["max"]


def test_constant_sample_has_zero_std_so_minus_100_percent():
    s = describe(np.full(10, -1943.0))
    assert s["std"] == 0.0
    assert percent_change(s["std"], 112.59) == -100.0
