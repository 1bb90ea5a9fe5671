"""The figures of a command's folder, written beside its results.

The stages return typed results; these write their figures (PNG and SVG) from
them, so that a library call computes and only the pipeline writes pictures.
"""

from __future__ import annotations

from pathlib import Path

from robustvt.output.plots import (
    plot_band_vs_bound,
    plot_counterexample,
    plot_envelopes,
    plot_success_rate,
    save,
)
from robustvt.results import SweepSummary
from robustvt.study.schema import Study
from robustvt.validation.falsify import Falsification, counterexample_stem, replay

__all__ = ["write_counterexample_figure", "write_sweep_figures"]


def write_sweep_figures(study: Study, summary: SweepSummary, out) -> None:
    """``success_rate.png``, ``band_vs_bound.png`` and ``envelopes.png`` of a sweep in ``out``.

    The envelopes are read back from the folder's ``trials.parquet``.
    """
    out = Path(out)
    save(plot_success_rate(summary), out / "success_rate.png")
    save(plot_band_vs_bound(summary), out / "band_vs_bound.png")
    import pandas as pd  # here, not at the top: start-up (cm and gains write no sweep)

    trials = pd.read_parquet(out / "trials.parquet")
    period = study.nominal.T * study.sweep.record_every
    save(plot_envelopes(trials, summary, period), out / "envelopes.png")


def write_counterexample_figure(study: Study, result: Falsification, out) -> Path:
    """The trajectory of a falsification's world, replayed from the study file it wrote.

    ``counterexample.png`` for a failure, ``nearest_miss.png`` without one; returns the path.
    """
    stem = counterexample_stem(result)
    sim, kind = replay((Path(out) / f"{stem}.toml").read_text())
    title = (
        f"{study.name}: {result.failure or 'nearest miss'} "
        f"({result.method}, {result.simulations} simulations)"
    )
    path = Path(out) / f"{stem}.png"
    save(plot_counterexample(sim, title, result.allowed_band, kind), path)
    return path
