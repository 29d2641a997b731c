"""Figures of a study: eCDF and notched horizontal box plots of the trial performance.

Follows the original analysis: the eCDF is a post-step line starting at (u_min, 0); box
plots are horizontal, notched and filled (whiskers 1.5 IQR, fliers shown); every figure of a study
shares one x-range, [global min − 50, global max + 50], so figures can be compared side by side.
Figures are written as PNG and SVG without timestamps, so reruns give the same files.
"""

from __future__ import annotations

import re
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib
from matplotlib.typing import RcKeyType

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import MaxNLocator

__all__ = ["box_plot", "ecdf_plot", "ecdf_points", "shared_xlim"]

_STYLE: dict[RcKeyType, Any] = {
    "font.size": 12,
    "font.weight": "bold",
    "axes.labelweight": "bold",
    "svg.hashsalt": "groundhog",
}


#: The eCDF's y-axis label: F with a circumflex (U+0302), subscript n (U+2099), (U).
ECDF_LABEL = "F\u0302\u2099(U)"

_SUP = re.compile(r"\^([A-Za-z0-9]+)")
_SUPERSCRIPT = dict(
    zip(
        "0123456789abcdefghijklmnoprstuvwxyzABDEGHIJKLMNOPRTUVW",
        "⁰¹²³⁴⁵⁶⁷⁸⁹ᵃᵇᶜᵈᵉᶠᵍʰⁱʲᵏˡᵐⁿᵒᵖʳˢᵗᵘᵛʷˣʸᶻᴬᴮᴰᴱᴳᴴᴵᴶᴷᴸᴹᴺᴼᴾᴿᵀᵁⱽᵂ",
        strict=True,
    )
)


def plot_label(text: str) -> str:
    """A label for a figure: ``T0^t`` with the t as a superscript character (T0ᵗ); a superscript
    without a character of its own keeps its caret. No mathtext: a label's ``$`` stays a dollar."""

    def sup(m: re.Match[str]) -> str:
        chars = m.group(1)
        return "".join(_SUPERSCRIPT[c] for c in chars) if all(c in _SUPERSCRIPT for c in chars) else m.group(0)

    return _SUP.sub(sup, text).replace("$", r"\$")


def ecdf_points(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sorted unique values with (u_min, 0) prepended, and the cumulative fraction at each."""
    u = np.sort(np.asarray(u, dtype=float))
    values, counts = np.unique(u, return_counts=True)
    f = np.cumsum(counts) / u.size
    return np.concatenate([[values[0]], values]), np.concatenate([[0.0], f])


def shared_xlim(samples: Sequence[np.ndarray], pad: float = 0.05) -> tuple[float, float]:
    """An x range holding every sample, with ``pad`` of its width on either side (at least 1 U)."""
    lo = min(float(np.min(s)) for s in samples if len(s))
    hi = max(float(np.max(s)) for s in samples if len(s))
    margin = max(pad * (hi - lo), 1.0)
    return lo - margin, hi + margin


def _x_axis(ax, xlim: tuple[float, float], xlabel: str) -> None:
    """The U axis: its range, its label, and at most 7 ticks (four-digit values in the bold face
    would otherwise run into each other, e.g. −2000−1750−1500 on a 7-inch axis)."""
    ax.set_xlim(*xlim)
    ax.set_xlabel(xlabel)
    ax.xaxis.set_major_locator(MaxNLocator(nbins=6, steps=[1, 2, 2.5, 5, 10]))


#: The files a figure is saved as: PNG for screens and the report, SVG for a paper.
FORMATS = ("png", "svg")


def _save(fig, path_stem: Path, formats: Sequence[str] = FORMATS) -> list[Path]:
    """Write ``fig`` in every format and close it. The same figure gives the same bytes: no date,
    and the SVG's element ids salted by a constant (matplotlib salts them with a random UUID unless
    told; the salt is read when the file is written, so it is set here for every figure)."""
    path_stem.parent.mkdir(parents=True, exist_ok=True)
    out = []
    for ext in formats:
        p = path_stem.with_suffix(f".{ext}")
        with plt.rc_context({"svg.hashsalt": _STYLE["svg.hashsalt"]}):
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
    xlabel: str = "U (total reward)",
    formats: Sequence[str] = FORMATS,
) -> list[Path]:
    """One eCDF curve per (label, sample); returns the paths of the files saved (``formats``)."""
    with plt.rc_context(_STYLE):
        fig, ax = plt.subplots(figsize=(7.0, 4.5))
        for label, u in series:
            if len(u) == 0:
                continue
            x, f = ecdf_points(u)
            ax.step(x, f, where="post", label=f"{plot_label(label)} (n={len(u)})", linewidth=2)
        _x_axis(ax, xlim, xlabel)
        ax.set_ylim(0.0, 1.02)
        # the empirical CDF of U, as the dissertation labels it: F̂ₙ(U) in plain Unicode (mathtext would
        # look for bold Computer Modern and STIX faces, which do not exist, and warn on every figure)
        ax.set_ylabel(ECDF_LABEL)
        ax.set_title(plot_label(title))
        ax.grid(True, alpha=0.4)
        ax.legend(loc="best", fontsize=10)
        return _save(fig, path_stem, formats)


def _notch_inside(u: np.ndarray) -> bool:
    if len(u) < 2:
        return False
    q1, med, q3 = np.quantile(u, [0.25, 0.5, 0.75])
    half = 1.57 * (q3 - q1) / np.sqrt(len(u))
    return bool(q1 <= med - half and med + half <= q3)


def box_plot(
    series: Sequence[tuple[str, np.ndarray]],
    *,
    title: str,
    xlim: tuple[float, float],
    path_stem: Path,
    xlabel: str = "U (total reward)",
    formats: Sequence[str] = FORMATS,
) -> list[Path]:
    """Horizontal, filled box plots, one per (label, sample), the size of :func:`ecdf_plot`'s figure and
    in the same colours, in the same order (series k in matplotlib's colour Ck). Notched — the
    median's approximate 95 % interval, ±1.57·IQR/√n — only when every notch lies inside its box:
    at small n it would reach past the quartiles and fold back, which reads as an error."""
    with plt.rc_context(_STYLE):
        fig, ax = plt.subplots(figsize=(7.0, 4.5))
        data = [np.asarray(u, dtype=float) for _, u in series]
        notch = all(_notch_inside(u) for u in data)
        boxes = ax.boxplot(
            data,
            orientation="horizontal",
            notch=notch,
            patch_artist=True,
            widths=0.5,
            # long group names wrapped, so the labels do not squeeze the axes beside the eCDF
            tick_labels=[
                f"{textwrap.fill(plot_label(lbl), 30)}\n(n={len(u)})" for (lbl, _), u in zip(series, data, strict=True)
            ],
        )
        for k, box in enumerate(boxes["boxes"]):
            box.set_facecolor(f"C{k}")
            box.set_alpha(0.7)
        for median in boxes["medians"]:
            median.set_color("black")
        _x_axis(ax, xlim, xlabel)
        ax.set_title(plot_label(title))
        ax.grid(True, alpha=0.4)
        return _save(fig, path_stem, formats)
