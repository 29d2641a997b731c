"""The trial loop of the traffic-signal world (dissertation Appendix A).

Each step the controller sets the light, the intersection moves its queues and reads its sensors
(:mod:`record.worlds.traffic`), and the controller is told the action and the readings;
``/traffic/step`` records every step, ``/arbitration`` the multi-model controller's vote.
"""

from __future__ import annotations

import numpy as np

from policies import TrafficController
from policies.traffic import MultiModelPOMDP

from ...config.arms import Arm
from ...config.scenario import TrafficScenario
from ...episode.schema import EpisodeSummary, TrafficStep
from ...episode.summary import summary_of_return
from ...episode.writer import EpisodeWriter
from ...worlds.traffic import TrafficWorld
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
) -> EpisodeSummary:
    """A traffic-signal trial: ``/traffic/step`` every step, ``/arbitration`` for the multi-model
    controller; ``external``: the code of the arm's external controller and ``agent_rng`` its stream."""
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
            (arm.scenario_sha256, "traffic"), lambda: traffic_controller(sc, resources.policies)
        )
        controller.reset()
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


def traffic_summary(steps: int, total: int) -> EpisodeSummary:
    """The summary of a finished traffic trial of ``steps`` steps and return ``total``."""
    return summary_of_return(steps, total)
