"""Groundhog: the command line and the workflows that chain ``record`` and ``analyze``.

The library lives in four packages: :mod:`policies` (decision-makers), :mod:`record` (worlds, the
episode format, the runner), :mod:`replay` (playback of recorded episodes) and :mod:`analyze`
(episodes → tables, statistics and figures). This package holds only the ``groundhog`` command
and the workflows that chain them (``demo``, ``reproduce``, ``bench``). Every error a package raises
on purpose derives from :class:`GroundhogError`.
"""

from policies.errors import GroundhogError
from record.version import __version__

__all__ = ["GroundhogError", "__version__"]
