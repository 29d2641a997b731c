"""Replay of recorded episodes: pictures and animations of an episode (and, to come, playback at a
rate and Groundhog Day virtual agents).
"""

from .errors import ReplayError
from .render import episode_frames, frame_colors, render_episode

__all__ = ["ReplayError", "episode_frames", "frame_colors", "render_episode"]
