"""Replay of recorded episodes: playback (JSON lines, Foxglove), re-simulation checks and pictures.

Recording — Groundhog Day included — is :func:`record.record_study`; this package only reads
episodes back: :func:`play` and :mod:`.serve` play them, :func:`verify_episode` re-simulates them
and compares every message, :func:`render_episode` draws them.
"""

from .errors import ReplayError
from .playback import play, play_json_lines
from .render import episode_frames, frame_colors, render_episode
from .verify import StudyArms, Verification, verify_episode, verify_episodes

__all__ = [
    "ReplayError",
    # playback and checks
    "Verification",
    "play",
    "play_json_lines",
    "StudyArms",
    "verify_episode",
    "verify_episodes",
    # pictures
    "episode_frames",
    "frame_colors",
    "render_episode",
]
