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
from pathlib import Path

import numpy as np

from robustvt import plots
from robustvt.experiments import exp2
from robustvt.montecarlo import run_sweep
from robustvt.robustness import analyse
from robustvt.studies import load_study

QUICK = os.environ.get("ROBUSTVT_QUICK") == "1"
N = 4000 if QUICK else 100_000
STUDIES = Path("..") / "studies" if Path("../studies").exists() else Path("studies")

runs = exp2()
for name in ("small_gains", "large_gains"):
    o = runs[name].outcomes
    u = runs[f"{name}_unquantized"].outcomes
    print(
        f"{name}: band {np.round(o.band[0], 2)} px with law (17); "
        f"{np.round(u.band[0], 2)} px unquantized"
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
#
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
    print(f"{label:20s} C_M = {r.C_M:.4f}, C_N = {r.C_N:.3f} px/s, verdict: {r.verdict.statement}")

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
