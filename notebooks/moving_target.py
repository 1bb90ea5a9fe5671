# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # A moving target: Exp 2, the C_N the paper leaves out, and the ultimate bound
#
# Exp 2 of the paper (Figs. 8-9): the target robot drives a circle (10.5
# cm/s, 0.1 rad/s); the tracker uses small, then large gains, with law (17), a
# cylindrical target and a controller that believes the target 10% slower than
# it is. With such an error the deficit has a part c' Xe that does not vanish
# with the error: C_N > 0, so the error is only ultimately bounded, by
# C_N / (alpha_min - C_M), not asymptotically zero as the paper claims.
#
# Set `ROBUSTVT_QUICK=1` to shrink every sample count (CI does).

# %%
import os
import tempfile

import matplotlib.pyplot as plt
import numpy as np

from robustvt.analysis.constants import analyse
from robustvt.output import plots
from robustvt.output.text.constants import verdict_statement
from robustvt.study.schema import load_study, study_path
from robustvt.validation.experiments import EXPERIMENTS, band_windows, exp2, windowed_band
from robustvt.validation.montecarlo import run_sweep

QUICK = os.environ.get("ROBUSTVT_QUICK") == "1"
N = 4000 if QUICK else 100_000
STUDIES = study_path("paper_static").parent  # the shipped studies, from any folder

runs = exp2()
LAST = EXPERIMENTS["exp2"].band_window  # the last 25% of the run: Outcomes.band's window
for name in ("small_gains", "large_gains"):
    o = runs[name].outcomes
    u = runs[f"{name}_unquantized"].outcomes
    print(
        f"{name}: band over [{LAST[0]:.1f}, {LAST[1]:.1f}] s {np.round(o.band[0], 2)} px "
        f"with law (17); {np.round(u.band[0], 2)} px unquantized"
    )

# %%
plots.plot_tracking(
    runs["small_gains"], "Exp 2, small gains (Fig. 8)", unquantized=runs["small_gains_unquantized"]
)

# %%
plots.plot_tracking(
    runs["large_gains"], "Exp 2, large gains (Fig. 9)", unquantized=runs["large_gains_unquantized"]
)

# %% [markdown]
# With law (17), the one-step corrections of the wheels absorb the 10% velocity
# error in x_e for both gain sets; without quantization it shows as a drift in
# x_e that the larger gains shrink. d_e shows the gains' effect either way.
# These bands are taken over the last 25% of the run (52.5-70.0 s); the next
# section shows how they depend on that window.
#
# ## The band against its window
#
# The circle's period, 2 pi / 0.1 rad/s = 62.8 s, is about the run's length (70
# s): the loop never sees a steady state, and a band says little without the
# window it is taken over. Below, the band (max |error|, px) of each run in
# consecutive 10 s windows along the run (`windowed_band`, `band_windows`),
# against the last-25% window of `Outcomes.band` and `robustvt reproduce`.

# %%
setting = EXPERIMENTS["exp2"]
period = 2 * np.pi / setting.motion.turn_rate
windows = band_windows(0.0, 10.0, setting.duration)
bands = {name: windowed_band(run, windows)[0] for name, run in runs.items()}
last = {name: windowed_band(run, LAST)[0, 0] for name, run in runs.items()}
late = windows[:, 0] >= 30.0  # the 10 s windows from 30 s on
for name, band in bands.items():
    cells = ", ".join(
        f"{c} median {np.median(band[late, j]):.2f} "
        f"[{band[late, j].min():.2f}, {band[late, j].max():.2f}] px"
        for j, c in ((0, "x_e"), (2, "d_e"))
    )
    print(f"{name:24s} 10 s windows from 30 s: {cells}; last 25%: x_e {last[name][0]:.2f} px")

edges = np.append(windows[:, 0], windows[-1, 1])
fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharex=True, constrained_layout=True)
for ax, (j, channel) in zip(axes, ((0, "x_e"), (2, "d_e")), strict=True):
    for name, colour in (("small_gains", "C0"), ("large_gains", "C1")):
        gains_label = name.replace("_", " ")
        for run, style in ((name, "-"), (f"{name}_unquantized", ":")):
            tail = "law (17)" if run == name else "unquantized"
            label = f"{gains_label}, {tail}"
            ax.stairs(bands[run][:, j], edges, baseline=None, color=colour, ls=style, label=label)
            ax.plot(LAST, [last[run][j]] * 2, color=colour, linestyle=style, linewidth=3)
    ax.axvspan(*LAST, color="0.9", zorder=0, label="last 25% (Outcomes.band; thick lines)")
    ax.axvline(period, color="k", linestyle="--", label=f"circle's period ({period:.1f} s)")
    ax.set_yscale("log")
    ax.set_xlabel("time, 10 s windows (s)")
    ax.set_ylabel(f"band, max |{channel}| in the window (px)")
    ax.set_title(f"{channel}: band per 10 s window")
fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncols=3)
fig.suptitle("Exp 2: the band depends on its window")

# %% [markdown]
# Over the last 25% of the run the x_e band is about the same for both gain
# sets (law (17)'s one-step chatter); in every 10 s window from 30 s on it stays
# under 1 px for both, a little lower for the large gains. d_e's band is
# still falling for the small gains (from about 3.9 to 2.3 px over the 10 s
# windows from 30 s), and without quantization x_e still grows toward the end,
# so those figures hold for the window named, not for a steady state. Every other
# band in this notebook (printed above, and the sweep's below) is over the last
# 25% of its run.

# %% [markdown]
# ## C_N, the term the paper sets aside

# %%
circle = load_study(STUDIES / "paper_circle.toml", analysis={"samples": N, "starts": 4})
exact = load_study(
    STUDIES / "paper_circle.toml",
    analysis={"samples": N, "starts": 4},
    uncertainty={"velocity": None},
)
for label, s in (("velocity error 10%", circle), ("velocity known", exact)):
    r = analyse(s)[0]
    print(f"{label:20s} C_M = {r.C_M:.4f}, C_N = {r.C_N:.3f} px/s,")
    print(f"{'':20s} verdict: {verdict_statement(r.verdict)}")

# %% [markdown]
# Even with the velocity known, the tilt and heading errors make the
# controller's feed-forward of the target's motion wrong: C_N stays above zero
# for any moving target under model error.
#
# ## The ultimate bound against the observed bands as the gains grow

# %%
sweep = load_study(
    STUDIES / "theorem1_circle_sweep.toml", sweep={"analysis_samples": 2000 if QUICK else 20_000}
)
summary = run_sweep(sweep, tempfile.mkdtemp(), trials=10 if QUICK else 200)
plots.plot_band_vs_bound(summary)
for row in summary.cells:
    bound = row.prediction.ultimate_bound
    shown = "none (not certified)" if bound is None else f"{bound:.1f} px"
    print(
        f"gain scale {row.values['gain_scale']}: observed max band "
        f"{row.band_max:.2f} px, predicted bound {shown}"
    )

# %% [markdown]
# The bands shrink as the gains grow, as the bound predicts, but the bound is
# loose by two orders of magnitude: C_N is a worst case over the whole region,
# and alpha_min - C_M is small just past the certified scale.
