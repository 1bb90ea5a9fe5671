"""Figure fixes: readable single-cell axes, the allowed band of a static study, the designed
point, short panel titles, SVG copies, and HTML that keeps wide figures at full size."""

import itertools

import numpy as np
import pandas as pd
import pytest
from conftest import as_fields

from robustvt.output import plots
from robustvt.output.report import render_html


def cell(i, values, bound=0.0):
    return {
        "cell": i,
        "values": values,
        "success_rate": 0.5,
        "ci_low": 0.3,
        "ci_high": 0.7,
        "band_median": 1.0,
        "band_max": 3.0,
        "allowed_band": (bound or 0.0) + 1.5,
        "prediction": {"certified": False, "ultimate_bound": bound, "applies": True},
    }


def test_a_single_cell_gets_a_readable_axis():
    summary = as_fields({"study": "s", "axes": {}, "cells": [cell(0, {})]})
    for fig in (plots.plot_success_rate(summary), plots.plot_band_vs_bound(summary)):
        ax = fig.axes[0]
        lo, hi = ax.get_xlim()
        assert hi - lo >= 1.0 and list(ax.get_xticks()) == [0.0]
        assert plots.figure_problems(fig) == []
        plots.plt.close(fig)


def test_a_static_study_shows_its_allowed_band():
    summary = as_fields(
        {"study": "s", "axes": {"gain_scale": [1.0]}, "cells": [cell(0, {"gain_scale": 1.0})]}
    )
    fig = plots.plot_band_vs_bound(summary)
    allowed = [l for l in fig.axes[0].get_lines() if l.get_label().startswith("allowed")]
    assert allowed and allowed[0].get_ydata()[0] == 1.5  # bound 0 + quantization band 1.5 px
    plots.plt.close(fig)


def test_the_pareto_plot_marks_the_designed_point():
    row = {"eta": 0.1, "sum": 1.0, "ultimate_bound": None}
    front = {"front": [row, {**row, "eta": 0.2, "sum": 2.0}], "paper": {}}
    fig = plots.plot_pareto(front, "t", designed={"gains": [0.5, 0.6, 0.4], "eta": 0.15})
    (star,) = [l for l in fig.axes[0].get_lines() if l.get_label() == "designed"]
    assert star.get_xdata()[0] == 1.5 and star.get_ydata()[0] == 0.15
    plots.plt.close(fig)


