"""Groundhog: the command line and the workflows that chain ``record`` and ``analyze``.

The library lives in four packages: :mod:`policies` (decision-makers), :mod:`record` (worlds, the
episode format, the runner), :mod:`replay` (playback of recorded episodes) and :mod:`analyze`
(episodes → tables, statistics and figures). This package holds only the ``groundhog`` command
and the ``demo`` workflow.
"""

from record.version import __version__

__all__ = ["__version__"]
