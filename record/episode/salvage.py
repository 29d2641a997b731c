"""Rewrite the recoverable part of a crashed recording as a complete episode marked ``salvaged``."""

from __future__ import annotations

from pathlib import Path

import msgspec

from policies import HomeArea

from ..config.maps import parse_map
from .layout import PARTIAL_SUFFIX, final_path
from .reader import Salvage, salvage_episode
from .schema import NS_PER_STEP, SCHEMAS, EpisodeInfo, Step
from .summary import summarize
from .writer import EpisodeWriter

__all__ = ["salvage_to_episode"]


def salvage_to_episode(partial: Path, out: Path | None = None) -> tuple[Path, Salvage]:
    """Recover the complete steps of ``partial`` into ``out`` (default: the name without ``.partial``).

    The new episode keeps the original ``episode`` record (with ``steps`` set to the number of
    complete steps), the attachments and every message of the complete steps; its summary is
    recomputed from them and marked ``salvaged``. The ``.partial`` file is left as it is.

    Raises:
        record.errors.EpisodeError: not even the ``episode`` record is readable.
        FileExistsError: ``out`` exists.
    """
    salvage = salvage_episode(partial)
    if out is None:
        out = (
            final_path(partial)
            if partial.name.endswith(PARTIAL_SUFFIX)
            else partial.with_name(partial.name + ".salvaged.mcap")
        )
    if out.exists():
        raise FileExistsError(f"{out} exists; not overwriting it")
    decoded = []
    for m in salvage.messages:
        typ = SCHEMAS[salvage.topics[m.topic]]
        decoded.append((m.topic, m.log_time, msgspec.json.decode(m.data, type=typ)))
    n = salvage.steps
    steps: list[Step] = [msg for topic, _t, msg in decoded if topic == "/step"]
    final_step = steps[n] if len(steps) > n else None
    steps = steps[:n]
    events = [msg for topic, t, msg in decoded if topic == "/events" and t < n * NS_PER_STEP]
    outcome = next((msg for topic, t, msg in decoded if topic == "/real/outcome" and t == (n - 1) * NS_PER_STEP), None)
    if final_step is not None:
        final = [(a.x, a.y, a.has_food, a.battery) for a in final_step.agents]
    elif outcome is not None:  # a live recording: how its last finished step ended
        final = [(outcome.x, outcome.y, outcome.has_food, outcome.battery)]
    elif steps:
        final = [(a.x, a.y, a.has_food, a.battery) for a in steps[-1].agents]
    else:
        final = []
    grid = parse_map(salvage.attachments.get("map.txt", b"H\n").decode())
    summary = summarize(steps, events, final, HomeArea(grid.home), salvaged=True)
    info = msgspec.structs.replace(salvage.info, steps=n)
    assert isinstance(info, EpisodeInfo)
    attachments = {
        name: ("application/toml" if name.endswith(".toml") else "text/plain", data)
        for name, data in salvage.attachments.items()
    }
    temp = out.with_name(out.name + ".salvage-tmp")
    with EpisodeWriter(out, info, attachments=attachments, partial=temp) as writer:
        for topic, t, msg in decoded:
            if t < n * NS_PER_STEP:
                writer.write(topic, msg, t // NS_PER_STEP)
        writer.finish(summary)
    return out, salvage
