"""Check that a decision-maker honours its interface, in the spirit of Gymnasium's ``check_env``.

:func:`check_policy` drives a decision-maker through a sequence of observations from several
seeds and checks what a world relies on: the methods of its interface
(:mod:`policies.interfaces`), the observation type its ``act`` declares, every answer well formed
(an action the world knows, a task name, a consistent arbitration record, a shared memory of the
right shape), and its seeding — the same seed after :meth:`reset` gives the same decisions (so
``reset`` forgets the previous trial), no generator but the one it was given is drawn from, and a
decision-maker that draws from it decides otherwise under some other seed.
"""

from __future__ import annotations

import math
import random
import typing
from collections.abc import Sequence
from typing import Any

import numpy as np
from msgspec.structs import astuple

from .actions import Action
from .decision import Arbitration, Decision
from .errors import PolicyCheckError
from .interfaces import ForagingPolicy, TrafficController
from .swarm.observation import SharedMemory

__all__ = ["check_policy"]

_N_ACTIONS = len(Action)


def _fail(policy: object, detail: str) -> PolicyCheckError:
    return PolicyCheckError(f"{type(policy).__name__}: {detail}")


def _check_methods(policy: object, names: Sequence[str]) -> None:
    for name in names:
        if not callable(getattr(policy, name, None)):
            raise _fail(policy, f"has no method {name}()")


def _check_arbitration(policy: object, step: int, arb: object, action: int) -> None:
    if not isinstance(arb, Arbitration):
        raise _fail(policy, f"step {step}: arbitration is a {type(arb).__name__}, expected Arbitration or None")
    if len(arb.votes) != len(arb.weights) or not arb.votes:
        raise _fail(policy, f"step {step}: {len(arb.votes)} votes but {len(arb.weights)} weights")
    if any(not 0 <= v < _N_ACTIONS for v in arb.votes):
        raise _fail(policy, f"step {step}: votes {arb.votes} hold an action outside 0..{_N_ACTIONS - 1}")
    if any(not (math.isfinite(w) and 0.0 <= w <= 1.0) for w in arb.weights):
        raise _fail(policy, f"step {step}: weights {arb.weights} are not probabilities")
    if abs(sum(arb.weights) - 1.0) > 1e-9:
        raise _fail(policy, f"step {step}: weights sum to {sum(arb.weights)!r}, not 1")
    if arb.chosen != action:
        raise _fail(policy, f"step {step}: arbitration chose {arb.chosen} but the action is {action}")


def _check_decision(policy: object, step: int, decision: object, n_actions: int) -> Decision:
    if not isinstance(decision, Decision):
        raise _fail(policy, f"step {step}: act() returned a {type(decision).__name__}, expected Decision")
    action = decision.action
    if isinstance(action, bool) or not isinstance(action, int | np.integer) or not 0 <= action < n_actions:
        raise _fail(policy, f"step {step}: action {action!r} is not an action 0..{n_actions - 1}")
    if decision.task is not None and not isinstance(decision.task, str):
        raise _fail(policy, f"step {step}: task {decision.task!r} is not a string or None")
    if not isinstance(decision.notes, tuple):
        raise _fail(policy, f"step {step}: notes is a {type(decision.notes).__name__}, expected a tuple")
    if decision.arbitration is not None:
        _check_arbitration(policy, step, decision.arbitration, int(action))
    memory = decision.memory
    if memory is not None and not (
        isinstance(memory, SharedMemory) and all(isinstance(v, int) for v in astuple(memory))
    ):
        raise _fail(policy, f"step {step}: memory {memory!r} is not a SharedMemory of integers")
    return decision


class _OtherRandomness:
    """Notices draws from any generator but the one handed to ``reset``: NumPy's and Python's global
    generators (their states compared) and generators made while the decision-maker runs
    (``numpy.random.default_rng`` watched)."""

    def __init__(self) -> None:
        self.made = 0

    def __enter__(self) -> _OtherRandomness:
        self._numpy = np.random.get_state(legacy=False)
        self._python = random.getstate()
        self._default_rng = np.random.default_rng
        original = self._default_rng

        def watched(*args: Any, **kwargs: Any) -> np.random.Generator:
            self.made += 1
            return original(*args, **kwargs)

        np.random.default_rng = watched
        return self

    def __exit__(self, *exc: object) -> None:
        np.random.default_rng = self._default_rng

    def culprit(self) -> str | None:
        """What other randomness was used, if any."""
        if self.made:
            return "made a generator of its own (numpy.random.default_rng)"
        now = np.random.get_state(legacy=False)
        was = self._numpy
        if not np.array_equal(now["state"]["key"], was["state"]["key"]) or now["state"]["pos"] != was["state"]["pos"]:
            return "drew from NumPy's global generator (numpy.random.*)"
        if random.getstate() != self._python:
            return "drew from Python's global generator (the random module)"
        return None


