"""The spaces of a generic Gymnasium episode, described in plain JSON, and the checks on them.

An episode of the ``gymnasium`` world (any Gymnasium environment, :mod:`record.worlds.gym_env`)
carries in its ``gym.json`` attachment the observation and action spaces it was recorded with,
each described as a JSON object — never a pickle, never a class name to import:

* ``{"type": "Discrete", "n": N, "start": S}``
* ``{"type": "Box", "shape": [...], "dtype": "float32", "low": [...], "high": [...]}`` — ``low`` and
  ``high`` flat, one per element, ``null`` for an infinite bound
* ``{"type": "MultiDiscrete", "nvec": [...], "start": [...]}``, ``{"type": "MultiBinary", "shape": [...]}``
* ``{"type": "Dict", "spaces": {"name": ...}}``, ``{"type": "Tuple", "spaces": [...]}``

From a description this module builds the strict JSON Schema of the episode's ``/gym/step``
messages (bounds become ranges) and checks a decoded value against the space exactly — in pure
Python and NumPy, without constructing Gymnasium objects from received data. :func:`describe`
makes a description from a Gymnasium space (at recording time only).
"""

from __future__ import annotations

import math
from typing import Any

import msgspec
import numpy as np

__all__ = [
    "GYM_NOTE",
    "MAX_ELEMENTS",
    "REFINED_SCHEMAS",
    "SpaceError",
    "check_description",
    "check_gym_schema",
    "check_value",
    "describe",
    "encode",
    "gym_note_of",
    "step_schema",
]

#: The most numbers one observation or action may hold, and the deepest nesting of Dict/Tuple.
MAX_ELEMENTS = 1 << 16
MAX_DEPTH = 8
_DTYPES = {"float16", "float32", "float64", "int8", "int16", "int32", "int64", "uint8", "uint16", "uint32", "uint64"}


class SpaceError(ValueError):
    """A space description or a value that is not what it should be (the message says where)."""


def describe(space: Any) -> dict[str, Any]:
    """The JSON description of a Gymnasium space (Box, Discrete, MultiDiscrete, MultiBinary, Dict, Tuple)."""
    from gymnasium import spaces

    if isinstance(space, spaces.Discrete):
        return {"type": "Discrete", "n": int(space.n), "start": int(space.start)}
    if isinstance(space, spaces.Box):
        low, high = space.low.ravel().tolist(), space.high.ravel().tolist()
        return {
            "type": "Box",
            "shape": list(space.shape),
            "dtype": str(space.dtype),
            "low": [None if math.isinf(v) else v for v in low],
            "high": [None if math.isinf(v) else v for v in high],
        }
    if isinstance(space, spaces.MultiDiscrete):
        return {"type": "MultiDiscrete", "nvec": space.nvec.ravel().tolist(), "start": space.start.ravel().tolist()}
    if isinstance(space, spaces.MultiBinary):
        return {"type": "MultiBinary", "shape": list(np.atleast_1d(space.n).tolist())}
    if isinstance(space, spaces.Dict):
        return {"type": "Dict", "spaces": {k: describe(s) for k, s in space.spaces.items()}}
    if isinstance(space, spaces.Tuple):
        return {"type": "Tuple", "spaces": [describe(s) for s in space.spaces]}
    raise SpaceError(
        f"a {type(space).__name__} space cannot be recorded: Box, Discrete, MultiDiscrete, MultiBinary, "
        "or Dict/Tuple of them can"
    )


def encode(space: Any, value: Any) -> Any:
    """``value`` of the Gymnasium ``space`` as JSON-able builtins (what ``/gym/step`` stores)."""
    from gymnasium import spaces

    if isinstance(space, spaces.Dict):
        return {k: encode(s, value[k]) for k, s in space.spaces.items()}
    if isinstance(space, spaces.Tuple):
        return [encode(s, v) for s, v in zip(space.spaces, value, strict=True)]
    if isinstance(space, spaces.Discrete):
        return int(value)
    return np.asarray(value).tolist()


