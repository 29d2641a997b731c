"""Cassandra's ``.pomdp`` text format and pomdp-solve's ``.alpha`` files, read and written.

So models and policies move between Groundhog and other POMDP tools (pomdp-solve, SARSOP,
SolvePOMDP, pomdp-py). The subset read is the one those tools write and the format's examples
use: the preamble (``discount``, ``values: reward|cost``, ``states``/``actions``/``observations`` as
a count or names, ``start:`` as a vector, a state or ``uniform``, ``start include:`` /
``start exclude:`` with state names or indices — uniform over the listed states, or over the
others), and ``T``/``O``/``R`` entries in their element, row and matrix forms,
``identity``/``uniform`` matrices, names or 0-based indices, and the ``*`` wildcard; a later
entry overrides an earlier one. Rewards R(s, a, s', o) are reduced to the expected R(s, a) the
solvers use. Rows of T and O must sum to 1 within 1e-5 (as pomdp-solve and SARSOP require) unless
``allow_unnormalized``.

``.alpha`` files hold, per vector, a line with its action index and a line with its |S| values.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from policies import ModelError
from policies.pomdp import POMDP, AlphaVectorPolicy

from ..errors import ConfigError

__all__ = ["dumps_pomdp", "read_alpha", "read_pomdp", "write_alpha", "write_pomdp"]

_TOKEN = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?(?![\w.-])|[A-Za-z_][\w.+-]*|\*|:|\S")
_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?$")
_KEYWORDS = {"discount", "values", "states", "actions", "observations", "start", "T", "O", "R"}


def _number(x: float) -> str:
    s = np.format_float_positional(float(x), unique=True, trim="-")
    return s + ".0" if "." not in s else s


class _Tokens:
    def __init__(self, path: Path, text: str) -> None:
        self.path = path
        self.items: list[tuple[str, int]] = []
        for lineno, line in enumerate(text.splitlines(), start=1):
            line = line.split("#", 1)[0]
            self.items.extend((tok, lineno) for tok in _TOKEN.findall(line))
        self.i = 0

    def fail(self, detail: str) -> ConfigError:
        line = self.items[min(self.i, len(self.items) - 1)][1] if self.items else 0
        return ConfigError(self.path, f"line {line}: {detail}")

    def peek(self, k: int = 0) -> str | None:
        j = self.i + k
        return self.items[j][0] if j < len(self.items) else None

    def next(self) -> str:
        if self.i >= len(self.items):
            raise self.fail("unexpected end of file")
        tok = self.items[self.i][0]
        self.i += 1
        return tok

    def expect(self, tok: str) -> None:
        got = self.next()
        if got != tok:
            raise self.fail(f"expected {tok!r}, found {got!r}")

    def at_statement(self) -> bool:
        """At ``keyword :`` — or at ``start include :`` / ``start exclude :``."""
        if self.peek() == "start" and self.peek(1) in ("include", "exclude"):
            return self.peek(2) == ":"
        return self.peek() in _KEYWORDS and self.peek(1) == ":"

    def numbers(self, n: int) -> np.ndarray:
        out = []
        for _ in range(n):
            tok = self.next()
            if not _NUMBER.match(tok):
                raise self.fail(f"expected a number, found {tok!r}")
            out.append(float(tok))
        return np.array(out)


#: The largest model the reader accepts: per dimension, and of its dense tables T and O together —
#: |A|·|S|·(|S| + |Z|) numbers, what reading, checking and solving touch (the largest standard
#: file, TagAvoid, needs 30 MB) — and of a reward table over action × state × next state ×
#: observation, when a file makes one.
MAX_SIZE = 100_000
MAX_TABLE_BYTES = 256 << 20


def _names(tokens: _Tokens, what: str) -> list[str]:
    first = tokens.next()
    if _NUMBER.match(first) and "." not in first:
        count = int(first)
        if count < 1:
            raise tokens.fail(f"{what}: {count}, but a model needs at least one")
        if count > MAX_SIZE:
            raise tokens.fail(f"{what}: {count:,} is beyond the reader's limit of {MAX_SIZE:,}")
        return [str(i) for i in range(count)]
    names = [first]
    while tokens.peek() is not None and not tokens.at_statement():
        names.append(tokens.next())
    if len(set(names)) != len(names):
        raise tokens.fail(f"{what} names repeat")
    return names


def _index(tokens: _Tokens, names: list[str], what: str) -> list[int]:
    tok = tokens.next()
    if tok == "*":
        return list(range(len(names)))
    if tok.isdigit():
        k = int(tok)
        if k >= len(names):
            raise tokens.fail(f"{what} index {k} is out of range (there are {len(names)})")
        return [k]
    if tok not in names:
        raise tokens.fail(f"unknown {what} {tok!r}")
    return [names.index(tok)]


@dataclass
class _Parsed:
    """What the statements read so far declare."""

    discount: float | None = None
    sign: float = 1.0
    states: list[str] | None = None
    actions: list[str] | None = None
    observations: list[str] | None = None
    start: tuple[str, object] | None = None
    T: np.ndarray | None = None
    O: np.ndarray | None = None
    R: _Rewards | None = None


def _start_statement(tokens: _Tokens, key: str, parsed: _Parsed) -> None:
    """``start:`` (uniform, a state name or a belief vector), ``start include:`` / ``exclude:``."""
    states = parsed.states
    if key in ("start include", "start exclude"):
        if states is None:
            raise tokens.fail(f"{key}: comes before states:")
        listed: list[int] = []
        while tokens.peek() is not None and not tokens.at_statement():
            listed += _index(tokens, states, "state")
        if not listed:
            raise tokens.fail(f"{key}: names no state")
        parsed.start = (key.split()[1], listed)
    elif tokens.peek() == "uniform":
        tokens.next()
        parsed.start = ("uniform", None)
    elif states is not None and tokens.peek() in states and tokens.peek(1) in (None, *_KEYWORDS):
        parsed.start = ("state", tokens.next())
    else:
        if states is None:
            raise tokens.fail("start: comes before states:")
        parsed.start = ("vector", tokens.numbers(len(states)))


def _table_entry(tokens: _Tokens, key: str, parsed: _Parsed) -> None:
    """A ``T:``, ``O:`` or ``R:`` entry (the dense tables are made at the first one)."""
    states, actions, observations = parsed.states, parsed.actions, parsed.observations
    if states is None or actions is None or observations is None:
        raise tokens.fail(f"{key}: comes before states:, actions: and observations:")
    S, A, Z = len(states), len(actions), len(observations)
    if parsed.T is None:
        if A * S * (S + Z) * 8 > MAX_TABLE_BYTES:
            raise tokens.fail(
                f"{S:,} states, {A:,} actions and {Z:,} observations need "
                f"{A * S * (S + Z) * 8 / 2**20:,.0f} MB of dense tables, beyond the reader's "
                f"limit of {MAX_TABLE_BYTES >> 20} MB"
            )
        parsed.T, parsed.O, parsed.R = np.zeros((A, S, S)), np.zeros((A, S, Z)), _Rewards(A, S, Z)
    assert parsed.O is not None and parsed.R is not None
    if key == "T":
        _entry_T(tokens, parsed.T, actions, states)
    elif key == "O":
        _entry_O(tokens, parsed.O, actions, states, observations)
    else:
        try:
            _entry_R(tokens, parsed.R, actions, states, observations, parsed.sign)
        except MemoryError:
            raise tokens.fail(
                f"rewards that depend on the next state or observation need "
                f"{A * S * S * Z * 8 / 2**20:,.0f} MB as a dense table, beyond the reader's "
                f"limit of {MAX_TABLE_BYTES >> 20} MB"
            ) from None


def _statement(tokens: _Tokens, parsed: _Parsed) -> None:
    """The next statement of the file."""
    if not tokens.at_statement():
        raise tokens.fail(f"expected a statement (discount:, states:, T:, …), found {tokens.peek()!r}")
    key = tokens.next()
    if key == "start" and tokens.peek() in ("include", "exclude"):
        key = f"start {tokens.next()}"
    tokens.expect(":")
    if key == "discount":
        parsed.discount = float(tokens.numbers(1)[0])
    elif key == "values":
        v = tokens.next()
        if v not in ("reward", "cost"):
            raise tokens.fail(f"values must be reward or cost, found {v!r}")
        parsed.sign = 1.0 if v == "reward" else -1.0
    elif key == "states":
        parsed.states = _names(tokens, key)
    elif key == "actions":
        parsed.actions = _names(tokens, key)
    elif key == "observations":
        parsed.observations = _names(tokens, key)
    elif key.startswith("start"):
        _start_statement(tokens, key, parsed)
    else:
        _table_entry(tokens, key, parsed)


def _start_belief(path: Path, start: tuple[str, object] | None, states: list[str]) -> np.ndarray | None:
    """The start belief a ``start`` statement declares (None: none declared)."""
    if start is None:
        return None
    kind, value = start
    if kind == "uniform":
        return np.full(len(states), 1.0 / len(states))
    if kind == "state":
        return np.eye(len(states))[states.index(str(value))]
    if kind in ("include", "exclude"):
        chosen = np.zeros(len(states), dtype=bool)
        chosen[list(value)] = True  # type: ignore[call-overload]
        if kind == "exclude":
            chosen = ~chosen
        if not chosen.any():
            raise ConfigError(path, "start exclude: excludes every state")
        return chosen / chosen.sum()
    return np.asarray(value)


def read_pomdp(path: Path, *, allow_unnormalized: bool = False) -> POMDP:
    """Read a Cassandra ``.pomdp`` file.

    Raises:
        ConfigError: naming the file and line of a syntax error, an unknown name, or a row of T or
            O that does not sum to 1.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(path, f"cannot read: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(path, f"not UTF-8 text (byte {exc.start}): not a .pomdp file") from None
    tokens = _Tokens(path, text)
    parsed = _Parsed()
    while tokens.peek() is not None:
        _statement(tokens, parsed)
    discount, states, actions, observations, T = (
        parsed.discount,
        parsed.states,
        parsed.actions,
        parsed.observations,
        parsed.T,
    )
    if discount is None or states is None or actions is None or observations is None or T is None:
        raise ConfigError(path, "the file needs discount:, states:, actions:, observations: and T/O/R entries")
    assert parsed.O is not None and parsed.R is not None
    R = parsed.R.expected(T, parsed.O)  # expected reward of (s, a)
    start = _start_belief(path, parsed.start, states)
    try:
        return POMDP.from_arrays(
            T,
            parsed.O,
            R,
            discount,
            states=states,
            actions=actions,
            observations=observations,
            start=start,
            atol=1e-5,
            allow_unnormalized=allow_unnormalized,
        )
    except ModelError as exc:
        raise ConfigError(path, str(exc)) from None


def _entry_T(tokens: _Tokens, T: np.ndarray, actions: list[str], states: list[str]) -> None:
    a = _index(tokens, actions, "action")
    S = len(states)
    if tokens.peek() != ":":
        word = tokens.peek()
        if word == "identity":
            tokens.next()
            T[a] = np.eye(S)
        elif word == "uniform":
            tokens.next()
            T[a] = 1.0 / S
        else:
            T[a] = tokens.numbers(S * S).reshape(S, S)
        return
    tokens.expect(":")
    s = _index(tokens, states, "state")
    if tokens.peek() != ":":
        if tokens.peek() == "uniform":
            tokens.next()
            row = np.full(S, 1.0 / S)
        else:
            row = tokens.numbers(S)
        for ai in a:
            T[ai, s] = row
        return
    tokens.expect(":")
    s2 = _index(tokens, states, "state")
    p = tokens.numbers(1)[0]
    for ai in a:
        for si in s:
            T[ai, si, s2] = p


def _entry_O(tokens: _Tokens, O: np.ndarray, actions: list[str], states: list[str], observations: list[str]) -> None:
    a = _index(tokens, actions, "action")
    S, Z = len(states), len(observations)
    if tokens.peek() != ":":
        if tokens.peek() == "uniform":
            tokens.next()
            O[a] = 1.0 / Z
        else:
            O[a] = tokens.numbers(S * Z).reshape(S, Z)
        return
    tokens.expect(":")
    s2 = _index(tokens, states, "state")
    if tokens.peek() != ":":
        if tokens.peek() == "uniform":
            tokens.next()
            row = np.full(Z, 1.0 / Z)
        else:
            row = tokens.numbers(Z)
        for ai in a:
            O[ai, s2] = row
        return
    tokens.expect(":")
    o = _index(tokens, observations, "observation")
    p = tokens.numbers(1)[0]
    for ai in a:
        for si in s2:
            O[ai, si, o] = p


class _Rewards:
    """R(s, a, s', o) as the file gives it, held as R(a, s) while every entry so far covers every
    next state and observation (``R: a : s : * : * v`` — most files), and as the dense
    (A, S, S, Z) table only from the first entry that does not (bounded by ``MAX_TABLE_BYTES``).
    Later entries override earlier ones in both forms."""

    def __init__(self, A: int, S: int, Z: int) -> None:
        self.shape = (A, S, S, Z)
        self.flat: np.ndarray | None = np.zeros((A, S))
        self.dense: np.ndarray | None = None

    def set(self, a: list[int], s: list[int], s2: list[int] | None, o: list[int] | None, value: Any) -> None:
        """R[a, s, s2, o] = value (``None``: every next state / observation)."""
        _A, S, _S, Z = self.shape
        covers = (s2 is None or len(s2) == S) and (o is None or len(o) == Z) and np.ndim(value) == 0
        if self.flat is not None and covers:
            self.flat[np.ix_(a, s)] = value
            return
        if self.dense is None:
            if int(np.prod(self.shape)) * 8 > MAX_TABLE_BYTES:
                raise MemoryError
            assert self.flat is not None
            self.dense = np.broadcast_to(self.flat[:, :, None, None], self.shape).copy()
            self.flat = None
        target = self.dense
        for ai in a:
            for si in s:
                if s2 is None:
                    target[ai, si] = value
                elif o is None:
                    for s2i in s2:
                        target[ai, si, s2i] = value
                else:
                    for s2i in s2:
                        target[ai, si, s2i, o] = value

    def expected(self, T: np.ndarray, O: np.ndarray) -> np.ndarray:
        """Σ_{s', o} T(s' | s, a) O(o | s', a) R(s, a, s', o), per (a, s)."""
        if self.flat is not None:  # constant over (s', o): times the mass of T·O (1 for stochastic rows)
            return self.flat * np.einsum("ast,at->as", T, O.sum(axis=2))
        assert self.dense is not None
        return np.einsum("ast,ast->as", T, np.einsum("atz,astz->ast", O, self.dense))


def _entry_R(
    tokens: _Tokens, R4: _Rewards, actions: list[str], states: list[str], observations: list[str], sign: float
) -> None:
    a = _index(tokens, actions, "action")
    S, Z = len(states), len(observations)
    tokens.expect(":")
    s = _index(tokens, states, "state")
    if tokens.peek() != ":":
        m = tokens.numbers(S * Z).reshape(S, Z) * sign
        R4.set(a, s, None, None, m)
        return
    tokens.expect(":")
    s2 = _index(tokens, states, "state")
    if tokens.peek() != ":":
        row = tokens.numbers(Z) * sign
        R4.set(a, s, s2, None, row)
        return
    tokens.expect(":")
    o = _index(tokens, observations, "observation")
    v = tokens.numbers(1)[0] * sign
    R4.set(a, s, s2, o, v)


def dumps_pomdp(model: POMDP, *, comment: str = "") -> str:
    """The model as ``.pomdp`` text: names, matrix forms, R(s, a) as ``R: a : s : * : *`` lines."""
    lines = [f"# {line}" for line in comment.splitlines()]
    lines += [
        f"discount: {_number(model.discount)}",
        "values: reward",
        "states: " + " ".join(model.states),
        "actions: " + " ".join(model.actions),
        "observations: " + " ".join(model.observations),
    ]
    if model.start is not None:
        lines.append("start: " + " ".join(_number(x) for x in model.start))
    lines.append("")
    for a, name in enumerate(model.actions):
        lines.append(f"T: {name}")
        lines += [" ".join(_number(x) for x in row) for row in model.T[a]]
        lines.append("")
    for a, name in enumerate(model.actions):
        lines.append(f"O: {name}")
        lines += [" ".join(_number(x) for x in row) for row in model.O[a]]
        lines.append("")
    for a, name in enumerate(model.actions):
        for s, state in enumerate(model.states):
            lines.append(f"R: {name} : {state} : * : * {_number(model.R[a, s])}")
    return "\n".join(lines) + "\n"


def write_pomdp(model: POMDP, path: Path, *, comment: str = "") -> Path:
    path = Path(path)
    path.write_text(dumps_pomdp(model, comment=comment))
    return path


def write_alpha(policy: AlphaVectorPolicy, path: Path) -> Path:
    """pomdp-solve's ``.alpha`` layout: action index line, values line, blank line."""
    path = Path(path)
    out = []
    for a, v in zip(policy.actions.tolist(), policy.vectors, strict=True):
        out += [str(a), " ".join(_number(x) for x in v), ""]
    path.write_text("\n".join(out))
    return path


def read_alpha(path: Path, n_states: int, n_actions: int | None = None) -> AlphaVectorPolicy:
    """Read an ``.alpha`` file of vectors over ``n_states`` states (and, given ``n_actions``, with
    every action one of the model's).

    Raises:
        ConfigError: a malformed file (naming the vector that is cut, not numeric, not finite, or
            whose action the model does not have).
    """
    path = Path(path)
    try:
        words = path.read_text().split()
    except OSError as exc:
        raise ConfigError(path, f"cannot read: {exc.strerror}") from None
    step = n_states + 1
    if not words or len(words) % step:
        raise ConfigError(path, f"{len(words)} numbers do not make whole vectors of 1 action + {n_states} values")
    actions, vectors = [], []
    for k in range(0, len(words), step):
        try:
            actions.append(int(words[k]))
            vectors.append([float(x) for x in words[k + 1 : k + step]])
        except ValueError:
            raise ConfigError(path, f"vector {k // step}: not a number") from None
        if not np.isfinite(vectors[-1]).all():
            raise ConfigError(path, f"vector {k // step}: a value that is not finite")
        if actions[-1] < 0 or (n_actions is not None and actions[-1] >= n_actions):
            allowed = f"0–{n_actions - 1}" if n_actions is not None else "≥ 0"
            raise ConfigError(path, f"vector {k // step}: action {actions[-1]}, but the model's actions are {allowed}")
    return AlphaVectorPolicy(np.array(vectors), np.array(actions))
