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
# # Theorem 1, measured
#
# Tsai and Song's Theorem 1: with gains alpha_i > C_M the image error of the
# visual tracking loop decreases, whatever the bounded model error. This
# notebook computes C_M for the paper's gain sets on the `paper_static` study
# (Exp 1's static target with a documented uncertainty box), shows why
# scaling the gains does not move the verdict for a static target while their
# ratios and the uncertainty size do, finds the largest certified uncertainty
# and the Monte-Carlo success rate across it, and sets designed gains next to
# Table I's.
#
# Set `ROBUSTVT_QUICK=1` to shrink every sample count (CI does).

# %%
import os
import tempfile

import matplotlib.pyplot as plt
import numpy as np

from robustvt.analysis.constants import analyse
from robustvt.design.synthesis import design
from robustvt.model.parameters import GAIN_SETS
from robustvt.output import plots
from robustvt.output.text.constants import verdict_statement
from robustvt.output.text.falsify import finding_lines
from robustvt.output.text.records import gains_json
from robustvt.study.schema import load_study, study_path
from robustvt.validation.falsify import (
    bracket,
    counterexample_text,
    falsify,
    random_search,
    replay,
)
from robustvt.validation.montecarlo import run_sweep

QUICK = os.environ.get("ROBUSTVT_QUICK") == "1"
N = 4000 if QUICK else 100_000
STUDIES = study_path("paper_static").parent  # the shipped studies, from any folder
study = load_study(
    STUDIES / "paper_static.toml", analysis={"samples": N, "starts": 4 if QUICK else 8}
)

# %% [markdown]
# ## C_M for the paper's gain sets
#
# `C_M_sampled` is the maximum over N i.i.d. samples (with its order-statistic
# certificate); `C_M` is what the worst-case search found from there, a
# larger lower bound of the supremum.

# %%
reports = {name: analyse(study, alpha=name)[0] for name in GAIN_SETS}
for name, r in reports.items():
    print(
        f"{name:12s} C_M = {r.C_M:.4f} (sampled {r.C_M_sampled:.4f}), "
        f"alpha_min = {r.verdict.alpha_min:.4f}, margin {r.margin:.3f}: "
        f"{r.verdict.status} ({verdict_statement(r.verdict).split(':')[0]})"
    )

# %% [markdown]
# ## Scaling the gains does not move the verdict (static target)
#
# For a static target M = E diag(alpha), so C_M grows linearly with the gains:
# the margin alpha_min / C_M is the same at every scale.

