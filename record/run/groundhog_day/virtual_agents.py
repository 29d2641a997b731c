"""The seam between a live trial and the agents it replays (Groundhog Day), declared once.

``record`` runs trials but may not import ``replay``, where recorded episodes are served as a
virtual swarm. A trial therefore receives a :class:`VirtualAgentsLoader` (``replay`` passes
:func:`replay.virtual_swarm.load_virtual_swarm`), opens the episodes to replay with it once per
process, and takes from the :class:`VirtualAgents` every step's frame: where every virtual agent is
and what a neighbour perceives of it (for the world), and its ``/step`` entries, already encoded
(for the episode) — step by step as Python values (:meth:`VirtualAgents.frame`), or all steps at
once as arrays (:meth:`VirtualAgents.rows`, :meth:`VirtualAgents.json`) for the compiled loop.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Protocol

import numpy as np

from policies.swarm import PerceivedRobot

from ...episode.schema import AgentStep

__all__ = ["VirtualAgents", "VirtualAgentsLoader", "VirtualNeighbour"]

#: A virtual agent as the world sees it: its cell and what a neighbour perceives of it.
VirtualNeighbour = tuple[tuple[int, int], PerceivedRobot]


class VirtualAgents(Protocol):
    """Recorded agents served step by step to a live trial."""

    @property
    def sources(self) -> Sequence[str]:
        """``<episode id> sha256:<hex>`` of every replayed episode, in virtual-id order."""

    def frame(self, t: int) -> tuple[Sequence[VirtualNeighbour], Sequence[AgentStep]]:
        """At live step ``t``: every virtual agent for the world, and its ``/step`` entry."""

    def frame_json(self, t: int) -> bytes:
        """The ``/step`` entries of :meth:`frame` as comma-separated JSON, spliced into ``/step``."""

    def rows(self) -> np.ndarray:
        """Every virtual agent at every step as the swarm world's virtual rows: ``int64[steps,
        agents, N_VIRTUAL]``, columns :data:`record.worlds.swarm.V_X` … (cell, id, personality,
        has_food, battery, the five memory fields)."""

    def json(self) -> tuple[np.ndarray, np.ndarray]:
        """Every step's :meth:`frame_json` as one ``uint8`` buffer and the ``steps + 1`` offsets of
        each step's bytes in it."""


class VirtualAgentsLoader(Protocol):
    """Opens prior episodes as :class:`VirtualAgents` for a live trial."""

    def __call__(
        self, episodes: Sequence[Path], *, first_id: int, steps: int, map_text: str, allow_short: bool = False
    ) -> VirtualAgents:
        """Virtual agents ``first_id, first_id + 1, …`` from ``episodes`` for a trial of ``steps`` steps on
        the map ``map_text``; refuses episodes of another map or shorter than the trial unless ``allow_short``."""
