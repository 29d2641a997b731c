"""The two interfaces every decision-maker implements, declared once.

* :class:`ForagingPolicy` — one robot of a foraging world (full-map or swarm). A world builds the
  decision-maker once per robot, calls :meth:`~ForagingPolicy.reset` with the robot's own random
  generator at the start of every trial, and each step hands it an observation and receives a
  :class:`~policies.decision.Decision`.
* :class:`TrafficController` — the signal controller of the traffic world: it never sees the true
  queues; each step it chooses the light (:meth:`~TrafficController.act`) and is then told the
  action played and the sensor reading (:meth:`~TrafficController.observe`).

Both are structural (:class:`typing.Protocol`): a decision-maker does not inherit from them, it
only has the methods. :func:`policies.checks.check_policy` checks that one honours its interface.
"""

from __future__ import annotations

from typing import Any, Protocol, TypeVar, runtime_checkable

import numpy as np

from .decision import Decision

__all__ = ["ForagingPolicy", "TrafficController"]

ObsT_contra = TypeVar("ObsT_contra", contravariant=True)


@runtime_checkable
class ForagingPolicy(Protocol[ObsT_contra]):
    """A foraging robot's decision-maker (observation type: full-map or swarm)."""

    def reset(self, *, rng: np.random.Generator) -> None:
        """Start a trial: forget everything of the last one; draw only from ``rng`` from now on."""

    def act(self, obs: ObsT_contra) -> Decision:
        """The decision for this step's observation."""


@runtime_checkable
class TrafficController(Protocol):
    """A traffic-signal controller (actions 0 = north–south open, 1 = east–west open)."""

    def reset(self) -> None:
        """Start a trial from the initial belief."""

    def act(self) -> int:
        """The light to set this step."""

    def observe(self, action: int, observation: int) -> Any:
        """Update on the action played and the sensor reading ``3 * north_south + east_west`` (0..8)."""
