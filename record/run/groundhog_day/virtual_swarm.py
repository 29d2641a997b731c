"""Groundhog Day: prior episodes served as a virtual swarm (dissertation §4.19–4.20, spec §3.6).

A :class:`VirtualSwarm` opens recorded episodes and, at every step t of a live trial, serves the
recorded state of each replayed robot at step t of its own trial (time is rebased: step t meets
step t) under a stable virtual id (``first_id + j`` for the j-th episode): its cell, has_food,
battery, personality and the AT&E memory it shared at the start of step t (what it shared after
step t − 1; unset at step 0). The live world perceives virtual agents like real neighbours within
range and listens to them under the same rules, but they are a recording: never influenced back,
they block no cell, move and take no food, and they are kept apart from the occupancy grid — the
clean behaviour (the original's shared-layer overwrite quirks are not reproduced).

Prior episodes must be complete, of the swarm world, on the same map (food, home and obstacles),
and at least as long as the live trial (``allow_short`` serves a shorter episode's last state
after its end); anything else is refused with a message naming the file.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import msgspec
import numpy as np

from policies.swarm import NO_MEMORY, PerceivedRobot, SharedMemory

from ...config.maps import parse_map
from ...episode.layout import file_sha256
from ...episode.reader import read_episode
from ...episode.schema import AgentStep
from ...errors import EpisodeError, RecordError
from ...worlds.swarm import N_VIRTUAL

__all__ = ["VirtualAgentState", "VirtualSwarm", "load_virtual_swarm"]


@dataclass(frozen=True)
class VirtualAgentState:
    """What a virtual agent is at one step."""

    x: int
    y: int
    has_food: bool
    battery: int
    heading: int
    memory: SharedMemory


#: Worlds whose episodes can be replayed: simulated swarm trials and real (live or imported) ones.
REPLAYABLE_WORLDS = ("foraging-swarm", "foraging-real")


class VirtualSwarm:
    """Serve recorded robots of prior episodes, step by step, as virtual agents.

    Args:
        episodes: the prior episodes, in order (virtual id ``first_id + j`` for the j-th).
        first_id: the id of the first virtual agent (the number of real robots).
        steps: length of the live trial.
        map_text: the live trial's map (``map.txt``); prior episodes must share food, home, obstacles.
        allow_short: accept episodes shorter than ``steps`` (their last state is served after their end).
        robot: which recorded robot of each episode to replay (Groundhog Day replays robot 0).

    Raises:
        RecordError: naming the file that is incomplete, of another world, map or length.
    """

    def __init__(
        self,
        episodes: Sequence[Path],
        *,
        first_id: int,
        steps: int,
        map_text: str,
        allow_short: bool = False,
        robot: int = 0,
    ) -> None:
        live = parse_map(map_text)
        self.first_id = first_id
        self.sources: list[str] = []
        self._tracks: list[list[VirtualAgentState]] = []
        self._personalities: list[int] = []
        for path in episodes:
            path = Path(path)
            try:
                ep = read_episode(path)
            except EpisodeError as exc:
                raise RecordError(f"cannot replay {path}: {exc.detail}") from None
            if ep.info.world not in REPLAYABLE_WORLDS:
                raise RecordError(
                    f"cannot replay {path}: world {ep.info.world!r}, expected one of {list(REPLAYABLE_WORLDS)}"
                )
            if ep.info.content == "summary-only":
                raise RecordError(f"cannot replay {path}: it holds a summary only, no steps")
            prior = parse_map(ep.map_text())
            if (prior.width, prior.height, prior.food, prior.home, prior.obstacles) != (
                live.width,
                live.height,
                live.food,
                live.home,
                live.obstacles,
            ):
                raise RecordError(f"cannot replay {path}: it was recorded on another map")
            steps_recorded = ep.steps()
            if len(steps_recorded) < steps and not allow_short:
                raise RecordError(
                    f"cannot replay {path}: it has {len(steps_recorded)} steps, the live trial {steps} "
                    "(allow shorter episodes explicitly to replay it)"
                )
            track: list[VirtualAgentState] = []
            shared = NO_MEMORY
            personality = None
            for s in steps_recorded:
                agent = next((a for a in s.agents if a.id == robot and not a.virtual), None)
                if agent is None:
                    raise RecordError(f"cannot replay {path}: step {s.step} has no real robot {robot}")
                personality = agent.personality
                track.append(VirtualAgentState(agent.x, agent.y, agent.has_food, agent.battery, agent.heading, shared))
                if agent.memory is not None:
                    shared = agent.memory
            if not track or personality is None:
                raise RecordError(f"cannot replay {path}: it holds no steps")
            self._tracks.append(track)
            self._personalities.append(personality)
            self.sources.append(f"{ep.info.episode_id} sha256:{file_sha256(path)}")

        # Everything a live step needs, built once: what the world perceives and the /step entries.
        self._frames: list[tuple[list[tuple[tuple[int, int], PerceivedRobot]], list[AgentStep]]] = []
        for t in range(steps):
            seen_list, recorded = [], []
            for j in range(len(self._tracks)):
                st = self.state(j, t)
                vid = first_id + j
                seen = PerceivedRobot(vid, self._personalities[j], st.has_food, st.battery, st.memory, True)
                seen_list.append(((st.x, st.y), seen))
                recorded.append(
                    AgentStep(
                        id=vid,
                        x=st.x,
                        y=st.y,
                        has_food=st.has_food,
                        battery=st.battery,
                        heading=st.heading,
                        task="REPLAY",
                        action=0,
                        reward=0,
                        virtual=True,
                        personality=self._personalities[j],
                        memory=st.memory,
                    )
                )
            self._frames.append((seen_list, recorded))
        # Their /step entries, encoded once: every live trial of an evaluation arm writes the same bytes.
        encode = msgspec.json.Encoder().encode
        self._frame_json = [b",".join(encode(a) for a in recorded) for _seen, recorded in self._frames]
        # The same frames as arrays, for the compiled trial loop.
        self._rows = np.zeros((steps, max(1, len(self._tracks)), N_VIRTUAL), dtype=np.int64)
        for t, (seen_list, _recorded) in enumerate(self._frames):
            for j, ((x, y), seen) in enumerate(seen_list):
                m = seen.memory
                self._rows[t, j] = (
                    x,
                    y,
                    seen.id,
                    seen.personality,
                    seen.has_food,
                    seen.battery,
                    *msgspec.structs.astuple(m),
                )
        self._json = np.frombuffer(b"".join(self._frame_json), dtype=np.uint8)
        self._json_start = np.cumsum([0, *(len(b) for b in self._frame_json)]).astype(np.int64)

    def frame(self, t: int) -> tuple[list[tuple[tuple[int, int], PerceivedRobot]], list[AgentStep]]:
        """At live step ``t``: (cell, perceived state) of every virtual agent, and their ``/step`` entries."""
        return self._frames[t]

    def frame_json(self, t: int) -> bytes:
        """The ``/step`` entries of :meth:`frame` as comma-separated JSON (what the writer splices in)."""
        return self._frame_json[t]

    def rows(self) -> np.ndarray:
        """Every virtual agent at every step as the swarm world's virtual rows (``[steps, agents, N_VIRTUAL]``)."""
        return self._rows

    def json(self) -> tuple[np.ndarray, np.ndarray]:
        """Every step's ``/step`` entries as one byte buffer, and each step's start offset (and the end)."""
        return self._json, self._json_start

    def __len__(self) -> int:
        return len(self._tracks)

    def state(self, j: int, t: int) -> VirtualAgentState:
        """The state of virtual agent ``j`` at live step ``t``."""
        track = self._tracks[j]
        return track[t] if t < len(track) else track[-1]

    def at(self, t: int) -> list[tuple[tuple[int, int], PerceivedRobot, VirtualAgentState]]:
        """Every virtual agent at step ``t``: its cell, what a neighbour perceives, its full state."""
        out = []
        for j in range(len(self._tracks)):
            s = self.state(j, t)
            seen = PerceivedRobot(self.first_id + j, self._personalities[j], s.has_food, s.battery, s.memory, True)
            out.append(((s.x, s.y), seen, s))
        return out


def load_virtual_swarm(
    episodes: Sequence[Path], *, first_id: int, steps: int, map_text: str, allow_short: bool = False
) -> VirtualSwarm:
    """The recorder's :class:`~record.run.virtual_agents.VirtualAgentsLoader`: prior episodes as a
    :class:`VirtualSwarm`."""
    return VirtualSwarm(episodes, first_id=first_id, steps=steps, map_text=map_text, allow_short=allow_short)
