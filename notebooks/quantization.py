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
# # Velocity quantization and the robust law (17)
#
# Exp 1 of the paper (Figs. 6-7): a static target, small gains, commands
# quantized to 1 cm/s per wheel and 0.028 rad/s of tilt. Without law (17) the
# error stalls away from zero; with it the error goes to zero, faster than the
# unquantized theory. Then the three quantizer modes.

# %%
from dataclasses import replace

import matplotlib.pyplot as plt
import numpy as np

from robustvt.output import plots
from robustvt.validation.experiments import EXPERIMENTS, exp1

runs = exp1()
for name, r in runs.items():
    print(
        f"{name:12s} final error {np.round(r.outcomes.final_error[0], 2)} px, "
        f"converged {r.outcomes.converged[0]}"
    )

# %%
plots.plot_errors_and_commands(
    runs["without_law"], "Exp 1 without law (17) (Fig. 6)", theory=runs["theory"]
)

# %%
plots.plot_errors_and_commands(
    runs["with_law"], "Exp 1 with law (17) (Fig. 7)", theory=runs["theory"]
)

# %% [markdown]
# ## The three quantizer modes
#
# Truncation (the paper's, error up to one step), rounding (half a step) and
# floor, each with and without law (17). Rounding alone already helps; the
# law removes the stall whatever the mode.

# %%
setting = EXPERIMENTS["exp1"]
fig, axes = plt.subplots(1, 3, figsize=(13, 3.6), sharey=True)
for ax, mode in zip(axes, ("truncate", "round", "floor"), strict=True):
    for law, style in ((False, "--"), (True, "-")):
        r = setting.run("paper_small", quantizer=replace(setting.quantizer, mode=mode, law=law))
        ax.plot(
            r.t,
            np.linalg.norm(r.error[0], axis=-1),
            style,
            label=f"law (17) {'on' if law else 'off'}",
        )
        print(f"{mode:9s} law {law!s:5s} final |Xe| = {np.linalg.norm(r.error[0, -1]):.3f} px")
    ax.set_yscale("log")
    ax.set_title(mode)
    ax.set_xlabel("time (s)")
    ax.legend()
axes[0].set_ylabel("|Xe| (px)")
fig.tight_layout()
