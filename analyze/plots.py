"""Figures of a study: eCDF and notched horizontal box plots of the trial performance.

Follows the original analysis (spec §8): the eCDF is a post-step line starting at (u_min, 0); box
plots are horizontal, notched and filled (whiskers 1.5 IQR, fliers shown); every figure of a study
shares one x-range, [global min − 50, global max + 50], so figures can be compared side by side.
Figures are written as PNG and SVG without timestamps, so reruns give the same files.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib
from matplotlib.typing import RcKeyType

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

__all__ = ["box_plot", "ecdf_plot", "ecdf_points", "shared_xlim"]

_STYLE: dict[RcKeyType, Any] = {
    "font.size": 12,
    "font.weight": "bold",
    "axes.labelweight": "bold",
    "svg.hashsalt": "groundhog",
}


def ecdf_points(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sorted unique values with (u_min, 0) prepended, and the cumulative fraction at each."""
    u = np.sort(np.asarray(u, dtype=float))
    values, counts = np.unique(u, return_counts=True)
    f = np.cumsum(counts) / u.size
    return np.concatenate([[values[0]], values]), np.concatenate([[0.0], f])


def shared_xlim(samples: Sequence[np.ndarray], pad: float = 50.0) -> tuple[float, float]:
    lo = min(float(np.min(s)) for s in samples if len(s))
    hi = max(float(np.max(s)) for s in samples if len(s))
    return lo - pad, hi + pad


def _save(fig, path_stem: Path) -> list[Path]:
    path_stem.parent.mkdir(parents=True, exist_ok=True)
    out = []
    for ext in ("png", "svg"):
        p = path_stem.with_suffix(f".{ext}")
        fig.savefig(p, bbox_inches="tight", pad_inches=0.05, dpi=150, metadata=_metadata(ext))
        out.append(p)
    plt.close(fig)
    return out


def _metadata(ext: str) -> dict[str, str | None]:
    if ext == "svg":
        return {"Date": None, "Creator": "groundhog"}
    return {"Software": "groundhog"}


def ecdf_plot(
    series: Sequence[tuple[str, np.ndarray]],
    *,
    title: str,
    xlim: tuple[float, float],
    path_stem: Path,
    xlabel: str = "Total reward",
) -> list[Path]:
    """One eCDF curve per (label, sample); returns the PNG and SVG paths."""
    with plt.rc_context(_STYLE):
        fig, ax = plt.subplots(figsize=(7.0, 4.5))
        for label, u in series:
            if len(u) == 0:
                continue
            x, f = ecdf_points(u)
            ax.step(x, f, where="post", label=f"{label} (n={len(u)})", linewidth=2)
        ax.set_xlim(*xlim)
        ax.set_ylim(0.0, 1.02)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("Probability")
        ax.set_title(title)
        ax.grid(True, alpha=0.4)
        ax.legend(loc="best", fontsize=10)
        return _save(fig, path_stem)


def box_plot(
    series: Sequence[tuple[str, np.ndarray]],
    *,
    title: str,
    xlim: tuple[float, float],
    path_stem: Path,
    xlabel: str = "Total Reward",
) -> list[Path]:
    """Horizontal, notched, filled box plots, one per (label, sample)."""
    with plt.rc_context(_STYLE):
        fig, ax = plt.subplots(figsize=(7.0, 1.2 + 0.7 * len(series)))
        data = [np.asarray(u, dtype=float) for _, u in series]
        ax.boxplot(
            data,
            orientation="horizontal",
            notch=True,
            patch_artist=True,
            tick_labels=[lbl for lbl, _ in series],
        )
        ax.set_xlim(*xlim)
        ax.set_xlabel(xlabel)
        ax.set_title(title)
        ax.grid(True, alpha=0.4)
        return _save(fig, path_stem)
