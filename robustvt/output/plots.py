"""Figures: the paper's Figs. 6-9, the analysis, the design and the sweeps, as PNG files.

Every axis is labelled with its unit; every plot with more than one line has
a legend. Figures are written atomically.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from robustvt import __version__
from robustvt.files import atomic_path


class _Pyplot:
    """``matplotlib.pyplot``, imported on first use: start-up. A command that draws
    nothing (``cm``, ``gains``) does not pay its import (about a second)."""

    def __getattr__(self, name):
        import matplotlib.pyplot

        return getattr(matplotlib.pyplot, name)


plt = _Pyplot()

__all__ = [
    "figure_problems",
    "plot_band_vs_bound",
    "plot_bracket",
    "plot_counterexample",
    "plot_envelopes",
    "plot_errors_and_commands",
    "plot_pareto",
    "plot_ratio_distribution",
    "plot_sensitivity",
    "plot_success_rate",
    "plot_tracking",
    "plot_worst_case",
    "save",
]

ERROR_LABELS = ("$x_e$", "$y_e$", "$d_e$")
COLOURS = ("tab:blue", "tab:orange", "tab:green")


#: The margin around a figure's tight box, inches (savefig's own default).
PAD_INCHES = 0.1


def save(fig, path, *, svg: bool = True) -> Path:
    """Save a figure as PNG (and, with ``svg``, as SVG next to it), atomically, and close it.

    The layout (a figure's constrained layout) is solved once and the tight box
    measured once for both files: savefig's ``bbox_inches="tight"`` lays the whole
    figure out again for each (a third of a sweep's figure time).
    """
    path = Path(path)
    engine = fig.get_layout_engine()
    if engine is not None:  # laid out once: each draw (box, PNG, SVG) would solve it again
        engine.execute(fig)
        fig.set_layout_engine("none")
    box = fig.get_tightbbox().padded(PAD_INCHES)
    with atomic_path(path) as tmp:
        fig.savefig(
            tmp,
            format="png",
            dpi=110,
            bbox_inches=box,
            metadata={"Software": f"robustvt {__version__}"},
        )
    if svg:  # scalable, for papers and slides
        with atomic_path(path.with_suffix(".svg")) as tmp:
            fig.savefig(
                tmp,
                format="svg",
                bbox_inches=box,
                metadata={"Creator": f"robustvt {__version__}"},
            )
    plt.close(fig)
    return path


def _errors(ax, result, style="-", suffix=""):
    for j in range(3):
        ax.plot(
            result.t, result.error[0, :, j], style, color=COLOURS[j], label=ERROR_LABELS[j] + suffix
        )
    ax.axhline(0.0, color="0.6", lw=0.5)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("image error (px)")
    ax.legend(ncol=2, fontsize="small")


def plot_errors_and_commands(result, title, theory=None):
    """Image errors and applied commands of one run, like the paper's Figs. 6-7.

    ``theory`` (the unquantized run) is drawn dotted, as the paper does.
    """
    fig, (ax_e, ax_v, ax_w) = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    _errors(ax_e, result, suffix=" (quantized)" if theory is not None else "")
    if theory is not None:
        for j in range(3):
            ax_e.plot(
                theory.t,
                theory.error[0, :, j],
                ":",
                color=COLOURS[j],
                label=ERROR_LABELS[j] + " (theory)",
            )
        ax_e.legend(ncol=2, fontsize="small")
    ax_e.set_xlabel("")
    ax_e.set_title(title)
    ax_v.step(
        result.t, result.applied[0, :, 0], where="post", color=COLOURS[0], label="v (applied)"
    )
    ax_v.plot(result.t, result.command[0, :, 0], ":", color=COLOURS[0], label="v (ideal)")
    ax_v.set_ylabel("linear velocity (cm/s)")
    ax_v.legend(fontsize="small")
    for j, name in ((1, "w"), (2, "$w_t$")):
        ax_w.step(
            result.t,
            result.applied[0, :, j],
            where="post",
            color=COLOURS[j],
            label=f"{name} (applied)",
        )
        ax_w.plot(result.t, result.command[0, :, j], ":", color=COLOURS[j], label=f"{name} (ideal)")
    ax_w.set_ylabel("angular velocity (rad/s)")
    ax_w.set_xlabel("time (s)")
    ax_w.legend(ncol=2, fontsize="small")
    fig.tight_layout()
    return fig


def plot_tracking(result, title, unquantized=None):
    """World trajectories of tracker and target, and image errors (Figs. 8-9)."""
    fig, (ax_xy, ax_e) = plt.subplots(1, 2, figsize=(12, 4.8))
    pose, target = result.pose[0], result.target[0]
    ax_xy.plot(pose[:, 0], pose[:, 1], label="tracking robot")
    ax_xy.plot(target[:, 0], target[:, 2], "--", label="target robot")
    ax_xy.plot(pose[0, 0], pose[0, 1], "o", color="tab:blue", label="start")
    ax_xy.plot(target[0, 0], target[0, 2], "o", color="tab:orange")
    ax_xy.set_xlabel("world x (cm)")
    ax_xy.set_ylabel("world z (cm)")
    ax_xy.set_aspect("equal", adjustable="datalim")
    ax_xy.legend(fontsize="small")
    ax_xy.set_title(title)
    _errors(ax_e, result, suffix=" (law 17)" if unquantized is not None else "")
    if unquantized is not None:
        for j in range(3):
            ax_e.plot(
                unquantized.t,
                unquantized.error[0, :, j],
                ":",
                color=COLOURS[j],
                label=ERROR_LABELS[j] + " (unquantized)",
            )
        ax_e.legend(ncol=2, fontsize="small")
    fig.tight_layout()
    return fig


def plot_ratio_distribution(values, found):
    """Histogram of Xe' M Xe / |Xe|^2 over the samples, with the constants marked.

    ``found``: the :class:`robustvt.results.Constants` of the same analysis.
    """
    fig, ax = plt.subplots(figsize=(7, 4.2))
    ax.hist(values, bins=200, color="0.6", log=True, label=f"{len(values)} samples")
    marks = [
        (found.C_M_sampled, "tab:blue", "--", "sampled maximum"),
        (found.C_M, "tab:red", "-", "C_M (refined)"),
        (found.verdict.alpha_min, "tab:green", "-.", r"$\alpha_{min}$"),
    ]
    evt = found.evt_estimate.get("estimate")
    if evt is not None:
        marks.append((evt, "tab:purple", ":", "extreme-value estimate"))
    for x, colour, style, label in marks:
        ax.axvline(x, color=colour, ls=style, label=f"{label} = {x:.4g}")
    ax.set_xlabel(r"$X_e^T M X_e / |X_e|^2$ (1/s)")
    ax.set_ylabel("samples per bin (count)")
    ax.set_title(f"{found.study}: gains {', '.join(f'{g:.4g}' for g in found.gains)}")
    ax.legend(fontsize="small")
    fig.tight_layout()
    return fig


def plot_pareto(front, title, designed=None):
    """Gain size against the decay rate met on the design samples, paper gains marked.

    ``designed``: the design's report (``gains``, ``eta``, ``ultimate_bound``), marked with a star.
    """
    rows = front["front"]
    bounded = any(r["ultimate_bound"] is not None for r in rows)
    fig, axes = plt.subplots(1, 2 if bounded else 1, figsize=(11 if bounded else 6, 4.2))
    axes = list(axes) if bounded else [axes]
    eta = [r["eta"] for r in rows]
    size = [r["sum"] for r in rows]
    axes[0].plot(size, eta, "o-", label="designed (min-gain)")
    for (name, row), marker in zip(front["paper"].items(), ("s", "^"), strict=False):
        axes[0].plot(row["sum"], row["eta"], marker, ms=9, label=f"{name} (Table I)")
    if designed is not None and designed.get("eta") is not None:
        axes[0].plot(
            sum(designed["gains"]), designed["eta"], "*", ms=14, color="tab:red", label="designed"
        )
    axes[0].axhline(0.0, color="0.6", lw=0.5)
    axes[0].set_xlabel(r"gain size $\alpha_1 + \alpha_2 + \alpha_3$ (1/s)")
    axes[0].set_ylabel(r"decay rate $\eta$ met on the design samples (1/s)")
    axes[0].legend(fontsize="small")
    axes[0].set_title(title)
    if bounded:
        pts = [(r["sum"], r["ultimate_bound"]) for r in rows if r["ultimate_bound"] is not None]
        axes[1].plot(*zip(*pts, strict=True), "o-", label="designed (min-gain)")
        for (name, row), marker in zip(front["paper"].items(), ("s", "^"), strict=False):
            if row["ultimate_bound"] is not None:
                axes[1].plot(row["sum"], row["ultimate_bound"], marker, ms=9, label=name)
        if designed is not None and designed.get("ultimate_bound"):
            axes[1].plot(
                sum(designed["gains"]),
                designed["ultimate_bound"],
                "*",
                ms=14,
                color="tab:red",
                label="designed",
            )
        axes[1].set_yscale("log")
        axes[1].set_xlabel(r"gain size $\alpha_1 + \alpha_2 + \alpha_3$ (1/s)")
        axes[1].set_ylabel(r"ultimate bound $C_N / \eta$ (px)")
        axes[1].legend(fontsize="small")
    fig.tight_layout()
    return fig


def _swept_axis(summary):
    """The first numeric axis of a sweep (the x of its plots), or None."""
    for name, values in summary.axes.items():
        if all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
            return name
    return None


def _series(summary, axis):
    """Cells grouped by their values on every axis but ``axis``."""
    groups = {}
    for row in summary.cells:
        key = tuple((k, json.dumps(v)) for k, v in row.values.items() if k != axis)
        groups.setdefault(key, []).append(row)
    return groups


AXIS_LABELS = {
    "uncertainty_scale": "uncertainty scale (x the study's half-widths)",
    "gain_scale": "gain scale (x the study's gains)",
    "wheel_step": "wheel-speed step (cm/s)",
    "tilt_step": "tilt-rate step (rad/s)",
    "latency": "camera latency (sampling periods)",
    "dropout": "probability that a frame is lost",
    None: "cell (index)",
}


def _short(value) -> str:
    """A value on a sweep axis, short: gains to 3 significant digits."""
    if isinstance(value, list):
        return "(" + ", ".join(f"{x:.3g}" for x in value) + ")"
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value)


def _label(key):
    def short(v):
        try:
            return _short(json.loads(v))
        except ValueError:
            return v

    return ", ".join(f"{k} = {short(v)}" for k, v in key) or "all trials"


def _single_x(ax, x):
    """One x value: a readable axis around it instead of matplotlib's -0.04 to 0.04."""
    values = sorted(set(x))
    if len(values) == 1:
        v = float(values[0])
        half = 0.5 * abs(v) if v else 1.0
        ax.set_xlim(v - half, v + half)
        ax.set_xticks([v])


def _legend_outside(fig, ax):
    """A legend of many entries under the axes, never over the data (constrained layout)."""
    fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", fontsize="x-small")


def plot_success_rate(summary):
    """Success rate (Clopper-Pearson 95%) against the swept axis, certified range marked."""
    axis = _swept_axis(summary)
    fig, ax = plt.subplots(figsize=(7, 5.5), layout="constrained")
    for key, rows in _series(summary, axis).items():
        x = [r.values.get(axis, r.cell) for r in rows]
        y = [r.success_rate for r in rows]
        err = [
            [r.success_rate - r.ci_low for r in rows],
            [r.ci_high - r.success_rate for r in rows],
        ]
        line = ax.errorbar(x, y, yerr=err, marker="o", capsize=3, label=_label(key))
        certified = [xi for xi, r in zip(x, rows, strict=True) if r.prediction.certified]
        if certified:
            ax.axvline(
                max(certified),
                color=line[0].get_color(),
                ls="--",
                lw=1,
                label=f"largest certified, {_label(key)}",
            )
    ax.set_xlabel(AXIS_LABELS.get(axis, axis))
    ax.set_ylabel("success rate (fraction, 95% Clopper-Pearson)")
    ax.set_ylim(-0.05, 1.05)
    ax.set_title(f"{summary.study}: success against {axis or 'cell'}")
    _single_x(ax, [r.values.get(axis, r.cell) for r in summary.cells])
    _legend_outside(fig, ax)
    return fig


def plot_band_vs_bound(summary):
    """Observed steady-state band (|band|, median and max) against the predicted bound."""
    axis = _swept_axis(summary)
    fig, ax = plt.subplots(figsize=(7, 5.5), layout="constrained")
    for key, rows in _series(summary, axis).items():
        x = [r.values.get(axis, r.cell) for r in rows]
        line = ax.plot(x, [r.band_median for r in rows], "o-", label=f"median band, {_label(key)}")
        ax.plot(
            x,
            [r.band_max for r in rows],
            "v:",
            color=line[0].get_color(),
            label=f"max band, {_label(key)}",
        )
        bound = [r.prediction.ultimate_bound for r in rows]
        if any(b not in (None, 0.0) for b in bound):
            ax.plot(
                x,
                [b if b else float("nan") for b in bound],
                "s--",
                color=line[0].get_color(),
                label=f"predicted bound C_N / (alpha_min - C_M), {_label(key)}",
            )
        # what a trial may keep and still succeed: the bound (0 for a static target, where
        # convergence is predicted) plus the quantization band; absent where nothing is predicted
        allowed = [
            r.allowed_band
            if r.prediction.applies and r.prediction.ultimate_bound is not None
            else float("nan")
            for r in rows
        ]
        if not all(np.isnan(allowed)):
            ax.plot(
                x,
                allowed,
                "-.",
                lw=2.5,
                alpha=0.6,
                color=line[0].get_color(),
                label=f"allowed: bound + quantization band, {_label(key)}",
            )
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_xlabel(AXIS_LABELS.get(axis, axis))
    ax.set_ylabel("steady-state band |(x_e, y_e, d_e)| (px)")
    ax.set_title(f"{summary.study}: observed band and allowed band")
    _single_x(ax, [r.values.get(axis, r.cell) for r in summary.cells])
    _legend_outside(fig, ax)
    return fig


def plot_envelopes(trials, summary, dt):
    """Per cell: median, 5-95% band and maximum of |Xe|(t) over its trials."""
    from matplotlib import ticker

    rows = summary.cells
    ncols = min(3, len(rows))  # three panels stay legible at a report's column width
    nrows = -(-len(rows) // ncols)
    # the same limits on every panel, set here rather than by shared axes: placing each
    # label of a shared axis measures every sibling's ticks (a sweep's figures' most time)
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.4 * ncols, 2.6 * nrows), squeeze=False)
    panels = list(axes.flat)[: len(rows)]
    for ax, row in zip(panels, rows, strict=True):
        _envelope_panel(ax, trials, row, dt)
    # each panel's own autoscaled limits (margins included), joined as sharing joins them
    x = np.array([ax.get_xlim() for ax in panels])
    y = np.array([ax.get_ylim() for ax in panels])
    for i, ax in enumerate(axes.flat):
        if i >= len(rows):
            ax.set_visible(False)
            continue
        ax.set_xlim(x[:, 0].min(), x[:, 1].max())
        ax.set_ylim(y[:, 0].min(), y[:, 1].max())
        # minor ticks at 2 and 5 of each decade, unlabelled: a log axis's eight labelled
        # minor ticks per decade were most of the figure's drawing time
        ax.yaxis.set_minor_locator(ticker.LogLocator(subs=(2.0, 5.0)))
        ax.yaxis.set_minor_formatter(ticker.NullFormatter())
        # every panel labelled (its own unit), shown on the outer ones: the time axis
        # under each column's last panel, |Xe| on the first column
        left, bottom = i % ncols == 0, i + ncols >= len(rows)
        ax.tick_params(labelleft=left, labelbottom=bottom)
        ax.set_xlabel("time (s)", visible=bottom)
        ax.set_ylabel("|Xe| (px)", visible=left)
    _panel_margins(fig, nrows, ncols, max(len(row.values) for row in rows) or 1)
    # the same three lines in every panel: one legend for the figure, above the panels
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=3)
    return fig


