"""The simulated worlds. Each world owns its true dynamics and asks policies for actions."""

from .fullmap import FullMapWorld, fullmap_knowledge, true_grab_probability

__all__ = ["FullMapWorld", "fullmap_knowledge", "true_grab_probability"]
