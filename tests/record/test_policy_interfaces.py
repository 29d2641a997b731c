"""Every bundled decision-maker honours its interface (``policies.check_policy``), and the check
catches decision-makers that do not."""

from __future__ import annotations

import msgspec
import numpy as np
import pytest

from policies import Decision, ForagingPolicy, PolicyCheckError, TrafficController, check_policy
from policies.swarm import SwarmObservation
from record.config import FullMapScenario, SwarmScenario, TrafficScenario, load_study
from record.config.scenario import policy_name
from record.run import PolicyCache, build_policy, swarm_policies, traffic_controller
from record.worlds import FullMapWorld, SwarmRules, SwarmWorld, TrafficWorld, heading_of
from tests.conftest import STUDIES

STEPS = 60


def _arms():
    seen: set[str] = set()
    kinds: set[tuple[str, str, str]] = set()
    for path in sorted(STUDIES.glob("*.toml")):
        for arm in load_study(path).arms:
            sc = arm.scenario
            if isinstance(sc, TrafficScenario):
                # the same controllers, solved in seconds (the settings of test_traffic.py, whose
                # policies this test's shared cache then already holds)
                quick = (
                    msgspec.structs.replace(sc.policy, beliefs=300, tolerance=1e-4)
                    if hasattr(sc.policy, "beliefs")
                    else sc.policy
                )
                sc = msgspec.structs.replace(sc, c_max=2, policy=quick)
            key = msgspec.toml.encode(msgspec.structs.replace(sc, steps=1)).decode()
            if key not in seen:
                seen.add(key)
                # the quick loop checks the first arm of each kind of decision-maker; the default run all
                policy = getattr(sc, "policy", None)
                kind = (type(sc).__name__, type(policy).__name__, str(getattr(policy, "arbitration", policy_name(sc))))
                marks = [pytest.mark.slow] if kind in kinds else []
                kinds.add(kind)
                yield pytest.param(arm, sc, id=f"{path.stem}:{arm.name}", marks=marks)


def _fullmap(arm, sc: FullMapScenario, cache: PolicyCache) -> tuple[object, list]:
    rng = np.random.default_rng(1)
    world = FullMapWorld(arm.grid, battery_size=sc.battery_size, headings=[sc.heading], rng=rng)
    policy = build_policy(sc.policy, world.knowledge(0), cache, reward_fallthrough=sc.reward_fallthrough)
    policy.reset(rng=np.random.default_rng(2))
    observations = []
    for t in range(STEPS):
        obs = world.observe(0)
        observations.append(obs)
        world.apply(0, policy.act(obs).action, t, [])
    return policy, observations


def _swarm(arm, sc: SwarmScenario) -> list[tuple[object, list]]:
    rng = np.random.default_rng(1)
    personalities = sc.personalities
    rules = SwarmRules(battery_size=sc.battery_size, perception_range=sc.perception_range)
    world = SwarmWorld(
        arm.grid, rules, personalities=personalities, headings=[heading_of(p) for p in personalities], rng=rng
    )
    policies = swarm_policies(sc, arm.grid)
    observed: list[list] = [[] for _ in policies]
    for i, p in enumerate(policies):
        p.reset(rng=np.random.default_rng(10 + i))
    for t in range(STEPS):
        for i, p in enumerate(policies):
            world.begin_turn(i, t, [])
            obs = world.observe(i)
            observed[i].append(obs)
            d = p.act(obs)
            world.apply(i, d.action, t, [])
            world.robots[i].memory = d.memory
        world.end_step()
    return list(zip(policies, observed, strict=True))[:3]


def _traffic(sc: TrafficScenario, cache: PolicyCache) -> tuple[object, list[int]]:
    controller = traffic_controller(sc, cache)
    world = TrafficWorld(sc.true_transition, sc.true_observation, c_max=sc.c_max, rng=np.random.default_rng(1))
    controller.reset()
    readings = []
    for _ in range(STEPS):
        action = controller.act()
        _reward, (ns, ew) = world.step(action)
        readings.append(3 * ns + ew)
        controller.observe(action, 3 * ns + ew)
    return controller, readings


@pytest.fixture(scope="module")
def cache() -> PolicyCache:
    return PolicyCache(None)  # the session's isolated cache (tests/conftest.py), shared with the other tests


