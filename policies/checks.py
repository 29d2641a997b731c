"""Check that a decision-maker honours its interface, in the spirit of Gymnasium's ``check_env``.

:func:`check_policy` drives a decision-maker through a sequence of observations twice from the
same seed and checks what a world relies on: the methods of its interface
(:mod:`policies.interfaces`), every answer well formed (an action the world knows, a task name, a
consistent arbitration record, a shared memory of the right shape), and determinism — the same
seed after :meth:`reset` gives the same decisions, so ``reset`` forgets the previous trial and the
decision-maker draws only from the generator it was given.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from msgspec.structs import astuple

from .actions import Action
from .decision import Arbitration, Decision
from .errors import PolicyCheckError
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


def _foraging_run(policy: Any, observations: Sequence[object], seed: int) -> list[Decision]:
    try:
        policy.reset(rng=np.random.default_rng(seed))
    except TypeError as exc:
        raise _fail(policy, f"reset(*, rng) failed: {exc}") from None
    return [_check_decision(policy, t, policy.act(obs), _N_ACTIONS) for t, obs in enumerate(observations)]


def _traffic_run(controller: Any, readings: Sequence[int]) -> list[int]:
    controller.reset()
    actions = []
    for t, reading in enumerate(readings):
        if not 0 <= reading <= 8:
            raise ValueError(f"sensor readings are 0..8, got {reading}")
        action = controller.act()
        if isinstance(action, bool) or not isinstance(action, int | np.integer) or action not in (0, 1):
            raise _fail(controller, f"step {t}: act() returned {action!r}, expected the light 0 or 1")
        controller.observe(int(action), reading)
        actions.append(int(action))
    return actions


def check_policy(policy: object, observations: Sequence[Any], *, seed: int = 0) -> int:
    """Check ``policy`` on ``observations``; return the number of steps checked.

    A decision-maker with an ``observe`` method is checked as a traffic controller
    (:class:`~policies.interfaces.TrafficController`; ``observations`` are sensor readings 0..8),
    any other as a foraging policy (:class:`~policies.interfaces.ForagingPolicy`; ``observations``
    are what its world hands it, e.g. collected from a trial).

    Raises:
        PolicyCheckError: naming the decision-maker, the step and what is wrong.
    """
    if not observations:
        raise ValueError("check_policy needs at least one observation")
    if callable(getattr(policy, "observe", None)):
        _check_methods(policy, ("reset", "act", "observe"))
        first_actions = _traffic_run(policy, observations)
        if _traffic_run(policy, observations) != first_actions:
            raise _fail(policy, "not deterministic: the same readings after reset() gave other actions")
        return len(observations)
    _check_methods(policy, ("reset", "act"))
    first = _foraging_run(policy, observations, seed)
    again = _foraging_run(policy, observations, seed)
    for t, (a, b) in enumerate(zip(first, again, strict=True)):
        if a != b:
            raise _fail(
                policy,
                f"not deterministic: after reset(rng) with seed {seed} step {t} decided {b}, the first run {a} "
                "(reset must forget the last trial and draw only from rng)",
            )
    _foraging_run(policy, observations, seed + 1)
    return len(observations)
