"""The trial loop of the traffic-signal world (dissertation Appendix A).

Each step the controller sets the light, the intersection moves its queues and reads its sensors
(:mod:`record.worlds.traffic`), and the controller is told the action and the readings;
``/traffic/step`` records every step, ``/arbitration`` the multi-model controller's vote.

A bundled controller's trial runs compiled (:func:`_trial`): the world's step
(:func:`record.worlds.traffic.world_step`) and the controllers' arithmetic
(:mod:`policies.traffic.compiled`, the same functions the controllers call step by step) over the
trial's uniforms drawn beforehand, into arrays the messages are written from. An external
controller, and a controller with Groundhog 0.1's NumPy arithmetic (``reference``: to re-simulate
episodes recorded with it), run step by step from Python (:func:`_stepped`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from policies import TrafficController, njit
from policies.jit import borrowed
from policies.traffic import FixedTimeController, MultiModelPOMDP, POMDPController
from policies.traffic.compiled import (
    Deciders,
    best_actions,
    bum_update,
    fixed_time_light,
    queue_counts,
    queue_means,
    tally,
    update_beliefs,
)

from ...config.arms import Arm
from ...config.scenario import TrafficScenario
from ...episode.schema import ArbitrationMsg, EpisodeSummary, TrafficStep
from ...episode.summary import summary_of_return
from ...episode.writer import EpisodeWriter
from ...worlds.traffic import TrafficTables, TrafficWorld, world_step
from ..decision_makers import traffic_controller
from ..external import ExternalCode, ExternalController
from ..resources import Resources
from .steps import arbitration_message

__all__ = ["run_traffic", "traffic_summary"]


def run_traffic(
    arm: Arm,
    sc: TrafficScenario,
    writer: EpisodeWriter,
    world_rng: np.random.Generator,
    resources: Resources,
    external: ExternalCode | None = None,
    agent_rng: np.random.Generator | None = None,
    *,
    reference: bool = False,
) -> EpisodeSummary:
    """A traffic-signal trial: ``/traffic/step`` every step, ``/arbitration`` for the multi-model
    controller; ``external``: the code of the arm's external controller and ``agent_rng`` its
    stream; ``reference``: the bundled controllers with Groundhog 0.1's NumPy arithmetic."""
    world = TrafficWorld(
        sc.true_transition, sc.true_observation, c_max=sc.c_max, rng=world_rng, boundary=sc.boundary, t4=sc.t4
    )
    controller: TrafficController
    if external is not None:
        own = resources.built(
            (arm.scenario_sha256, "traffic", "external", id(external.factory), external.seed),
            lambda: ExternalController(arm, external),
        )
        assert agent_rng is not None
        own.start(agent_rng)
        controller = own
    else:
        controller = resources.built(
            (arm.scenario_sha256, "traffic", reference),
            lambda: traffic_controller(sc, resources.policies, reference=reference),
        )
        controller.reset()
        if not reference:
            return _compiled(sc, controller, world, writer)
    return _stepped(sc, controller, world, writer)


def _stepped(
    sc: TrafficScenario, controller: TrafficController, world: TrafficWorld, writer: EpisodeWriter
) -> EpisodeSummary:
    """The trial step by step: the controller and the world called from Python."""
    multi = controller if isinstance(controller, MultiModelPOMDP) else None
    names = list(multi.names) if multi is not None else []
    total = 0
    for t in range(sc.steps):
        light, m, n = world.light, world.m, world.n
        means = np.round(multi.queue_means(sc.c_max), 4).tolist() if multi is not None else None
        action = controller.act()
        reward, (o_ns, o_ew) = world.step(action)
        step = TrafficStep(step=t, light=light, m=m, n=n, action=action, observation=[o_ns, o_ew], reward=reward)
        writer.write("/traffic/step", step, t)
        if multi is not None:
            arb = multi.last
            assert arb is not None  # set by act()
            writer.write("/arbitration", arbitration_message(t, 0, names, arb, beliefs=means), t)
        controller.observe(action, 3 * o_ns + o_ew)
        writer.end_step()
        total += reward
    return traffic_summary(sc.steps, total)


class TrafficLogs(NamedTuple):
    """What a compiled trial records per step t: ``state[t]`` = (light, m, n) before the step, the
    ``action``, the ``readings`` (NS, EW) and the ``reward``; for a multi-model controller each
    model's ``votes``, the BUM ``weights`` the vote used, the ``scores`` per action and each
    model's queue ``means`` (E[m], E[n]) before the step."""

    state: np.ndarray
    action: np.ndarray
    readings: np.ndarray
    reward: np.ndarray
    votes: np.ndarray
    weights: np.ndarray
    scores: np.ndarray
    means: np.ndarray

    @classmethod
    def empty(cls, steps: int, k: int, actions: int) -> TrafficLogs:
        ints = lambda *shape: np.zeros(shape, dtype=np.int64)  # noqa: E731
        return cls(
            ints(steps, 3),
            ints(steps),
            ints(steps, 2),
            ints(steps),
            ints(steps, k),
            np.zeros((steps, k)),
            np.zeros((steps, actions)),
            np.zeros((steps, k, 2)),
        )


#: Controller kinds of a compiled trial.
FIXED_TIME, ACTUATED, SINGLE_POMDP, MAJORITY_VOTE, WEIGHTED_VOTE = range(5)


