"""The package version written into every episode."""

from __future__ import annotations

__all__ = ["CODE_VERSION", "NUMPY_TRAFFIC_VERSIONS", "__version__"]

__version__ = "0.2.0"

#: Identifies the code that wrote an episode (``code_version`` in the ``episode`` record).
CODE_VERSION = f"groundhog {__version__}"

#: Versions whose POMDP traffic controllers voted and updated beliefs with NumPy products (summed
#: in the order of the machine's BLAS; 0.2 sums in a fixed order, :mod:`policies.traffic.compiled`):
#: their traffic episodes re-simulate with that arithmetic (``reference``).
NUMPY_TRAFFIC_VERSIONS = frozenset({"groundhog 0.1.0"})