# %%
scales = [0.5, 1.0, 2.0, 4.0]
large = np.array(GAIN_SETS["paper_large"])
scaled = [analyse(study, alpha=s * large, samples=N // 2)[0] for s in scales]
fig, ax = plt.subplots(figsize=(6, 3.8))
ax.plot(scales, [r.C_M for r in scaled], "o-", label="C_M (refined)")
ax.plot(scales, [s * large.min() for s in scales], "s--", label=r"$\alpha_{min}$")
ax.set_xlabel("gain scale s (x the paper's large gains)")
ax.set_ylabel("C_M and alpha_min (1/s)")
ax.legend()
print("margins:", [round(r.margin, 4) for r in scaled])

# %% [markdown]
# ## The uncertainty size and the gain ratios do
#
# The margin against the scale of the uncertainty box, for the two paper gain
# sets and for equal gains: the largest certified scale is where it crosses 1.

# %%
unc = [0.25, 0.5, 0.75, 1.0, 1.5, 2.0]
directions = {
    "paper_small": GAIN_SETS["paper_small"],
    "paper_large": GAIN_SETS["paper_large"],
    "equal": (0.2, 0.2, 0.2),
}
margins = {}
for name, alpha in directions.items():
    margins[name] = []
    for u in unc:
        s = load_study(
            STUDIES / "paper_static.toml",
            uncertainty={"scale": u},
            analysis={"samples": N // 2, "starts": 4},
        )
        margins[name].append(analyse(s, alpha=alpha)[0].margin)
fig, ax = plt.subplots(figsize=(6, 3.8))
for name, m in margins.items():
    ax.plot(unc, m, "o-", label=name)
ax.axhline(1.0, color="k", lw=0.8, ls=":", label="margin 1")
ax.set_xlabel("uncertainty scale (x the study's half-widths)")
ax.set_ylabel(r"margin $\alpha_{min} / C_M$ (ratio)")
ax.set_yscale("log")
ax.legend()


def largest_certified(m):
    ok = [u for u, x in zip(unc, m, strict=True) if x > 1]
    return max(ok) if ok else None


print({name: largest_certified(m) for name, m in margins.items()})

# %% [markdown]
# ## The Monte-Carlo success rate across the certified range
#
# The `theorem1_sweep` study: trials against the 3-D truth plant with
# quantized commands, with and without law (17), across the uncertainty
# scale. Inside the certified range every trial must meet the prediction.

# %%
sweep_study = load_study(
    STUDIES / "theorem1_sweep.toml", sweep={"analysis_samples": 2000 if QUICK else 20_000}
)
summary = run_sweep(sweep_study, tempfile.mkdtemp(), trials=10 if QUICK else 200)
plots.plot_success_rate(summary)
certified = [r.values["uncertainty_scale"] for r in summary.cells if r.prediction.certified]
converging = [
    r.values["uncertainty_scale"]
    for r in summary.cells
    if r.values["law"] and r.success_rate == 1.0
]
print("largest certified scale:", max(certified, default=None))
print("largest scale where every trial succeeded (law 17):", max(converging, default=None))

# %% [markdown]
# The bound is conservative: trials keep converging far past the certified
# range. Without law (17) they stall (the quantization breaks the SNC), whatever
# the uncertainty.

# %% [markdown]
# ## Falsification: the bracket, and the worst world found
#
# Random trials find the rare failing world by luck; `robustvt falsify`
# searches the box for it on purpose (CMA-ES over the uncertainty box and the
# initial states, each generation one batched simulation). The bracket walks
# the uncertainty scale: the least severe scale broken within the budget,
# beside the largest certified by the sampled analysis (a statement with
# confidence, not a proof). Nothing here is proved: the proved column reads
# "not computed" until a sound-bound prover is given.

# %%
BUDGET = 200 if QUICK else 2000
falsify_study = load_study(
    STUDIES / "paper_static.toml", sweep={"analysis_samples": 2000 if QUICK else 20_000}
)
walk = bracket(falsify_study, budget=BUDGET, grid=[0.5, 1.0, 2.0, 4.0] if QUICK else None, steps=4)
plots.plot_bracket(walk.to_dict(), "paper_static: bracket along the uncertainty scale")
print("not broken / broken:", walk.broken)
print("certified / not certified:", walk.certified)
for line in finding_lines(walk):  # the findings in words (robustvt.output.text)
    print(line)

# %% [markdown]
# At the least severe broken scale, the worst world CMA-ES found against the
# worst of as many random trials (the sweep's own draws): each is replayed
# from the study file a counterexample is written as.

# %%
scale = walk.broken[1] or 4.0
at_scale = load_study(
    STUDIES / "paper_static.toml",
    uncertainty={"scale": scale * falsify_study.uncertainty.scale},
    sweep={"analysis_samples": 2000 if QUICK else 20_000},
)
searched = falsify(at_scale, budget=BUDGET)
sampled = random_search(at_scale, budget=BUDGET)
for name, r in (("CMA-ES", searched), ("random", sampled)):
    print(
        f"{name}: found {r.found} ({r.failure}) after {r.simulations} simulations, "
        f"robustness {r.robustness:.3g}"
    )
worst_searched, kind = replay(counterexample_text(at_scale, searched))
worst_sampled, _ = replay(counterexample_text(at_scale, sampled))
plots.plot_counterexample(
    worst_searched,
    f"paper_static at scale {scale:.3g}: worst world found by CMA-ES (grey: worst random trial)",
    searched.allowed_band,
    kind,
    baseline=worst_sampled,
)
#
# ## Sampled against refined C_M
#
# A uniform sample misses the worst case; the worst-case search from the worst
# samples finds more, and the extreme-value fit estimates the supremum.

# %%
sizes = [500, 2000, N]
pairs = [analyse(study, samples=n)[0] for n in sizes]
fig, ax = plt.subplots(figsize=(6, 3.8))
ax.semilogx(sizes, [p.C_M_sampled for p in pairs], "o-", label="sampled maximum")
ax.semilogx(sizes, [p.C_M for p in pairs], "s-", label="after worst-case search")
ax.set_xlabel("i.i.d. samples (count)")
ax.set_ylabel("C_M (1/s)")
ax.legend()

# %% [markdown]
# ## Designed gains against Table I's
#
# The least gains (sum) whose alpha_min exceeds C_M by a decay rate of 0.02 1/s
# (LP form, constraint generation, worst-case search), with the scenario
# certificate and an independent check with a fresh seed.

# %%
made = design(
    load_study(
        STUDIES / "paper_static.toml", design={"samples": N}, analysis={"samples": N, "starts": 4}
    )
).design
designed = gains_json(made)  # gains.json: the numbers and their words
print("designed:", np.round(designed["gains"], 4), "eta", round(designed["eta"], 4))
print("Table I small:", GAIN_SETS["paper_small"], "large:", GAIN_SETS["paper_large"])
print(designed["certificate"]["statement"])
print(
    "check: C_M =",
    round(designed["check"]["C_M"], 4),
    "margin",
    round(designed["check"]["margin"], 3),
)
