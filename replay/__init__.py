"""Replay of recorded episodes: Groundhog Day virtual agents, and pictures of an episode."""

from .errors import ReplayError
from .groundhog_day import record_study
from .playback import play, play_json_lines
from .render import episode_frames, frame_colors, render_episode
from .verify import Verification, verify_episode, verify_episodes
from .virtual_swarm import VirtualAgentState, VirtualSwarm, load_virtual_swarm

__all__ = [
    "ReplayError",
    # Groundhog Day
    "VirtualAgentState",
    "VirtualSwarm",
    "load_virtual_swarm",
    "record_study",
    # playback and checks
    "Verification",
    "play",
    "play_json_lines",
    "verify_episode",
    "verify_episodes",
    # pictures
    "episode_frames",
    "frame_colors",
    "render_episode",
]
