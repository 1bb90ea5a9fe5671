"""Tests that catch wrong numbers: each kills one of the bugs planted by the audit (issue 14).

Every expected value is computed here independently: by hand, by a second
formula, or by a separate search; ``tests/mutants.py`` plants the bugs again
and checks that these tests fail.
"""

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from robustvt.analysis.constants import analyse
from robustvt.analysis.deficit import DeficitTerms
from robustvt.output.text.records import sweep_json
from robustvt.output.text.run import findings
from robustvt.study.schema import load_study
from robustvt.validation.montecarlo import Cell, summarize

STUDIES = Path(__file__).parent.parent / "studies"


def test_c_n_is_the_euclidean_norm_of_c():
    # c = c0 + (I - E) diag(alpha) dX; with E = 0, dX = 0 it is c0: |(3, 4, 12)| = 13
    n = 2
    terms = DeficitTerms(
        Xe=np.ones((n, 3)),
        M0=np.zeros((n, 3, 3)),
        E=np.zeros((n, 3, 3)),
        c0=np.array([[3.0, 4.0, 12.0], [1.0, 1.0, 1.0]]),
        dX=np.zeros((n, 3)),
    )
    np.testing.assert_allclose(terms.c_norm([1, 1, 1]), [13.0, np.sqrt(3.0)], rtol=1e-15)
    # and with the gains: E = I leaves c0; E = 0 adds diag(alpha) dX
    terms = DeficitTerms(
        Xe=np.ones((1, 3)),
        M0=np.zeros((1, 3, 3)),
        E=np.zeros((1, 3, 3)),
        c0=np.zeros((1, 3)),
        dX=np.array([[1.0, 2.0, 2.0]]),
    )
    np.testing.assert_allclose(terms.c_norm([2.0, 1.0, 2.0]), [np.sqrt(4 + 4 + 16)], rtol=1e-15)


@pytest.fixture(scope="module")
def circle_design():
    from robustvt.design.synthesis import design

    fast = {"analysis": {"samples": 20_000, "starts": 4}, "design": {"samples": 20_000}}
    study = load_study(STUDIES / "paper_circle.toml", **fast)
    return study, design(study).report


def test_the_design_searches_its_c_n_beyond_the_samples(circle_design):
    """The design's C_N at its gains is at least the worst |c| an independent analysis
    (another seed, its own search) finds there, and above the sampled maximum."""
    study, report = circle_design
    independent, _ = analyse(study, alpha=report["gains"], seed=99)
    assert independent.C_N > 1.2 * independent.C_N_sampled  # the search matters here
    assert report["C_N"] >= independent.C_N * (1 - 1e-6)
    assert report["ultimate_bound"] == pytest.approx(report["C_N"] / report["eta"], rel=1e-12)


# --- a sweep's success, its prediction, and the report ------------------------------------


def _frame(rows):
    frame = pd.DataFrame(rows, columns=["cell", "lost", "converged", "band_x", "band_y", "band_d"])
    frame["t_converge"] = np.where(frame["converged"], 1.0, np.nan)
    frame["singular_stops"] = 0
    frame["envelope"] = [np.ones(8)] * len(frame)  # |Xe| flat: nothing still falling
    return frame


SWEEP_STUDY = """
name = "planted"
[simulation]
duration = 1.0
[analysis]
samples = 2000
starts = 1
[sweep]
analysis_samples = 2000
quantization_band = 1.5
[sweep.axes]
law = [true, false]
"""


@pytest.fixture(scope="module")
def summary_by_hand():
    """Four trials per cell, their outcomes chosen by hand."""
    study = load_study(SWEEP_STUDY)
    grid = [Cell(0, {"law": True}), Cell(1, {"law": False})]
    rows = []
    for cell in (0, 1):
        rows += [
            (cell, True, False, np.nan, np.nan, np.nan),  # lost: a failure
            (cell, False, True, 0.2, 0.1, 0.0),  # converged: a success
            (cell, False, False, 0.0, 0.0, 0.0),  # within any band: a success
            (cell, False, False, 3e3, 4e3, 0.0),  # not lost, band 5000 px: a failure
        ]
    return study, sweep_json(summarize(study, grid, _frame(rows)))


