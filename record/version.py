"""The package version written into every episode."""

from __future__ import annotations

__all__ = ["CODE_VERSION", "__version__"]

__version__ = "0.1.0"

#: Identifies the code that wrote an episode (``code_version`` in the ``episode`` record).
CODE_VERSION = f"groundhog {__version__}"
