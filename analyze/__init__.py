"""Analysis of recorded episodes: Parquet tables, statistics, percent-change tables, figures.

Reads episode files only (through :mod:`record.reader`); never runs a simulation.
"""

from .errors import AnalyzeError, NoEpisodesError
from .export import EPISODES_SCHEMA, STEPS_SCHEMA, ArmExport, export_arm, export_arms
from .percent_change import CSV_COLUMNS, PercentChangeRow, format_percent, percent_change
from .plots import box_plot, ecdf_plot, ecdf_points
from .stats import STATISTICS, ArmStatistics, describe, trial_values
from .study import StudyAnalysis, analyze_study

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
]
