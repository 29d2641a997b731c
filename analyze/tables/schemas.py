"""The columns of the analysis tables (:mod:`analyze.tables.export` writes them; docs/datasets.md
describes them for readers of a dataset's ``tables/``)."""

from __future__ import annotations

import pyarrow as pa

__all__ = ["DELIVERIES_SCHEMA", "EPISODES_SCHEMA", "STEPS_SCHEMA", "food_cluster"]

EPISODES_SCHEMA = pa.schema(
    [
        ("episode_id", pa.string()),
        ("study", pa.string()),
        ("group", pa.string()),
        ("column", pa.string()),
        ("trial", pa.int32()),
        ("agent", pa.int32()),
        ("n_agents", pa.int32()),
        ("steps", pa.int32()),
        ("U", pa.float64()),
        ("food_delivered", pa.int32()),
        ("failed_grabs", pa.int32()),
        ("battery_died", pa.bool_()),
        ("home_visits", pa.int32()),
        ("distance", pa.int32()),
        ("seed_entropy", pa.int64()),
        ("file", pa.string()),
        ("file_size", pa.int64()),
        ("personality", pa.int32()),
    ]
)

DELIVERIES_SCHEMA = pa.schema(
    [
        ("episode_id", pa.string()),
        ("trial", pa.int32()),
        ("step", pa.int32()),
        ("agent", pa.int32()),
        ("personality", pa.int32()),
        ("food_x", pa.int32()),
        ("food_y", pa.int32()),
        ("food_heading", pa.int32()),
        ("cluster", pa.string()),
    ]
)


def food_cluster(x: int | None, y: int | None, width: int, height: int) -> str | None:
    """The quadrant a food came from: ``NW``, ``NE``, ``SW`` or ``SE`` (x < width/2 is west)."""
    if x is None or y is None:
        return None
    return ("N" if 2 * y >= height else "S") + ("W" if 2 * x < width else "E")


STEPS_SCHEMA = pa.schema(
    [
        ("episode_id", pa.string()),
        ("trial", pa.int32()),
        ("step", pa.int32()),
        ("agent", pa.int32()),
        ("x", pa.int16()),
        ("y", pa.int16()),
        ("has_food", pa.bool_()),
        ("battery", pa.int16()),
        ("heading", pa.int8()),
        ("task", pa.string()),
        ("action", pa.int8()),
        ("reward", pa.int32()),
        ("virtual", pa.bool_()),
    ]
)