def test_a_trial_that_is_not_lost_still_fails_outside_its_band(summary_by_hand):
    _, summary = summary_by_hand
    for row in summary["cells"]:
        assert row["allowed_band"] < 5e3  # the fourth trial is outside it
        assert (row["trials"], row["successes"]) == (4, 2)
        assert row["lost"] == 1 and row["band_max"] == pytest.approx(5e3)


def test_a_cell_without_law_17_is_never_certified(summary_by_hand):
    _, summary = summary_by_hand
    with_law, without = summary["cells"]
    assert with_law["prediction"]["applies"] is True
    assert without["prediction"]["applies"] is False
    assert without["prediction"]["certified"] is False
    assert without["agreement"].startswith("no claim")


def _sweep_row(values, certified, applies, trials, successes):
    prediction = SimpleNamespace(certified=certified, applies=applies, margin=0.5)
    return SimpleNamespace(
        values=values, trials=trials, successes=successes, prediction=prediction,
        vacuous=False, allowance={"source": "quantization"}, allowed_band=1.5,
    )  # fmt: skip


def test_the_report_says_when_a_certified_cell_misses():
    own = [0.1, 0.2, 0.3]
    sweep = SimpleNamespace(
        cells=[
            _sweep_row({"gains": own, "law": True}, True, True, 10, 3),
            _sweep_row({"gains": own, "law": False}, False, False, 10, 10),
        ]
    )
    cm = SimpleNamespace(refinement_gain=0.0, samples=10)
    out = findings(cm, {}, sweep, own, None)
    disagreements = [f for f in out if f.startswith("Disagreement")]
    assert len(disagreements) == 1 and "7 of 10" in disagreements[0]
    assert not any(f.startswith("Every trial") for f in out)
    assert any("Without law (17)" in f and "10 of 10" in f for f in out)
    # and when every certified trial meets it, it says that instead
    sweep.cells[0].successes = 10
    out = findings(cm, {}, sweep, own, None)
    assert not any(f.startswith("Disagreement") for f in out)
    assert "Every trial of every certified cell met the prediction." in out


@pytest.mark.slow
def test_the_cli_prints_what_the_json_says(tmp_path):
    """The text output of cm against its own --json, number by number."""
    import subprocess
    import sys

    study = str(STUDIES / "paper_static.toml")
    args = [sys.executable, "-m", "robustvt", "cm", study, "--samples", "2000"]
    text = subprocess.run(args, capture_output=True, text=True)
    data = subprocess.run([*args, "--json"], capture_output=True, text=True)
    assert text.returncode == 0 and data.returncode == 0, text.stderr + data.stderr
    report = json.loads(data.stdout)
    lines = text.stdout.splitlines()
    assert lines[0].startswith(f"study {report['study']}") and "2000 samples" in lines[0]
    c_m = next(line for line in lines if line.strip().startswith("C_M "))
    assert f"{report['C_M']:.6g}" in c_m and f"{report['C_M_sampled']:.6g}" in c_m
    c_n = next(line for line in lines if line.strip().startswith("C_N "))
    assert f"{report['C_N']:.6g}" in c_n
    assert any(report["certificate"]["statement"] in line for line in lines)


# --- paths no test took before ------------------------------------------------------------


def _small_data(n=300):
    from robustvt.analysis.deficit import deficit_terms
    from robustvt.design.synthesis import DesignData
    from robustvt.study.space import Space

    study = load_study(STUDIES / "paper_circle.toml")
    space = Space(study)
    return DesignData.from_terms(deficit_terms(space.draw(n, 7), space.nominal, space.xbar))


LOWER, UPPER = np.full(3, 0.05), np.full(3, 1.0)


def _grid(h):
    import itertools

    axis = np.arange(0.05, 1.0 + 1e-9, h)
    return np.array(list(itertools.product(axis, axis, axis)))


def test_min_bound_is_no_worse_than_a_brute_force_grid():
    from robustvt.design.synthesis import _bisect_bound

    data = _small_data()
    kwargs = {"form": "lp", "condition": "decay", "lower": LOWER, "upper": UPPER}
    best = _bisect_bound(data, {**kwargs, "working_set": 20, "add": 20})
    bounds = []
    for a in _grid(0.95 / 16):
        eta = data.decay("lp", a, "decay").min()
        if eta > 0:
            bounds.append(data.c_norm(a).max() / eta)
    grid_best = min(bounds)
    assert best <= grid_best * (1 + 2e-4)  # the optimum beats every grid point
    assert best >= 0.5 * grid_best  # and is near the grid's best, not anywhere below


