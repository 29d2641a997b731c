"""NumPy's ``Generator.random()`` and ``Generator.integers(n)`` replayed from raw PCG64 words.

A compiled trial loop cannot call a ``numpy.random.Generator`` cheaply, so the words the
generator's PCG64 bit generator would produce are drawn in bulk beforehand (``random_raw``) and
handed to the loop, which turns them into exactly the numbers NumPy would have returned:

* ``random()`` is one 64-bit word: ``(w >> 11) · 2⁻⁵³``;
* ``integers(n)`` (``integers(0, n)``) uses 32-bit half-words: PCG64 hands out the low half of a
  fresh word and keeps the high half for the next 32-bit request (``random()`` does not touch that
  buffer), and NumPy maps them to ``0 … n−1`` with Lemire's multiply-and-reject method;
  ``integers(1)`` draws nothing.

A stream is one row of ``words`` plus its cursor state (``pos``, the buffered half-word flag and
value, the number of words drawn); a set of streams travels as one :class:`Draws` record (the two
arrays, by name), which :func:`new_streams` makes and :func:`refill` tops up. A stream that runs
out returns ``-1`` (:func:`next_double` returns ``-1.0``) and sets its ``pos`` past its words, so
the caller can draw more words and run again from the start — the draws are a pure function of
the seed. Verified against NumPy over many streams in ``tests/policies/test_draws.py``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .jit import njit

__all__ = [
    "STREAM_POS",
    "Draws",
    "exhausted",
    "new_streams",
    "next_double",
    "next_index",
    "next_integer",
    "refill",
]

#: Columns of a stream's state row: next word, whether a 32-bit half is buffered, the half, and how
#: many words of the stream's row are drawn.
STREAM_POS, STREAM_HAS32, STREAM_U32, STREAM_LEN = 0, 1, 2, 3

_TWO_TO_MINUS_53 = 1.0 / 9007199254740992.0
_LOW32 = np.uint64(0xFFFFFFFF)


class Draws(NamedTuple):
    """A set of draw streams: ``words[k]`` the raw words of stream k (uint64), ``state[k]`` its
    cursor (uint64, columns ``STREAM_…``). Compiled functions take it whole."""

    words: np.ndarray
    state: np.ndarray


def new_streams(generators: list[np.random.Generator], words: int) -> Draws:
    """Streams over fresh generators: ``words[k]`` the next ``words`` raw outputs of generator
    k's bit generator (consumed from it), ``state[k]`` the cursor (all zero)."""
    out = np.empty((len(generators), words), dtype=np.uint64)
    for k, g in enumerate(generators):
        bits = g.bit_generator
        if bits.state["bit_generator"] != "PCG64" or bits.state["has_uint32"]:
            raise ValueError("draw streams replay fresh PCG64 generators only")
        out[k] = bits.random_raw(words)
    state = np.zeros((len(generators), 4), dtype=np.uint64)
    state[:, STREAM_LEN] = words
    return Draws(out, state)


def refill(draws: Draws, k: int, generator: np.random.Generator, more: int) -> Draws:
    """The streams with stream ``k``'s unread words kept and ``more`` fresh ones from
    ``generator`` appended (its cursor, updated in place, reset to the first unread word; other
    streams unchanged)."""
    words, state = draws
    pos, end = int(state[k, STREAM_POS]), int(state[k, STREAM_LEN])
    rest = words[k, pos:end]
    fresh = generator.bit_generator.random_raw(more)
    width = max(words.shape[1], rest.size + more)
    out = np.zeros((words.shape[0], width), dtype=np.uint64)
    out[:, : words.shape[1]] = words
    out[k, :] = 0
    out[k, : rest.size] = rest
    out[k, rest.size : rest.size + more] = fresh
    state[k, STREAM_POS] = 0
    state[k, STREAM_LEN] = rest.size + more
    return Draws(out, state)


def exhausted(draws: Draws) -> bool:
    """Whether any stream ran out (its cursor is past its words)."""
    return bool((draws.state[:, STREAM_POS] > draws.state[:, STREAM_LEN]).any())


@njit
def _next_word(draws: Draws, k: int) -> tuple[bool, np.uint64]:
    words, state = draws.words, draws.state
    pos = state[k, STREAM_POS]
    if pos >= state[k, STREAM_LEN]:
        state[k, STREAM_POS] = state[k, STREAM_LEN] + np.uint64(1)  # mark the stream exhausted
        return False, np.uint64(0)
    state[k, STREAM_POS] = pos + np.uint64(1)
    return True, words[k, pos]


@njit
def next_double(draws: Draws, k: int) -> float:
    """``Generator.random()`` of stream ``k`` (``-1.0`` when the stream ran out)."""
    ok, w = _next_word(draws, k)
    if not ok:
        return -1.0
    return float(w >> np.uint64(11)) * _TWO_TO_MINUS_53


@njit
def _next_uint32(draws: Draws, k: int) -> tuple[bool, np.uint64]:
    state = draws.state
    if state[k, STREAM_HAS32]:
        state[k, STREAM_HAS32] = np.uint64(0)
        return True, state[k, STREAM_U32]
    ok, w = _next_word(draws, k)
    if not ok:
        return False, np.uint64(0)
    state[k, STREAM_HAS32] = np.uint64(1)
    state[k, STREAM_U32] = w >> np.uint64(32)
    return True, w & _LOW32


@njit
def next_integer(draws: Draws, k: int, low: int, high: int) -> int:
    """``Generator.integers(low, high)`` (high exclusive, ``high - low`` ≤ 2³²) of stream ``k``;
    ``-1`` when the stream ran out."""
    rng = np.uint64(high - low - 1)
    if rng == np.uint64(0):
        return low
    rng_excl = rng + np.uint64(1)
    ok, u = _next_uint32(draws, k)
    if not ok:
        return -1
    m = u * rng_excl
    leftover = m & _LOW32
    if leftover < rng_excl:
        threshold = (_LOW32 - rng) % rng_excl
        while leftover < threshold:
            ok, u = _next_uint32(draws, k)
            if not ok:
                return -1
            m = u * rng_excl
            leftover = m & _LOW32
    return low + int(m >> np.uint64(32))


@njit
def next_index(draws: Draws, k: int, n: int) -> int:
    """``Generator.integers(n)``: an index 0 … n−1 (``-1`` when the stream ran out)."""
    return next_integer(draws, k, 0, n)


class Streams:
    """Draw streams over live generators, topped up as they are used (for decision-makers called
    step by step from Python; a compiled trial draws its words up front instead).

    Every word a stream consumes comes from its generator in order, so a generator used only
    through its stream yields the numbers it would have yielded to direct calls.
    """

    def __init__(self, generators: list[np.random.Generator], *, words: int = 256) -> None:
        self.generators = list(generators)
        self._chunk = words
        self.draws = new_streams(self.generators, words)

    def ensure(self, minimum: int = 64) -> None:
        """Top up every stream with fewer than ``minimum`` unread words."""
        for k, g in enumerate(self.generators):
            state = self.draws.state
            if int(state[k, STREAM_LEN]) - int(state[k, STREAM_POS]) < minimum:
                self.draws = refill(self.draws, k, g, max(self._chunk, minimum))
