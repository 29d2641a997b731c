"""policies.jit.borrowed: the same arrays in compiled code, with their reference counts untouched."""

from __future__ import annotations

import sys
from typing import NamedTuple

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from policies.jit import borrowed


class Pair(NamedTuple):
    values: np.ndarray
    flags: np.ndarray


@numba.njit
def _add(pair: Pair, k: int) -> int:
    """Adds k to every value through helpers that are not inlined (numba then keeps the counts)."""
    return _add_borrowed(pair, (np.int64(k), pair.values), "")


@numba.njit
def _add_borrowed(pair: Pair, extra: tuple[np.int64, np.ndarray], label: str) -> int:
    pair, extra, label = borrowed((pair, extra, label))
    total = 0
    for i in range(pair.values.shape[0]):
        total += _bump(pair.values, pair.flags, i, extra[0])
    return total + extra[1].shape[0] + len(label)


@numba.njit(no_cpython_wrapper=True)
def _bump(values: np.ndarray, flags: np.ndarray, i: int, k: np.int64) -> int:
    values[i] += k
    flags[i] = values[i] > 0
    return int(flags[i])


@numba.njit
def _sum_strided(a: np.ndarray) -> float:
    a = borrowed(a)
    total = 0.0
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            total += a[i, j]
    return total


@numba.njit
def _with_text(label: str, values: np.ndarray) -> int:
    label, values = borrowed((label, values))
    return len(label) + values.shape[0]


@numba.njit
def _swap_sum(pair: tuple[np.ndarray, np.ndarray]) -> float:
    a, b = borrowed(pair)  # a tuple of one array type (numba's UniTuple)
    total = 0.0
    for i in range(a.shape[0]):
        a[i], b[i] = b[i], a[i]
        total += a[i] - b[i]
    return total


def test_python_identity() -> None:
    pair = Pair(np.zeros(3), np.zeros(3, dtype=np.bool_))
    assert borrowed(pair) is pair


def test_writes_reach_the_callers_arrays_and_counts_are_unchanged() -> None:
    values = np.arange(-3, 5, dtype=np.int64)
    flags = np.zeros(values.shape[0], dtype=np.bool_)
    pair = Pair(values, flags)
    _add(pair, 1)  # compiled
    before = sys.getrefcount(values), sys.getrefcount(flags)
    for _ in range(1000):
        _add(pair, 0)
    assert (sys.getrefcount(values), sys.getrefcount(flags)) == before
    assert values.tolist() == list(range(-2, 6))
    assert flags.tolist() == [v > 0 for v in range(-2, 6)]


def test_a_tuple_of_one_array_type() -> None:
    a, b = np.arange(5.0), np.arange(5.0) * 10
    before = sys.getrefcount(a), sys.getrefcount(b)
    assert _swap_sum((a, b)) == float((np.arange(5.0) * 9).sum())
    assert a.tolist() == [0.0, 10.0, 20.0, 30.0, 40.0] and b.tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert (sys.getrefcount(a), sys.getrefcount(b)) == before


def test_other_members_keep_their_references() -> None:
    """A member that is not an array (a string here) is counted as any new value is."""
    label = "".join(["groundhog", "-day"])  # a fresh object
    values = np.zeros(4)
    _with_text(label, values)
    before = sys.getrefcount(label)
    for _ in range(1000):
        assert _with_text(label, values) == 17
    assert sys.getrefcount(label) == before


@settings(max_examples=40, deadline=None)
@given(
    rows=st.integers(1, 6),
    cols=st.integers(1, 6),
    step=st.integers(1, 3),
    seed=st.integers(0, 2**32 - 1),
)
def test_a_strided_view_reads_the_same(rows: int, cols: int, step: int, seed: int) -> None:
    base = np.random.default_rng(seed).integers(-100, 100, size=(rows * step, cols * step)).astype(float)
    view = base[::step, ::-step]  # not contiguous, negative strides
    assert _sum_strided(view) == pytest.approx(float(view.sum()), abs=0)