def _int(d: dict, key: str, where: str, low: int = 0) -> int:
    v = d.get(key)
    if isinstance(v, bool) or not isinstance(v, int) or v < low:
        raise SpaceError(f"{where}: {key} must be an integer >= {low}, got {v!r}")
    return v


def _shape(d: dict, where: str) -> tuple[int, ...]:
    shape = d.get("shape")
    if (
        not isinstance(shape, list)
        or len(shape) > 8
        or not all(isinstance(n, int) and n >= 0 and not isinstance(n, bool) for n in shape)
    ):
        raise SpaceError(f"{where}: shape must be a list of at most 8 non-negative integers, got {shape!r}")
    if math.prod(shape) > MAX_ELEMENTS:
        raise SpaceError(f"{where}: {math.prod(shape):,} elements, beyond {MAX_ELEMENTS:,}")
    return tuple(shape)


_KEYS = {
    "Discrete": {"type", "n", "start"},
    "Box": {"type", "shape", "dtype", "low", "high"},
    "MultiDiscrete": {"type", "nvec", "start"},
    "MultiBinary": {"type", "shape"},
    "Dict": {"type", "spaces"},
    "Tuple": {"type", "spaces"},
}


def check_description(d: Any, where: str = "space", depth: int = 0) -> int:
    """Check a space description (received data); return how many numbers a value holds.

    Raises:
        SpaceError: naming where in the description it is wrong.
    """
    if depth > MAX_DEPTH:
        raise SpaceError(f"{where}: nested deeper than {MAX_DEPTH}")
    if not isinstance(d, dict):
        raise SpaceError(f"{where}: a space is a JSON object, got {type(d).__name__}")
    kind = d.get("type")
    keys = _KEYS.get(kind) if isinstance(kind, str) else None
    if keys is None:
        raise SpaceError(f"{where}: type {kind!r} is not Box, Discrete, MultiDiscrete, MultiBinary, Dict or Tuple")
    if set(d) != keys:
        raise SpaceError(f"{where}: a {kind} space has the keys {sorted(keys)}, got {sorted(d)}")
    if kind == "Discrete":
        _int(d, "n", where, 1)
        s = d.get("start")
        if isinstance(s, bool) or not isinstance(s, int):
            raise SpaceError(f"{where}: start must be an integer, got {s!r}")
        return 1
    if kind == "Box":
        n = math.prod(_shape(d, where))
        if d["dtype"] not in _DTYPES:
            raise SpaceError(f"{where}: dtype {d['dtype']!r} is not one of {sorted(_DTYPES)}")
        for key in ("low", "high"):
            bound = d[key]
            if not isinstance(bound, list) or len(bound) != n:
                raise SpaceError(f"{where}: {key} must list {n} bounds")
            if not all(
                v is None or (isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v))
                for v in bound
            ):
                raise SpaceError(f"{where}: {key} holds a bound that is neither a finite number nor null")
        return n
    if kind == "MultiDiscrete":
        nvec, start = d["nvec"], d["start"]
        ok = isinstance(nvec, list) and isinstance(start, list) and len(nvec) == len(start) <= MAX_ELEMENTS
        if not ok or not all(isinstance(v, int) and not isinstance(v, bool) and v >= 1 for v in nvec):
            raise SpaceError(f"{where}: nvec must list positive integers, one start each")
        if not all(isinstance(v, int) and not isinstance(v, bool) for v in start):
            raise SpaceError(f"{where}: start must list integers")
        return len(nvec)
    if kind == "MultiBinary":
        return math.prod(_shape(d, where))
    subs = d["spaces"]
    items = (
        list(subs.items())
        if kind == "Dict" and isinstance(subs, dict)
        else list(enumerate(subs))
        if kind == "Tuple" and isinstance(subs, list)
        else None
    )
    if items is None or not items or len(items) > 256:
        raise SpaceError(f"{where}: a {kind} space holds 1 to 256 spaces")
    total = sum(check_description(s, f"{where}.{k}", depth + 1) for k, s in items)
    if total > MAX_ELEMENTS:
        raise SpaceError(f"{where}: {total:,} numbers per value, beyond {MAX_ELEMENTS:,}")
    return total