@pytest.mark.parametrize(("arm", "scenario"), list(_arms()))
def test_every_bundled_decision_maker_passes_check_policy(arm, scenario, cache):
    if isinstance(scenario, TrafficScenario):
        controller, readings = _traffic(scenario, cache)
        assert isinstance(controller, TrafficController)
        assert check_policy(controller, readings) == STEPS
    elif isinstance(scenario, SwarmScenario):
        for policy, observations in _swarm(arm, scenario):
            assert isinstance(policy, ForagingPolicy)
            assert check_policy(policy, observations) == STEPS
    else:
        policy, observations = _fullmap(arm, scenario, cache)
        assert isinstance(policy, ForagingPolicy)
        assert check_policy(policy, observations) == STEPS


class _Stateful:
    """Forgets nothing on reset: its second trial differs from its first."""

    def __init__(self) -> None:
        self.calls = 0

    def reset(self, *, rng: np.random.Generator) -> None:
        pass

    def act(self, obs: object) -> Decision:
        self.calls += 1
        return Decision(self.calls % 11)


class _GlobalRandom:
    """Draws from numpy's global generator instead of the one it is given."""

    def reset(self, *, rng: np.random.Generator) -> None:
        pass

    def act(self, obs: object) -> Decision:
        return Decision(int(np.random.randint(0, 11)))


class _OwnGenerator:
    """Ignores its seed: reseeds a generator of its own every trial (deterministic, but blind to rng)."""

    def reset(self, *, rng: np.random.Generator) -> None:
        self._rng = np.random.default_rng(7)

    def act(self, obs: object) -> Decision:
        return Decision(int(self._rng.integers(0, 11)))


class _DrawsButIgnores:
    """Draws from the generator it is given, but no draw changes a decision."""

    def reset(self, *, rng: np.random.Generator) -> None:
        self._rng = rng

    def act(self, obs: object) -> Decision:
        self._rng.random()
        return Decision(3)


class _PythonRandom:
    """Draws from Python's global generator."""

    def reset(self, *, rng: np.random.Generator) -> None:
        pass

    def act(self, obs: object) -> Decision:
        import random

        return Decision(random.randrange(11))


class _WantsSwarmObservations:
    def reset(self, *, rng: np.random.Generator) -> None:
        pass

    def act(self, obs: SwarmObservation) -> Decision:
        return Decision(0)


class _Deterministic:
    """Never draws: the same decisions under every seed are right for it."""

    def reset(self, *, rng: np.random.Generator) -> None:
        pass

    def act(self, obs: object) -> Decision:
        return Decision(int(obs) % 11)  # type: ignore[call-overload]


class _BadAction:
    def reset(self, *, rng: np.random.Generator) -> None:
        pass

    def act(self, obs: object) -> Decision:
        return Decision(11)


class _NotADecision:
    def reset(self, *, rng: np.random.Generator) -> None:
        pass

    def act(self, obs: object) -> int:
        return 3


class _BadLight:
    def reset(self) -> None:
        pass

    def act(self) -> int:
        return 2

    def observe(self, action: int, observation: int) -> None:
        pass


@pytest.mark.parametrize(
    ("policy", "message"),
    [
        (_Stateful(), "not deterministic"),
        (_GlobalRandom(), "drew from NumPy's global generator"),
        (_PythonRandom(), "drew from Python's global generator"),
        (_OwnGenerator(), r"made a generator of its own"),
        (_DrawsButIgnores(), r"ignores its seed: it draws from rng, but 8 other seeds gave the same 5 decisions"),
        (
            _WantsSwarmObservations(),
            "act\\(\\) declares observations of type SwarmObservation, but it is checked on int",
        ),
        (_BadAction(), "action 11 is not an action"),
        (_NotADecision(), "returned a int, expected Decision"),
        (_BadLight(), "expected the light 0 or 1"),
        (object(), "has no method"),
    ],
)
def test_check_policy_catches_broken_decision_makers(policy, message):
    with pytest.raises(PolicyCheckError, match=message):
        check_policy(policy, [0, 1, 2, 3, 4])


def test_a_decision_maker_that_never_draws_may_decide_alike_under_every_seed():
    assert check_policy(_Deterministic(), [0, 1, 2, 3, 4]) == 5


def test_the_interface_can_be_named():
    with pytest.raises(PolicyCheckError, match="has no method observe"):
        check_policy(_Deterministic(), [0, 1, 2], interface=TrafficController)