#: Margins of a grid of small panels, inches: left of the first column (|Xe|'s ticks and
#: label), below the last row (time's), above each panel (the title's pad and each of its
#: x-small lines), between columns.
PANEL_MARGINS = {"left": 0.75, "bottom": 0.55, "title": 0.21, "title_line": 0.12, "between": 0.12}


def _panel_margins(fig, nrows: int, ncols: int, title_lines: int) -> None:
    """Place a grid of panels by :data:`PANEL_MARGINS`, without tight_layout (which draws the
    figure to measure it: a third of the envelopes' drawing, where the sizes are known)."""
    m = PANEL_MARGINS
    width, height = fig.get_size_inches()
    title = m["title"] + m["title_line"] * title_lines
    height = max(height, m["bottom"] + nrows * (title + 1.0))  # panels at least an inch high
    fig.set_size_inches(width, height)
    panel = (height - m["bottom"] - nrows * title) / nrows
    across = (width - m["left"] - 0.1 - (ncols - 1) * m["between"]) / ncols
    fig.subplots_adjust(
        left=m["left"] / width,
        right=1 - 0.1 / width,
        bottom=m["bottom"] / height,
        top=1 - title / height,
        hspace=title / panel,
        wspace=m["between"] / across,
    )


def _envelope_panel(ax, trials, row, dt) -> None:
    """One cell's median, 5-95% band and maximum of |Xe|(t), on a log axis."""
    env = np.stack(trials.loc[trials["cell"] == row.cell, "envelope"].to_numpy())
    t = np.arange(env.shape[1]) * dt
    # nanquantile goes column by column in Python: only where a trial was cut short
    quantile = np.nanquantile if np.isnan(env).any() else np.quantile
    lo, mid, hi = quantile(env, [0.05, 0.5, 0.95], axis=0)
    ax.fill_between(t, lo, hi, alpha=0.3, label="5-95%")
    ax.plot(t, mid, label="median")
    ax.plot(t, np.nanmax(env, axis=0), ":", label="max")
    ax.set_yscale("log")
    title = "\n".join(f"{k} = {_short(v)}" for k, v in row.values.items())
    # y given: no search for tick labels above the panel (there are none), per draw
    ax.set_title(title or "all trials", fontsize="x-small", y=1.0)


