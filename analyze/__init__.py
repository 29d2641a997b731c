"""Analysis of recorded episodes: Parquet tables, statistics, percent-change tables, figures.

Reads episode files only (through :mod:`record.episode.reader`); never runs a simulation.
"""

from __future__ import annotations

import importlib
from typing import Any

from .errors import AnalyzeError, NoEpisodesError

# The rest is imported on first use, so commands that need only the catalog (``datasets ls``)
# do not pay for matplotlib and polars at start-up.
_LAZY = {
    "EPISODES_SCHEMA": "tables.schemas",
    "STEPS_SCHEMA": "tables.schemas",
    "ArmExport": "tables.export",
    "export_arm": "tables.export",
    "export_arms": "tables.export",
    "CSV_COLUMNS": "percent_change",
    "PercentChangeRow": "percent_change",
    "format_percent": "percent_change",
    "percent_change": "percent_change",
    "box_plot": "plots",
    "ecdf_plot": "plots",
    "ecdf_points": "plots",
    "STATISTICS": "stats",
    "ArmStatistics": "stats",
    "describe": "stats",
    "trial_values": "stats",
    "StudyAnalysis": "study",
    "analyze_study": "study",
    "Dataset": "datasets.dataset",
    "open_dataset": "datasets.dataset",
    "ObjectStore": "tables.object_store",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'analyze' has no attribute {name!r}")
    return getattr(importlib.import_module(f".{module}", __name__), name)


__all__ = [
    # errors
    "AnalyzeError",
    "NoEpisodesError",
    # episodes → tables
    "ArmExport",
    "EPISODES_SCHEMA",
    "STEPS_SCHEMA",
    "export_arm",
    "export_arms",
    "ObjectStore",
    # statistics and tables
    "ArmStatistics",
    "CSV_COLUMNS",
    "PercentChangeRow",
    "STATISTICS",
    "describe",
    "format_percent",
    "percent_change",
    "trial_values",
    # figures
    "box_plot",
    "ecdf_plot",
    "ecdf_points",
    # the whole study
    "StudyAnalysis",
    "analyze_study",
    # a dataset as one object
    "Dataset",
    "open_dataset",
]
