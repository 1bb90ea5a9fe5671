"""Every figure: axis labels with units, and a legend where there is more than one line."""

import matplotlib
import numpy as np
import pytest
from conftest import as_fields

matplotlib.use("Agg")

from robustvt.output import plots
from robustvt.validation.experiments import EXPERIMENTS, exp1, exp2


def check(fig):
    assert plots.figure_problems(fig) == []
    plots.plt.close(fig)


def test_figure_problems_finds_missing_units_and_legends():
    fig, ax = plots.plt.subplots()
    ax.plot([0, 1])
    ax.plot([1, 0])
    ax.set_xlabel("time")
    problems = plots.figure_problems(fig)
    assert len(problems) == 3  # x without unit, no y label, no legend
    plots.plt.close(fig)


@pytest.fixture(scope="module")
def runs():
    from dataclasses import replace

    return exp1(replace(EXPERIMENTS["exp1"], duration=5.0)), exp2(
        replace(EXPERIMENTS["exp2"], duration=5.0)
    )


def test_experiment_figures(runs):
    one, two = runs
    check(plots.plot_errors_and_commands(one["with_law"], "t", theory=one["theory"]))
    check(plots.plot_tracking(two["small_gains"], "t", unquantized=two["small_gains_unquantized"]))


def test_analysis_figures():
    report = {
        "C_M_sampled": 0.1,
        "C_M": 0.12,
        "verdict": {"alpha_min": 0.2},
        "evt_estimate": {"estimate": 0.13},
        "study": "s",
        "gains": [0.2, 0.3, 0.4],
    }
    check(
        plots.plot_ratio_distribution(np.random.default_rng(0).normal(size=500), as_fields(report))
    )
    row = {"eta": 0.1, "sum": 1.0, "ultimate_bound": 5.0}
    front = {
        "front": [row, {**row, "eta": 0.2, "sum": 2.0, "ultimate_bound": 3.0}],
        "paper": {"paper_small": {**row, "eta": -0.01}, "paper_large": row},
    }
    check(plots.plot_pareto(front, "t"))


def test_sweep_figures():
    import pandas as pd

    cells = []
    for i, scale in enumerate((0.5, 1.0)):
        cells.append(
            {
                "cell": i,
                "values": {"uncertainty_scale": scale, "law": True},
                "success_rate": 1.0,
                "ci_low": 0.9,
                "ci_high": 1.0,
                "band_median": 1.0,
                "band_max": 2.0,
                "prediction": {"certified": i == 0, "ultimate_bound": 4.0, "applies": True},
                "allowed_band": 5.5,
            }
        )
    summary = as_fields(
        {
            "study": "s",
            "axes": {"uncertainty_scale": [0.5, 1.0], "law": [True]},
            "cells": cells,
        }
    )
    check(plots.plot_success_rate(summary))
    check(plots.plot_band_vs_bound(summary))
    trials = pd.DataFrame({"cell": [0, 0, 1], "envelope": list(np.ones((3, 20)))})
    check(plots.plot_envelopes(trials, summary, 0.5))