@njit
def _trial(
    world: TrafficTables,
    u: np.ndarray,
    kind: int,
    period: int,
    d: Deciders,
    start: np.ndarray,
    counts: np.ndarray,
    logs: TrafficLogs,
) -> None:
    """A whole trial into ``logs``: the world steps on the uniforms ``u`` (three per step), the
    controller of ``kind`` decides (``period``: the fixed-time controller's k; ``d``, ``start``:
    the POMDP controllers' models, policies and start belief; ``counts``: the states' queues)."""
    k = d.n.shape[0]
    B = np.empty((k, start.shape[0]))
    for j in range(k):
        B[j] = start
    scratch = (
        B,
        np.full(k, 1.0 / k),
        np.zeros(d.V.shape[2], dtype=np.float32),
        np.zeros(k, dtype=np.int64),
        np.zeros(k),
        np.zeros(3, dtype=np.int64),
    )
    _steps(world, u, kind, period, d, counts, logs, scratch)


@njit
def _steps(
    world: TrafficTables,
    u: np.ndarray,
    kind: int,
    period: int,
    d: Deciders,
    counts: np.ndarray,
    logs: TrafficLogs,
    scratch: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
) -> None:
    """The steps of :func:`_trial`, on its beliefs ``B``, BUM weights ``w`` and scratch arrays
    (which it holds for this call: borrowed here)."""
    world, u, d, counts, logs, scratch = borrowed((world, u, d, counts, logs, scratch))
    B, w, acc, votes, likelihoods, state = scratch
    light, last = 0, -1
    for t in range(logs.action.shape[0]):
        logs.state[t] = state
        if kind in (FIXED_TIME, ACTUATED):
            light = fixed_time_light(light, t, period, kind == ACTUATED, last)
            action = light
        elif kind == SINGLE_POMDP:
            best_actions(d, B, votes, acc)
            action = votes[0]
        else:
            queue_means(counts, B, logs.means[t])
            best_actions(d, B, logs.votes[t], acc)
            logs.weights[t] = w
            action = tally(logs.votes[t], w, kind == WEIGHTED_VOTE, logs.scores[t])
        reward, o_ns, o_ew = world_step(world, state, action, u, t)
        logs.action[t], logs.reward[t] = action, reward
        logs.readings[t, 0], logs.readings[t, 1] = o_ns, o_ew
        light, last = action, 3 * o_ns + o_ew
        if kind >= SINGLE_POMDP:
            update_beliefs(d, B, action, last, likelihoods)
            if kind != SINGLE_POMDP:
                bum_update(w, likelihoods)


_NO_MODELS = Deciders(
    np.zeros((1, 2, 1, 1)),
    np.zeros((1, 2, 9, 1)),
    np.zeros((1, 1, 1)),
    np.zeros((1, 1), dtype=np.int64),
    np.ones(1, dtype=np.int64),
)


def _compiled(
    sc: TrafficScenario, controller: TrafficController, world: TrafficWorld, writer: EpisodeWriter
) -> EpisodeSummary:
    """The trial compiled (a bundled controller), then its messages written from the logs."""
    d, start, period, names = _NO_MODELS, np.ones(1), 1, []
    if isinstance(controller, FixedTimeController):
        kind, period = (ACTUATED if controller.actuated else FIXED_TIME), controller.k
    elif isinstance(controller, POMDPController):
        kind, d, start = SINGLE_POMDP, controller.deciders, controller.start
    elif isinstance(controller, MultiModelPOMDP):
        kind = WEIGHTED_VOTE if controller.arbitration == "wmv" else MAJORITY_VOTE
        d, start, names = controller.deciders, controller.start, list(controller.names)
    else:  # pragma: no cover - every bundled controller is one of the three
        raise TypeError(f"no compiled trial for {type(controller).__name__}")
    multi = kind in (MAJORITY_VOTE, WEIGHTED_VOTE)
    logs = TrafficLogs.empty(sc.steps, d.n.shape[0] if multi else 0, 2)
    u = world.rng.random(3 * sc.steps)
    _trial(world.tables(), u, kind, period, d, start, queue_counts(start.shape[0], sc.c_max), logs)
    state, action, readings, reward = (a.tolist() for a in logs[:4])
    method = "wmv" if kind == WEIGHTED_VOTE else "mv"
    if multi:
        votes, weights, scores = logs.votes.tolist(), logs.weights.tolist(), logs.scores.tolist()
        means = np.round(logs.means, 4).tolist()
    for t in range(sc.steps):
        light, m, n = state[t]
        step = TrafficStep(step=t, light=light, m=m, n=n, action=action[t], observation=readings[t], reward=reward[t])
        writer.write("/traffic/step", step, t)
        if multi:
            arb = ArbitrationMsg(
                step=t,
                agent=0,
                method=method,
                models=names,
                votes=votes[t],
                weights=weights[t],
                scores=scores[t],
                chosen=action[t],
                beliefs=means[t],
            )
            writer.write("/arbitration", arb, t)
        writer.end_step()
    return traffic_summary(sc.steps, sum(reward))


def traffic_summary(steps: int, total: int) -> EpisodeSummary:
    """The summary of a finished traffic trial of ``steps`` steps and return ``total``."""
    return summary_of_return(steps, total)
