"""``groundhog bench``: the speed and memory figures of BENCHMARKS.md, measured here and now.

:mod:`.suite` measures Groundhog's own workloads (value iteration, recording, conversion, Groundhog
Day trials, the traffic POMDPs, validation, the whole reproduction); :mod:`.compiled_swarm` the
compiled swarm trial loop against the code before it;
:mod:`.pomdp_files` runs the POMDP solvers on a folder of standard ``.pomdp`` files and sets the
results beside the published ones.
"""

from .pomdp_files import bench_pomdp_files
from .suite import run_benchmarks

__all__ = ["bench_pomdp_files", "run_benchmarks"]
