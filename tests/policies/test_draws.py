"""NumPy's random() and integers() replayed from raw PCG64 words (policies.draws) give exactly
NumPy's numbers, including integers(1) drawing nothing and PCG64's buffered 32-bit half-words."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from policies.draws import STREAM_POS, Streams, exhausted, new_streams, next_double, next_index, next_integer

DRAWS = st.lists(
    st.one_of(
        st.just(("random",)),
        st.tuples(st.just("index"), st.sampled_from([1, 1, 2, 3, 5, 8, 25, 624, 625, 1000, 2**31 + 7, 2**32])),
        st.just(("one-to-eight",)),
    ),
    min_size=1,
    max_size=300,
)


def _replay(draws, k, draw):
    if draw[0] == "random":
        return next_double(draws, k)
    if draw[0] == "index":
        return next_index(draws, k, draw[1])
    return next_integer(draws, k, 1, 9)


def _numpy(g, draw):
    if draw[0] == "random":
        return g.random()
    if draw[0] == "index":
        return g.integers(draw[1])
    return g.integers(1, 9)


@given(seed=st.integers(0, 2**32), key=st.tuples(st.integers(0, 50), st.integers(0, 5000)), draws=DRAWS)
def test_replayed_draws_equal_numpy(seed, key, draws):
    sequence = np.random.SeedSequence(seed, spawn_key=key)
    reference = np.random.Generator(np.random.PCG64(sequence))
    streams = new_streams([np.random.Generator(np.random.PCG64(sequence))], 1200)
    for draw in draws:
        assert _replay(streams, 0, draw) == _numpy(reference, draw), draw


def test_many_streams_side_by_side():
    """Streams of one array are independent: stream k replays generator k."""
    gens = [np.random.default_rng(s) for s in range(40)]
    refs = [np.random.default_rng(s) for s in range(40)]
    draws = new_streams(gens, 500)
    order = np.random.default_rng(99).integers(0, 40, 4000)
    for k in order.tolist():
        if k % 3:
            assert next_double(draws, k) == refs[k].random()
        else:
            assert next_index(draws, k, 7) == refs[k].integers(7)


def test_integers_of_one_draws_nothing():
    g = np.random.default_rng(3)
    draws = new_streams([g], 4)
    assert [next_index(draws, 0, 1) for _ in range(100)] == [0] * 100
    assert int(draws.state[0, STREAM_POS]) == 0


def test_a_stream_that_runs_out_says_so():
    draws = new_streams([np.random.default_rng(1)], 2)
    assert next_double(draws, 0) >= 0 and next_double(draws, 0) >= 0
    assert next_double(draws, 0) == -1.0 and exhausted(draws)
    assert next_index(draws, 0, 5) == -1


def test_streams_top_up_and_stay_exact():
    g, reference = np.random.default_rng(8), np.random.default_rng(8)
    s = Streams([g], words=16)
    for _ in range(500):
        s.ensure(8)
        assert next_double(s.draws, 0) == reference.random()
        assert next_index(s.draws, 0, 9) == reference.integers(9)


def test_only_fresh_pcg64_generators_are_replayed():
    used = np.random.default_rng(1)
    used.integers(5)  # leaves a buffered half-word behind
    with pytest.raises(ValueError, match="fresh PCG64"):
        new_streams([used], 8)
    with pytest.raises(ValueError, match="fresh PCG64"):
        new_streams([np.random.Generator(np.random.MT19937(1))], 8)
