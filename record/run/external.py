"""Decision-makers Groundhog does not ship, in the same trials as its own.

A study arm declares one with ``policy = {kind = "external", name = "..."}``; the code is given by
whoever runs the study — ``groundhog record STUDY --policy ARM=module:factory`` or
``record_study(study, policies={"ARM": factory})`` — never by the study file or a dataset. A
*factory* is called once per process and arm as ``factory(observation_space, action_space, seed)``
(Gymnasium spaces, the study's root seed) and returns an *agent*:

* ``agent.act(observation) -> action`` — the observation of the world's Gymnasium environment
  (``groundhog/Forage-v0``, ``groundhog/TrafficSignal-v0``: the same spaces and values);
* optionally ``agent.reset(*, rng)`` — called at the start of every trial with the agent's own
  random stream (``SeedSequence(seed, spawn_key=(arm, trial, 1))``): an agent that draws only from
  it makes the same trial in any process, so 2 workers record the bytes 1 does.

An agent that keeps learning across trials makes each trial depend on the trials its process ran
before: train it inside the factory, or in a loop of your own around the environment.

The spaces and the observations are defined here once; the environments in :mod:`envs` use them.
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Callable, Mapping, Sequence
from typing import Any, NamedTuple, Protocol

import numpy as np

from policies import Decision, FullMapObservation
from policies.errors import parameter

from ..config.arms import Arm, Study
from ..config.maps import GridMap
from ..config.scenario import ExternalPolicy, FullMapScenario
from ..errors import RecordError

__all__ = [
    "ExternalAgent",
    "ExternalCode",
    "ExternalController",
    "ExternalRobot",
    "Factory",
    "FoodBits",
    "code_for",
    "external_arms",
    "fullmap_spaces",
    "load_factory",
    "resolve_policies",
    "traffic_spaces",
]

#: What names an external decision-maker's code: ``package.module:factory`` (dots allowed after the colon).
_SPEC = re.compile(r"[A-Za-z_][\w]*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*(\.[A-Za-z_]\w*)*")


class ExternalAgent(Protocol):
    """What a factory returns (see the module); ``reset(*, rng)`` is optional."""

    def act(self, observation: Any) -> Any: ...


#: ``factory(observation_space, action_space, seed) -> agent``.
Factory = Callable[[Any, Any, int], ExternalAgent]


class ExternalCode(NamedTuple):
    """An external arm's factory and the seed it is called with (the study's root seed)."""

    factory: Factory
    seed: int


def load_factory(spec: str | Factory) -> Factory:
    """The factory ``spec`` names (``module:attr``), imported now; a callable is returned as it is.

    Raises:
        RecordError: a malformed name, a module that cannot be imported, a missing attribute.
    """
    if callable(spec):
        return spec
    if not isinstance(spec, str) or not _SPEC.fullmatch(spec):
        raise RecordError(f"an external decision-maker is named module:factory (e.g. mypkg.agents:make), got {spec!r}")
    module_name, _, attr = spec.partition(":")
    try:
        target: Any = importlib.import_module(module_name)
    except ImportError as exc:
        raise RecordError(f"cannot import {module_name!r} for the decision-maker {spec}: {exc}") from None
    for part in attr.split("."):
        try:
            target = getattr(target, part)
        except AttributeError:
            raise RecordError(f"{module_name!r} has no {attr!r} (the decision-maker {spec})") from None
    if not callable(target):
        raise RecordError(f"{spec} is not callable: a factory(observation_space, action_space, seed) is")
    return target


def external_arms(study: Study, arms: Sequence[Arm] | None = None) -> list[Arm]:
    """The arms (of ``arms``, default all) that declare an external decision-maker."""
    return [
        a
        for a in (arms if arms is not None else study.arms)
        if isinstance(getattr(a.scenario, "policy", None), ExternalPolicy)
    ]


def resolve_policies(
    study: Study, arms: Sequence[Arm], policies: Mapping[str, str | Factory] | None
) -> dict[str, str | Factory]:
    """Arm name → the code of its external decision-maker, for every external arm of ``arms``.

    ``policies`` is keyed by arm name, group name or the decision-maker's declared ``name``
    (an arm's own name wins, then its group, then the declared name).

    Raises:
        RecordError: an external arm without code, or a key that names no external arm.
    """
    given = dict(policies or {})
    out: dict[str, str | Factory] = {}
    for arm in external_arms(study, arms):
        spec = arm.scenario.policy  # type: ignore[union-attr]
        assert isinstance(spec, ExternalPolicy)
        key = next((k for k in _keys(arm) if k in given), None)
        if key is not None:
            out[arm.name] = given[key]
        else:
            raise RecordError(
                f"arm {arm.name} declares the external decision-maker {spec.name!r}: name its code in "
                f"{parameter('policies')} ({arm.group}=module:factory)"
            )
    known = {key for a in external_arms(study) for key in _keys(a)}
    unknown = sorted(set(given) - known)
    if unknown:
        raise RecordError(
            f"{unknown[0]!r} names no arm, group or decision-maker of study {study.name} that is external"
        )
    return out


def _keys(arm: Arm) -> tuple[str, str, str]:
    """What may name an external arm's code, first match wins: the arm, its group, its declared name."""
    spec = arm.scenario.policy  # type: ignore[union-attr]
    assert isinstance(spec, ExternalPolicy)
    return arm.name, arm.group, spec.name


def code_for(arm: Arm, policies: Mapping[str, str | Factory]) -> str | Factory | None:
    """The code ``policies`` gives ``arm`` (by arm, group or declared name), if any."""
    return next((policies[k] for k in _keys(arm) if k in policies), None)


class FoodBits:
    """The ``food`` observation of every food mask of a map: one bit per food (the map's food order)."""

    def __init__(self, n_food: int) -> None:
        self.n = n_food
        masks = np.arange(1 << min(n_food, 12), dtype=np.int64)[:, None]
        self._table = ((masks >> np.arange(n_food)) & 1).astype(np.int8)

    def __call__(self, mask: int) -> np.ndarray:
        if mask < len(self._table):
            return self._table[mask].copy()  # a fresh array every call
        return np.array([(mask >> k) & 1 for k in range(self.n)], dtype=np.int8)


def fullmap_spaces(grid: GridMap, sc: FullMapScenario) -> tuple[Any, Any]:
    """The observation and action spaces of the full-map world (``groundhog/Forage-v0``)."""
    from gymnasium import spaces

    observation = spaces.Dict(
        {
            "x": spaces.Discrete(grid.width),
            "y": spaces.Discrete(grid.height),
            "has_food": spaces.Discrete(2),
            "battery": spaces.Discrete(sc.battery_size),
            "food": spaces.MultiBinary(len(grid.food)),
        }
    )
    return observation, spaces.Discrete(11)


def fullmap_observation(obs: FullMapObservation, food: FoodBits) -> dict[str, Any]:
    """A full-map robot's observation as ``groundhog/Forage-v0`` gives it."""
    return {
        "x": np.int64(obs.x),
        "y": np.int64(obs.y),
        "has_food": np.int64(obs.has_food),
        "battery": np.int64(obs.battery),
        "food": food(obs.food_mask),
    }


def traffic_spaces() -> tuple[Any, Any]:
    """The observation (the two sensor levels) and action spaces of ``groundhog/TrafficSignal-v0``."""
    from gymnasium import spaces

    return spaces.MultiDiscrete([3, 3]), spaces.Discrete(2)


def _action(arm: str, action: Any, n: int) -> int:
    if isinstance(action, bool) or not isinstance(action, int | np.integer) or not 0 <= action < n:
        raise RecordError(f"the decision-maker of arm {arm} answered {action!r}, not an action of Discrete({n})")
    return int(action)


def _reset(agent: Any, rng: np.random.Generator) -> None:
    reset = getattr(agent, "reset", None)
    if reset is not None:
        reset(rng=rng)


class ExternalRobot:
    """An external agent as a full-map robot's decision-maker (:class:`policies.ForagingPolicy`)."""

    def __init__(self, arm: Arm, code: ExternalCode) -> None:
        grid, sc = arm.grid, arm.scenario
        assert grid is not None and isinstance(sc, FullMapScenario)
        self.arm = arm.name
        self.agent = code.factory(*fullmap_spaces(grid, sc), code.seed)
        self._food = FoodBits(len(grid.food))

    def reset(self, *, rng: np.random.Generator) -> None:
        _reset(self.agent, rng)

    def act(self, obs: FullMapObservation) -> Decision:
        return Decision(_action(self.arm, self.agent.act(fullmap_observation(obs, self._food)), 11))


class ExternalController:
    """An external agent as the traffic world's signal controller (:class:`policies.TrafficController`):
    it acts on the last sensor reading (``[0, 0]`` before the first, as the environment's ``reset``)."""

    def __init__(self, arm: Arm, code: ExternalCode) -> None:
        self.arm = arm.name
        self.agent = code.factory(*traffic_spaces(), code.seed)
        self._reading = np.zeros(2, dtype=np.int64)
        self._rng: np.random.Generator | None = None

    def start(self, rng: np.random.Generator) -> None:
        """Begin a trial with the agent's random stream."""
        self._reading = np.zeros(2, dtype=np.int64)
        _reset(self.agent, rng)

    def reset(self) -> None:
        self._reading = np.zeros(2, dtype=np.int64)

    def act(self) -> int:
        return _action(self.arm, self.agent.act(self._reading.copy()), 2)

    def observe(self, action: int, observation: int) -> None:
        self._reading = np.array(divmod(observation, 3), dtype=np.int64)
