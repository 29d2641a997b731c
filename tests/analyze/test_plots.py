"""Figures a paper can use: the box plot beside its eCDF at the same size and in the same colours,
notches only where they mean something, the dissertation's labels typeset."""

from __future__ import annotations

import struct

import numpy as np

from analyze.plots import _notch_inside, box_plot, ecdf_plot, plot_label


def _png_size(path) -> tuple[int, int]:
    with open(path, "rb") as f:
        head = f.read(24)
    return struct.unpack(">II", head[16:24])


def test_the_box_plot_is_the_size_of_the_ecdf(tmp_path):
    rng = np.random.default_rng(0)
    series = [("FSM (baseline)", rng.normal(600, 50, 40)), ("MDP", rng.normal(500, 120, 40))]
    box = box_plot(series, title="T1^t", xlim=(0, 900), path_stem=tmp_path / "box")
    ecdf = ecdf_plot(series, title="T1^t", xlim=(0, 900), path_stem=tmp_path / "ecdf")
    (wb, hb), (we, he) = _png_size(box[0]), _png_size(ecdf[0])
    assert hb == he and abs(wb - we) < 0.2 * we  # saved tight: the arms' names widen the box plot a little


def test_notches_only_inside_their_boxes():
    rng = np.random.default_rng(1)
    assert _notch_inside(rng.normal(0, 1, 400))
    assert not _notch_inside(np.array([0.0, 1.0, 2.0, 10.0]))  # n = 4: the notch passes the quartiles
    assert not _notch_inside(np.array([5.0]))


def test_labels_are_typeset_without_mathtext():
    assert plot_label("T0^t") == "T0ᵗ"
    assert plot_label("Model^2, q^q") == "Model², q^q"  # no superscript q: the caret stays
    assert plot_label("cost in $") == r"cost in \$"


def test_figures_draw_without_font_warnings(tmp_path, caplog):
    """Every glyph of the figures exists in bold (no mathtext: its fonts have no bold faces)."""
    series = [("FSM (baseline)", np.arange(40.0)), ("MDP", np.arange(40.0) * 2)]
    with caplog.at_level("WARNING", logger="matplotlib"):
        ecdf_plot(series, title="T1^t", xlim=(0, 90), path_stem=tmp_path / "ecdf")
        box_plot(series, title="T1^t", xlim=(0, 90), path_stem=tmp_path / "box")
    assert [r.getMessage() for r in caplog.records if r.name.startswith("matplotlib")] == []


def test_four_digit_ticks_do_not_run_into_each_other():
    """A U axis from −2044 to 203 (single-fsm-vs-mdp's T2 column) gets at most 7 labelled ticks."""
    import matplotlib.pyplot as plt

    from analyze.plots import _x_axis

    fig, ax = plt.subplots(figsize=(7.0, 4.5))
    _x_axis(ax, (-2044.0, 203.0), "U (total reward)")
    fig.canvas.draw()
    shown = [t for t in ax.get_xticks() if -2044.0 <= t <= 203.0]
    plt.close(fig)
    assert 3 <= len(shown) <= 7, shown


def test_every_figure_gives_the_same_bytes_twice(tmp_path):
    """The SVG's ids are salted by a constant for every figure saved, including the ones drawn under
    their own style (the specialisation bars: matplotlib salts by a random UUID when not told)."""
    from analyze.specialization import specialization_plot

    rows = [("ate", 13, "NE", 10, 4, 2.5), ("ate", 14, "SW", 6, 4, 1.5), ("base", 13, "NE", 3, 4, 0.75)]
    series = [("FSM (baseline)", np.arange(40.0)), ("MDP", np.arange(40.0) * 2)]
    made = []
    for k in range(2):
        made.append(
            specialization_plot(rows, labels={}, path_stem=tmp_path / f"s{k}" / "spec")
            + ecdf_plot(series, title="T1", xlim=(0, 90), path_stem=tmp_path / f"s{k}" / "ecdf")
        )
    for first, second in zip(*made, strict=True):
        assert first.read_bytes() == second.read_bytes(), first.name
