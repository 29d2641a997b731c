"""Replay of recorded episodes: playback and Groundhog Day virtual agents.

Reading an episode is :func:`record.reader.read_episode`; playback at a rate and the virtual
swarm engine are built on it (see the project's issue tracker for their status).
"""

__all__: list[str] = []
