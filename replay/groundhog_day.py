"""Record studies whose arms replay prior episodes (Groundhog Day), with their training stages.

:func:`record_study` is :func:`record.run.record_study` with the virtual-swarm loader of this
package plugged in: an arm with ``replay_mode = "individual"`` first records (or finds)
``replay_count`` independent training trials of its scenario without replay, then every one of its
trials replays all of them; with ``replay_mode = "recursive"`` training trial k replays trials
0..k−1 before it is recorded. Training episodes live under ``OUT/<study>/training/<arm>.training/``
and every replaying episode lists the ids and sha256 of what it replayed in its ``episode`` record.
"""

from __future__ import annotations

from typing import Any

from record.config import Study
from record.run import RecordReport
from record.run import record_study as _record_study

from .virtual_swarm import load_virtual_swarm

__all__ = ["record_study"]


def record_study(study: Study, **options: Any) -> RecordReport:
    """Record ``study`` (see :func:`record.run.record_study` for the options), replaying as needed."""
    return _record_study(study, virtual_agents=load_virtual_swarm, **options)