def _foraging_run(policy: Any, observations: Sequence[object], seed: int) -> tuple[list[Decision], bool]:
    """The decisions from ``seed``, and whether the policy drew from the generator it was given."""
    rng = np.random.Generator(np.random.PCG64(seed))  # default_rng(seed), made without the watched call
    before = rng.bit_generator.state
    try:
        policy.reset(rng=rng)
    except TypeError as exc:
        raise _fail(policy, f"reset(*, rng) failed: {exc}") from None
    decisions = [_check_decision(policy, t, policy.act(obs), _N_ACTIONS) for t, obs in enumerate(observations)]
    return decisions, rng.bit_generator.state != before


def _traffic_run(controller: Any, readings: Sequence[int]) -> list[int]:
    controller.reset()
    actions = []
    for t, reading in enumerate(readings):
        if isinstance(reading, bool) or not isinstance(reading, int | np.integer) or not 0 <= reading <= 8:
            raise ValueError(f"sensor readings are the integers 0..8, got {reading!r}")
        action = controller.act()
        if isinstance(action, bool) or not isinstance(action, int | np.integer) or action not in (0, 1):
            raise _fail(controller, f"step {t}: act() returned {action!r}, expected the light 0 or 1")
        controller.observe(int(action), int(reading))
        actions.append(int(action))
    return actions


def _check_observation_type(policy: object, observations: Sequence[object]) -> None:
    """All observations of one type, and the one ``act`` declares when it declares a class."""
    kinds = {type(o) for o in observations}
    if len(kinds) > 1:
        names = ", ".join(sorted(k.__name__ for k in kinds))
        raise ValueError(f"check_policy needs observations of one type, got {names}")
    try:
        act: Any = type(policy).act  # type: ignore[attr-defined]
        hints = typing.get_type_hints(act)
    except Exception:  # unresolvable annotations: nothing declared that could be checked
        return
    declared = next((v for k, v in hints.items() if k != "return"), None)
    if isinstance(declared, type) and declared is not object and not isinstance(observations[0], declared):
        raise _fail(
            policy,
            f"act() declares observations of type {declared.__name__}, but it is checked on "
            f"{type(observations[0]).__name__} (the world it is checked for hands it those)",
        )


#: How many other seeds the seed check tries before it concludes the seed does not matter.
OTHER_SEEDS = 8


def _check_foraging(policy: object, observations: Sequence[object], seed: int) -> None:
    _check_methods(policy, ("reset", "act"))
    _check_observation_type(policy, observations)
    with _OtherRandomness() as other:
        first, drew = _foraging_run(policy, observations, seed)
        again, _ = _foraging_run(policy, observations, seed)
        others = [_foraging_run(policy, observations, seed + k)[0] for k in range(1, OTHER_SEEDS + 1)]
    culprit = other.culprit()
    if culprit is not None:
        raise _fail(policy, f"{culprit}: a decision-maker draws only from the generator reset(rng) hands it")
    for t, (a, b) in enumerate(zip(first, again, strict=True)):
        if a != b:
            raise _fail(
                policy,
                f"not deterministic: after reset(rng) with seed {seed} step {t} decided {b}, the first run {a} "
                "(reset must forget the last trial and draw only from rng)",
            )
    if drew and all(o == first for o in others):
        raise _fail(
            policy,
            f"ignores its seed: it draws from rng, but {OTHER_SEEDS} other seeds gave the same "
            f"{len(first)} decisions as seed {seed}",
        )


def check_policy(policy: object, observations: Sequence[Any], *, seed: int = 0, interface: type | None = None) -> int:
    """Check ``policy`` on ``observations``; return the number of steps checked.

    ``interface`` is :class:`~policies.interfaces.ForagingPolicy` (``observations`` are what its
    world hands it, e.g. collected from a trial) or :class:`~policies.interfaces.TrafficController`
    (``observations`` are sensor readings 0..8); by default the protocol the decision-maker
    satisfies (a controller has ``observe``). A foraging policy must decide the same from the same
    seed, draw from no generator but the one ``reset`` hands it, and — if it draws from it at all —
    decide differently for some other seed; its ``act`` must accept the observations' type.

    Raises:
        PolicyCheckError: naming the decision-maker, the step and what is wrong.
    """
    if not observations:
        raise ValueError("check_policy needs at least one observation")
    if interface is None:
        interface = TrafficController if isinstance(policy, TrafficController) else ForagingPolicy
    if interface is TrafficController:
        _check_methods(policy, ("reset", "act", "observe"))
        first_actions = _traffic_run(policy, observations)
        if _traffic_run(policy, observations) != first_actions:
            raise _fail(policy, "not deterministic: the same readings after reset() gave other actions")
    elif interface is ForagingPolicy:
        _check_foraging(policy, observations, seed)
    else:
        raise ValueError(f"interface must be ForagingPolicy or TrafficController, got {interface!r}")
    return len(observations)