def _nested(shape: tuple[int, ...], item: dict[str, Any]) -> dict[str, Any]:
    schema = item
    for n in reversed(shape):
        schema = {"type": "array", "items": schema, "minItems": n, "maxItems": n}
    return schema


def _schema(d: dict[str, Any]) -> dict[str, Any]:
    kind = d["type"]
    if kind == "Discrete":
        return {"type": "integer", "minimum": d["start"], "maximum": d["start"] + d["n"] - 1}
    if kind == "Box":
        number = "number" if d["dtype"].startswith("float") else "integer"
        item: dict[str, Any] = {"type": number}
        lows, highs = [v for v in d["low"] if v is not None], [v for v in d["high"] if v is not None]
        if lows and len(lows) == len(d["low"]):
            item["minimum"] = min(lows)
        if highs and len(highs) == len(d["high"]):
            item["maximum"] = max(highs)
        return _nested(tuple(d["shape"]), item)
    if kind == "MultiDiscrete":
        n = len(d["nvec"])
        low, high = (
            min(d["start"], default=0),
            max((s + v - 1 for s, v in zip(d["start"], d["nvec"], strict=True)), default=0),
        )
        return {
            "type": "array",
            "items": {"type": "integer", "minimum": low, "maximum": high},
            "minItems": n,
            "maxItems": n,
        }
    if kind == "MultiBinary":
        return _nested(tuple(d["shape"]), {"type": "integer", "minimum": 0, "maximum": 1})
    if kind == "Dict":
        props = {k: _schema(s) for k, s in d["spaces"].items()}
        return {"type": "object", "properties": props, "required": list(props), "additionalProperties": False}
    subs = [_schema(s) for s in d["spaces"]]
    return {"type": "array", "prefixItems": subs, "items": False, "minItems": len(subs), "maxItems": len(subs)}


def step_schema(observation: dict[str, Any], action: dict[str, Any]) -> bytes:
    """The strict JSON Schema of ``/gym/step`` for these (checked) space descriptions."""
    schema = {
        "title": "groundhog.gym.Step/1",
        "description": "One step of a Gymnasium environment: the observation it began from, the action taken, "
        "the reward, and whether the episode then terminated or was truncated.",
        "type": "object",
        "properties": {
            "step": {"type": "integer", "minimum": 0},
            "observation": _schema(observation),
            "action": _schema(action),
            "reward": {"type": "number"},
            "terminated": {"type": "boolean"},
            "truncated": {"type": "boolean"},
        },
        "required": ["step", "observation", "action", "reward", "terminated", "truncated"],
        "additionalProperties": False,
    }
    return msgspec.json.encode(schema)


def _array(d: dict[str, Any], value: Any, shape: tuple[int, ...], dtype: str, where: str) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=np.float64 if dtype.startswith("float") else object)
    except (ValueError, TypeError):
        raise SpaceError(f"{where}: not an array of shape {list(shape)}") from None
    if a.shape != shape:
        raise SpaceError(f"{where}: shape {list(a.shape)}, expected {list(shape)}")
    if not dtype.startswith("float"):
        flat = a.ravel().tolist()
        if not all(isinstance(v, int) and not isinstance(v, bool) for v in flat):
            raise SpaceError(f"{where}: holds a value that is not an integer")
        a = np.array(flat, dtype=np.float64).reshape(shape) if flat else np.zeros(shape)
    return a