def test_twenty_panels_have_short_titles_and_one_legend():
    gains = [[0.31249999999, 0.7500000001, 0.2500000001], [0.1437123456, 0.14371, 0.14371]]
    cells = [
        cell(i, {"gains": gains[i % 2], "uncertainty_scale": 0.25 * (i // 2 + 1)})
        for i in range(20)
    ]
    summary = as_fields({"study": "s", "axes": {"gains": gains}, "cells": cells})
    trials = pd.DataFrame({"cell": np.repeat(np.arange(20), 2), "envelope": list(np.ones((40, 9)))})
    fig = plots.plot_envelopes(trials, summary, 0.5)
    titles = [ax.get_title() for ax in fig.axes if ax.get_visible()]
    assert len(titles) == 20
    assert max(len(line) for t in titles for line in t.splitlines()) <= 32
    assert len(fig.legends) == 1 and plots.figure_problems(fig) == []
    plots.plt.close(fig)


def test_the_envelopes_share_their_limits():
    """Every panel of the envelopes has the same time and |Xe| limits, those covering all
    the cells' values (as shared axes give), with labels on the outer panels only."""
    cells = [cell(i, {"uncertainty_scale": 0.5 * (i + 1)}) for i in range(5)]
    summary = as_fields({"study": "s", "axes": {}, "cells": cells})
    envelopes = [np.geomspace(10.0**-i, 10.0 ** (i - 2), 9 + 3 * i) for i in range(5)]
    trials = pd.DataFrame({"cell": range(5), "envelope": envelopes})
    fig = plots.plot_envelopes(trials, summary, 0.5)
    panels = [ax for ax in fig.axes if ax.get_visible()]
    assert len(panels) == 5 and len({ax.get_ylim() for ax in panels}) == 1
    assert len({ax.get_xlim() for ax in panels}) == 1
    lo, hi = panels[0].get_ylim()
    assert lo <= 1e-4 and hi >= 1e2 and panels[0].get_xlim()[1] >= 0.5 * 20
    shown = [ax.xaxis.label.get_visible() for ax in panels]
    assert shown == [False, False, True, True, True]  # under each column's last panel
    assert [ax.yaxis.label.get_visible() for ax in panels] == [True, False, False, True, False]
    plots.plt.close(fig)


def _drawn_labels(labels, limits, which):
    """The tick labels drawn: with text, at a tick inside the axis' limits."""
    lo, hi = sorted(limits)
    return [t for t in labels if t.get_text() and lo <= t.get_position()[which] <= hi]


@pytest.mark.parametrize("n, axes", [(1, 2), (2, 2), (4, 2), (16, 2), (20, 2), (7, 4), (5, 0)])
def test_no_text_of_an_envelope_panel_overlaps_another_panel(n, axes):
    """The fixed margins of the envelopes' grid: each panel's title (of as many lines as
    swept axes), tick labels and axis labels stay clear of every other panel and its texts,
    full and partial last rows."""
    gains = [0.31249999999, 0.7500000001, 0.2500000001]
    values = {"gains": gains, "uncertainty_scale": 1000.25, "latency": 2, "law": True}
    cells = [cell(i, dict(list(values.items())[:axes])) for i in range(n)]
    summary = as_fields({"study": "s", "axes": {}, "cells": cells})
    envelopes = list(np.geomspace(1e-3, 1e3, 9)[None].repeat(n, 0))
    fig = plots.plot_envelopes(
        pd.DataFrame({"cell": range(n), "envelope": envelopes}), summary, 0.5
    )
    renderer = fig.canvas.get_renderer()
    boxes = []  # (panel, bbox) of the axes and of every visible text on it
    for k, ax in enumerate(a for a in fig.axes if a.get_visible()):
        texts = [ax.title, ax.xaxis.label, ax.yaxis.label]
        texts += _drawn_labels(ax.get_xticklabels(), ax.get_xlim(), 0)
        texts += _drawn_labels(ax.get_yticklabels(), ax.get_ylim(), 1)
        boxes.append((k, ax.get_window_extent(renderer)))
        boxes += [(k, t.get_window_extent(renderer)) for t in texts if t.get_visible()]
    clash = [
        (i, j) for (i, a), (j, b) in itertools.combinations(boxes, 2) if i != j and a.overlaps(b)
    ]
    assert clash == []
    plots.plt.close(fig)


def test_a_saved_figure_keeps_all_of_its_laid_out_box(tmp_path):
    """A figure of a constrained layout is saved whole: its box measured after the layout,
    not before it (the layout moves the axes; a box measured first cut them off)."""
    import matplotlib.image

    cells = [cell(i, {"uncertainty_scale": 0.5 * (i + 1)}) for i in range(5)]
    axes = {"uncertainty_scale": [0.5, 1.0, 1.5, 2.0, 2.5]}
    fig = plots.plot_success_rate(as_fields({"study": "s", "axes": axes, "cells": cells}))
    wide, high = fig.get_size_inches() * 110  # the dpi of save's PNG
    plots.save(fig, tmp_path / "f.png", svg=False)
    height, width = matplotlib.image.imread(tmp_path / "f.png").shape[:2]
    assert width >= 0.95 * wide and height >= 0.95 * high, (width, height)


def test_figures_are_saved_as_svg_too(tmp_path):
    fig, ax = plots.plt.subplots()
    ax.plot([0, 1], [0, 1])
    plots.save(fig, tmp_path / "f.png")
    assert (tmp_path / "f.png").read_bytes()[:4] == b"\x89PNG"
    assert "<svg" in (tmp_path / "f.svg").read_text()


def test_the_html_report_keeps_wide_figures_at_full_size(tmp_path):
    fig, ax = plots.plt.subplots(figsize=(14, 3))
    ax.plot([0, 1], [0, 1])
    plots.save(fig, tmp_path / "wide.png", svg=False)
    html = render_html("# r\n\n![wide](wide.png)\n\n| a |\n| --- |\n| 1 |\n", tmp_path)
    assert '<div class="figure"><img alt="wide" src="data:image/png;base64,' in html
    assert ".figure img{max-width:none}" in html and "overflow-x:auto" in html