def test_lmi_min_gain_under_theorem1_matches_brute_force():
    from robustvt.design.synthesis import generate

    data = _small_data()
    eta = 0.05
    gen = generate(
        data,
        objective="min-gain",
        form="lmi",
        condition="theorem1",
        lower=LOWER,
        upper=UPPER,
        eta=eta,
        working_set=20,
        add=20,
    )
    alpha = gen.solution.alpha
    # by hand: alpha_min - max_n lambda_max(sym M_n(alpha)) >= eta
    M = data.terms.M(alpha)
    lam = np.linalg.eigvalsh(0.5 * (M + np.swapaxes(M, 1, 2)))[:, -1]
    assert alpha.min() - lam.max() >= eta - 1e-6
    h = 0.95 / 16
    grid = _grid(h)
    feasible = np.array([data.decay("lmi", a, "theorem1").min() >= eta for a in grid])
    best = grid[feasible].sum(axis=1).min()
    assert best - 3 * h <= alpha.sum() <= best + 1e-6


TINY = """
name = "tiny"
seed = 5
[simulation]
duration = 2.0
[sweep]
trials = 6
chunk = 2
analysis_samples = 500
[sweep.axes]
law = [true, false]
"""


def _trials(out):
    frame = pd.read_parquet(Path(out) / "trials.parquet")
    return frame.sort_values(["cell", "trial"]).reset_index(drop=True)


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    from robustvt.validation.montecarlo import run_sweep

    out = tmp_path_factory.mktemp("straight") / "out"
    run_sweep(load_study(TINY), out)
    return _trials(out)


def test_a_scheduler_given_by_address_gives_the_same_trials(tmp_path, straight):
    from dask.distributed import LocalCluster

    from robustvt.validation.montecarlo import run_sweep

    with LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        run_sweep(load_study(TINY), tmp_path / "out", scheduler=cluster.scheduler_address)
    pd.testing.assert_frame_equal(_trials(tmp_path / "out"), straight)


def test_a_sweep_resumed_after_failed_chunks_equals_a_straight_run(tmp_path, straight, monkeypatch):
    from robustvt.validation import montecarlo

    real = montecarlo.run_chunk

    def failing(text, cell, first, count, seed):
        if (cell.index, first) in ((0, 2), (1, 4)):
            raise RuntimeError("planted fault")
        return real(text, cell, first, count, seed)

    monkeypatch.setattr(montecarlo, "run_chunk", failing)
    summary = montecarlo.run_sweep(load_study(TINY), tmp_path / "out").to_dict()
    assert sorted((f["cell"], f["first_trial"]) for f in summary["failures"]) == [(0, 2), (1, 4)]
    assert len(_trials(tmp_path / "out")) == 8
    monkeypatch.setattr(montecarlo, "run_chunk", real)
    summary = montecarlo.run_sweep(load_study(TINY), tmp_path / "out", resume=True).to_dict()
    assert summary["failures"] == []
    pd.testing.assert_frame_equal(_trials(tmp_path / "out"), straight)


def test_saturations_bound_the_wheels_and_the_tilt():
    from robustvt.model.parameters import Quantizer
    from robustvt.model.simulation import simulate

    wheel_max, tilt = 3.0, (-0.05, 0.02)
    D = 30.0
    result = simulate(
        n_steps=200,
        quantizer=Quantizer(wheel_max=wheel_max, tilt_range=tilt),
        alpha="paper_large",
    )
    v, w = result.command[0, :-1, 0], result.command[0, :-1, 1]
    assert np.abs(v - w * D / 2).max() > 2 * wheel_max  # the saturation binds
    va, wa = result.applied[0, :-1, 0], result.applied[0, :-1, 1]
    left, right = va - wa * D / 2, va + wa * D / 2
    assert np.abs(left).max() <= wheel_max + 1e-12 and np.abs(right).max() <= wheel_max + 1e-12
    assert np.isclose(np.abs(np.concatenate([left, right])).max(), wheel_max)
    phi = result.pose[0, :, 3]
    assert phi.min() >= tilt[0] - 1e-15 and phi.max() <= tilt[1] + 1e-15
    assert np.isclose(phi.min(), tilt[0]) or np.isclose(phi.max(), tilt[1])