def check_value(d: dict[str, Any], value: Any, where: str) -> None:
    """Check a decoded value against a (checked) space description, exactly as ``space.contains``.

    Raises:
        SpaceError: naming the field and what is wrong.
    """
    kind = d["type"]
    if kind == "Discrete":
        if isinstance(value, bool) or not isinstance(value, int) or not d["start"] <= value < d["start"] + d["n"]:
            raise SpaceError(f"{where}: {value!r} is not in Discrete({d['n']}, start={d['start']})")
        return
    if kind == "Box":
        shape = tuple(d["shape"])
        a = _array(d, value, shape, d["dtype"], where).ravel()
        low = np.array([-np.inf if v is None else v for v in d["low"]], dtype=np.float64)
        high = np.array([np.inf if v is None else v for v in d["high"]], dtype=np.float64)
        bad = np.flatnonzero(~((a >= low) & (a <= high)))
        if bad.size:
            k = int(bad[0])
            raise SpaceError(f"{where}: element {k} = {float(a[k])!r} is outside [{low[k]}, {high[k]}]")
        return
    if kind == "MultiDiscrete":
        n = len(d["nvec"])
        a = _array(d, value, (n,), "int64", where)
        start, nvec = np.array(d["start"], dtype=np.float64), np.array(d["nvec"], dtype=np.float64)
        bad = np.flatnonzero((a < start) | (a >= start + nvec))
        if bad.size:
            raise SpaceError(f"{where}: element {int(bad[0])} = {int(a[bad[0]])} is outside its range")
        return
    if kind == "MultiBinary":
        a = _array(d, value, tuple(d["shape"]), "int8", where)
        if ((a != 0) & (a != 1)).any():
            raise SpaceError(f"{where}: holds a value that is not 0 or 1")
        return
    if kind == "Dict":
        if not isinstance(value, dict) or set(value) != set(d["spaces"]):
            raise SpaceError(f"{where}: expected an object with the keys {sorted(d['spaces'])}")
        for k, s in d["spaces"].items():
            check_value(s, value[k], f"{where}.{k}")
        return
    if not isinstance(value, list) or len(value) != len(d["spaces"]):
        raise SpaceError(f"{where}: expected a list of {len(d['spaces'])} values")
    for k, (s, v) in enumerate(zip(d["spaces"], value, strict=True)):
        check_value(s, v, f"{where}[{k}]")


#: Schemas embedded per episode, refined from the episode's own spaces.
REFINED_SCHEMAS = ("groundhog.gym.Step/1",)
#: The format of the ``gym.json`` attachment.
GYM_NOTE = "groundhog.gym/1"
_NOTE_KEYS = {
    "format",
    "env_id",
    "kwargs",
    "sticky_action",
    "observation_space",
    "action_space",
    "max_episode_steps",
    "versions",
}


def gym_note_of(path: Any, attachments: dict[str, bytes]) -> dict[str, Any]:
    """The episode's ``gym.json``, decoded and checked (received data: its spaces are descriptions,
    never objects to build).

    Raises:
        EpisodeError: no note, not this format, or a space description that is not one.
    """
    from ..errors import EpisodeError

    data = attachments.get("gym.json")
    if data is None:
        raise EpisodeError(path, "attachment 'gym.json' is missing: a Gymnasium episode records its spaces there")
    try:
        note = msgspec.json.decode(data)
    except (msgspec.DecodeError, RecursionError):
        raise EpisodeError(path, "attachment 'gym.json' is not JSON") from None
    if not isinstance(note, dict) or note.get("format") != GYM_NOTE:
        raise EpisodeError(path, f"attachment 'gym.json' is not a {GYM_NOTE!r} note")
    if set(note) != _NOTE_KEYS:
        raise EpisodeError(path, f"attachment 'gym.json' has the keys {sorted(note)}, expected {sorted(_NOTE_KEYS)}")
    for key in ("observation_space", "action_space"):
        try:
            check_description(note[key], key)
        except SpaceError as exc:
            raise EpisodeError(path, f"attachment 'gym.json': {exc}") from None
    return note


def check_gym_schema(path: Any, embedded: bytes, attachments: dict[str, bytes]) -> None:
    """The embedded ``/gym/step`` schema is exactly the one the episode's spaces make."""
    from ..errors import EpisodeError

    note = gym_note_of(path, attachments)
    if embedded != step_schema(note["observation_space"], note["action_space"]):
        raise EpisodeError(
            path,
            "embedded schema 'groundhog.gym.Step/1' is not the one its spaces in gym.json make (a reader "
            "checking messages against it would be misled)",
        )