def plot_sensitivity(sensitivity, title):
    """C_M with each uncertain quantity removed (bars), against alpha_min and C_M with all.

    ``sensitivity`` as :func:`robustvt.design.advice.sensitivity` returns it.
    """
    rows = sensitivity["rows"]
    names = ["every quantity"] + [f"without {r['quantity']}" for r in rows]
    values = [sensitivity["C_M_all"]] + [r["C_M"] for r in rows]
    fig, ax = plt.subplots(figsize=(7, 1.6 + 0.45 * len(names)), layout="constrained")
    colours = ["0.55"] + ["tab:green" if r["passes"] else "tab:blue" for r in rows]
    ax.barh(names, values, color=colours)
    ax.invert_yaxis()  # the study as it is on top, then the most helpful removal
    ax.axvline(
        sensitivity["alpha_min"],
        color="tab:red",
        ls="--",
        label=rf"$\alpha_{{min}}$ = {sensitivity['alpha_min']:.4g} (pass: C_M below it)",
    )
    ax.set_xlabel(f"C_M (1/s), {sensitivity['samples']} samples each")
    ax.set_ylabel("uncertain quantities (-)")
    ax.set_title(title, fontsize="medium")
    _legend_outside(fig, ax)
    return fig


def plot_worst_case(results, title):
    """Image errors of one world simulated with several gain sets (label -> result)."""
    fig, axes = plt.subplots(
        len(results), 1, figsize=(7, 0.6 + 2.6 * len(results)), sharex=True, squeeze=False
    )
    for ax, (label, result) in zip(axes[:, 0], results.items(), strict=True):
        _errors(ax, result)
        ax.set_title(f"{title}: {label}", fontsize="medium")
        ax.set_xlabel("")
        ax.legend(ncol=3, fontsize="small", loc="best")
    axes[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    return fig


def plot_counterexample(result, title, allowed=None, kind=None, baseline=None):
    """Image errors and |Xe| of a counterexample's run (trial 0 of ``result``).

    ``allowed`` (px) marks the band the run may keep over its last part;
    ``baseline`` (a SimulationResult) adds the |Xe| of other runs (e.g. the
    worst random trial) for comparison.
    """
    fig, (ax_e, ax_n) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    _errors(ax_e, result)
    ax_e.set_xlabel("")
    ax_e.set_title(title + ("" if kind is None else f" (replay: {kind})"))
    norm = np.sqrt(np.sum(result.error[0] ** 2, axis=-1))
    ax_n.plot(result.t, norm, color="k", label="|Xe|, counterexample")
    if baseline is not None:
        for i in range(baseline.error.shape[0]):
            ax_n.plot(
                baseline.t,
                np.sqrt(np.sum(baseline.error[i] ** 2, axis=-1)),
                color="tab:grey",
                lw=0.8,
                label="|Xe|, for comparison" if i == 0 else None,
            )
    if allowed is not None:
        ax_n.axhline(allowed, color="tab:red", ls="--", label=f"allowed band {allowed:.3g} px")
    ax_n.set_yscale("log")
    ax_n.set_xlabel("time (s)")
    ax_n.set_ylabel("|Xe| (px)")
    ax_n.legend(fontsize="small")
    fig.tight_layout()
    return fig


BRACKET_COLOURS = {
    "proved": "tab:green",
    "certified": "yellowgreen",
    "not broken": "khaki",
    "broken": "tab:red",
}


def _claim(entry, claim):
    """Whether a bracket entry makes ``claim``: True, False, or None (not evaluated)."""
    if claim.startswith("proved:"):
        proved = entry.get("proved")
        return None if proved is None else proved.get(claim[7:]) == "proved"
    if claim == "certified":
        return entry.get("certified")
    found = entry.get("falsify", {}).get("found")
    return None if found is None else (found if claim == "broken" else not found)


def plot_bracket(bracket: dict, title=""):
    """The bracket along its axis as one picture: proved, certified, not broken, broken.

    One row per claim: a bar over the scales tried where it is made, a
    marker at every scale tried (filled: the claim is made there, open: not).
    """
    lo, hi = bracket["low"], bracket["high"]
    conditions = list(bracket["proved"] or ["theorem1", "decay"])
    rows = [(f"proved ({c})", f"proved:{c}", "proved") for c in conditions]
    rows += [
        ("certified with confidence", "certified", "certified"),
        ("not broken within budget", "not broken", "not broken"),
        ("broken (counterexample)", "broken", "broken"),
    ]
    fig, ax = plt.subplots(figsize=(7.5, 3.4))
    for y, (_, claim, colour) in enumerate(rows):
        made = [(e["scale"], _claim(e, claim)) for e in bracket["trials"]]
        yes = [x for x, c in made if c]
        no = [x for x, c in made if c is False]
        if bracket["proved"] is None and claim.startswith("proved:"):
            ax.text(0.5 * (lo + hi), y, "not computed", ha="center", va="center", fontsize="small")
            continue
        if yes:
            width = max(yes) - min(yes) or 0.01 * (hi - lo)
            ax.barh(y, width, left=min(yes), height=0.5, color=BRACKET_COLOURS[colour], alpha=0.6)
        ax.plot(yes, [y] * len(yes), "o", color=BRACKET_COLOURS[colour], mec="k")
        ax.plot(no, [y] * len(no), "o", mfc="none", mec="k")
    ax.set_yticks(range(len(rows)), [r[0] for r in rows])
    ax.set_xlim(lo - 0.03 * (hi - lo), hi + 0.03 * (hi - lo))
    ax.set_ylim(-0.6, len(rows) - 0.4)
    ax.plot([], [], "o", color="0.6", mec="k", label="made at a scale tried")
    ax.plot([], [], "o", mfc="none", mec="k", label="not made there")
    ax.set_xlabel(AXIS_LABELS.get(bracket["axis"], bracket["axis"]))
    ax.set_ylabel("claim (per scale)")
    ax.set_title(title or f"bracket along {bracket['axis']} (falsify budget {bracket['budget']})")
    ax.legend(fontsize="x-small", loc="best")
    fig.tight_layout()
    return fig


def figure_problems(fig) -> list[str]:
    """What a figure lacks: axis labels with a unit in parentheses, legends.

    A shared axis may be labelled once; a legend of the figure serves all its
    axes. Returns one line per problem (empty when the figure is fine).
    """
    import re

    unit = re.compile(r"\(.+\)")
    problems = []
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        for which, shared in (("x", ax.get_shared_x_axes()), ("y", ax.get_shared_y_axes())):
            labels = [getattr(a, f"get_{which}label")() for a in shared.get_siblings(ax)]
            label = getattr(ax, f"get_{which}label")() or next((t for t in labels if t), "")
            if not unit.search(label):
                problems.append(f"{ax.get_title()!r}: {which} label without a unit: {label!r}")
        if len(ax.get_lines()) > 1 and ax.get_legend() is None and not fig.legends:
            problems.append(f"{ax.get_title()!r}: several lines and no legend")
    return problems
