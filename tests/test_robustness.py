"""The deficit, the robustness constants and their certificates."""

import itertools
import warnings
from pathlib import Path

import numpy as np
import pytest

from robustvt.analysis.constants import analyse, verdict
from robustvt.analysis.deficit import deficit, deficit_terms
from robustvt.analysis.statistics import (
    _gev_moments,
    evt_estimate,
    gev_fit,
    order_statistic_eps,
    samples_needed,
    scenario_eps,
)
from robustvt.model.controller import control
from robustvt.model.plant import project
from robustvt.output.text.constants import verdict_statement
from robustvt.study.schema import load_study
from robustvt.study.space import Space

STUDIES = Path(__file__).parent.parent / "studies"

EVERYTHING = """
seed = 3
[uncertainty]
fx = { rel = 0.1 }
fy = { rel = 0.1, distribution = "truncnorm" }
W = { rel = 0.1, abs = 0.5 }
dy = { abs = 2.0 }
D = { rel = 0.05 }
tilt_bias = { abs = 0.03 }
heading_bias = { abs = 0.05 }
velocity = { rel = 0.2, abs = 1.0 }
width = { rel = 0.05, abs = 0.5 }
dA = { abs = 0.01 }
dB = { rel = 0.05, abs = 0.01 }
dC = { abs = 0.3 }
[region]
x_i = [-60.0, 60.0]
y_i = [-40.0, 40.0]
d_x = [20.0, 60.0]
[target]
motion = "circle"
speed = [5.0, 15.0]
"""

SMALL = """
seed = 11
[uncertainty]
fy = { rel = 0.1 }
tilt_bias = { abs = 0.03 }
[region]
x_i = [-20.0, 20.0]
y_i = [-20.0, 20.0]
d_x = [30.0, 40.0]
phi = [-0.1, 0.1]
theta = [0.0, 0.1]
[analysis]
samples = 20000
starts = 6
"""


def test_split_equals_the_direct_deficit():
    study = load_study(EVERYTHING)
    space = Space(study)
    samples = space.draw(5000, 1)
    alpha = np.array([0.3, 0.7, 0.2])
    direct = deficit(samples, alpha, space.nominal, space.xbar)
    split = deficit_terms(samples, space.nominal, space.xbar).deficit(alpha)
    scale = np.abs(direct).max()
    np.testing.assert_allclose(split, direct, rtol=1e-9, atol=1e-9 * scale)
    # every kind of error is present, and c does not vanish
    assert (
        samples.has_direct
        and np.abs(deficit_terms(samples, space.nominal, space.xbar).c(alpha)).max() > 1
    )


def test_terms_are_affine_in_the_gains():
    study = load_study(EVERYTHING)
    space = Space(study)
    terms = deficit_terms(space.draw(500, 2), space.nominal, space.xbar)
    a, b = np.array([0.1, 0.4, 0.2]), np.array([0.5, 0.2, 0.9])
    for f in (terms.deficit, terms.quadratic):
        np.testing.assert_allclose(
            f(0.3 * a + 0.7 * b), 0.3 * f(a) + 0.7 * f(b), rtol=1e-9, atol=1e-9
        )


def test_samples_are_reproducible_and_prefix_stable():
    space = Space(load_study(EVERYTHING))
    a = space.draw(3000, 5)
    b = space.draw(70000, 5)
    np.testing.assert_array_equal(a.u, b.u[:3000])
    assert not np.array_equal(a.u, space.draw(3000, 6).u)
    assert np.all(space.valid(b))


def dense_grid_supremum(space, alpha, coarse=9, fine=9):
    """Supremum of the ratio on a two-level grid over the whole cube."""
    from robustvt.analysis.search import _values

    def best_on(levels):
        grid = np.array(list(itertools.product(*levels)))
        values = np.concatenate(
            [
                _values(space, grid[i : i + 200_000], alpha, "ratio")
                for i in range(0, len(grid), 200_000)
            ]
        )
        k = int(np.argmax(values))
        return values[k], grid[k]

    value, point = best_on([np.linspace(0, 1, coarse)] * space.dim)
    h = 1 / (coarse - 1)
    levels = [np.linspace(max(0, p - h), min(1, p + h), fine) for p in point]
    return max(value, best_on(levels)[0])


@pytest.mark.slow
def test_refined_C_M_matches_a_dense_grid_on_a_small_case():
    study = load_study(SMALL)
    space = Space(study)
    assert space.dim == 7
    alpha = study.gains.values()
    report, _ = analyse(study)
    grid = dense_grid_supremum(space, alpha)
    assert report.C_M_sampled <= grid * (1 + 1e-9)
    assert abs(report.C_M - grid) <= 0.01 * grid
    assert report.C_M >= report.C_M_sampled


def test_order_statistic_certificate_against_simulation():
    # for U(0, 1) a fresh sample exceeds the maximum m with probability 1 - m
    n, beta, reps = 100, 0.05, 40_000
    eps = order_statistic_eps(n, beta)
    rng = np.random.default_rng(np.random.SeedSequence(99))
    maxima = rng.random((reps, n)).max(axis=1)
    failures = np.mean(1 - maxima > eps)
    assert abs(failures - beta) < 4 * np.sqrt(beta * (1 - beta) / reps)
    assert samples_needed(0.01, 0.01) == 459  # docs/model.md §8: ln(1/beta) / ln(1/(1 - eps))
    assert (1 - 0.01) ** 459 <= 0.01 < (1 - 0.01) ** 458


def test_the_order_statistic_eps_solves_one_minus_eps_to_the_n_equals_beta():
    """Exactly, not within a simulation's noise: (1 - eps)^n = beta."""
    for n, beta in [(1, 0.5), (100, 0.05), (10**6, 1e-9)]:
        assert (1 - order_statistic_eps(n, beta)) ** n == pytest.approx(beta, rel=1e-9)
    assert order_statistic_eps(1, 0.5) == 0.5


def test_scenario_bound_reduces_to_the_order_statistic_for_one_variable():
    assert scenario_eps(1000, 1, 1e-3) == pytest.approx(order_statistic_eps(1000, 1e-3), rel=1e-9)
    assert scenario_eps(1000, 3, 1e-3) > scenario_eps(1000, 1, 1e-3)


def test_evt_estimate_of_a_bounded_distribution():
    rng = np.random.default_rng(np.random.SeedSequence(5))
    values = 1 - np.sqrt(rng.random(200_000))  # Beta(1, 2): supremum 1
    result = evt_estimate(values, blocks=200)
    assert result["estimate"] == pytest.approx(1.0, abs=0.03)
    assert "not a bound" in result["label"]


@pytest.mark.parametrize("case", range(6))
def test_gev_fit_is_scipys_fit(case):
    """The GEV fit written out (start, penalised likelihood, Nelder-Mead) against scipy's."""
    from scipy.stats import genextreme

    rng = np.random.default_rng(np.random.SeedSequence([11, case]))
    data = [
        lambda: 1 - np.sqrt(rng.random((200, 500))).min(axis=1),  # the C_M-like case: c > 0
        lambda: 3 + 0.1 * rng.gumbel(size=200),  # c near 0
        lambda: genextreme.rvs(-0.3, size=200, random_state=rng),  # heavy tail: skew > 0
        lambda: genextreme.rvs(0.4, loc=0.08, scale=0.003, size=200, random_state=rng),
        lambda: 0.08 * rng.random((200, 500)).max(axis=1),  # c near 1
        lambda: genextreme.rvs(0.2, loc=-1.0, scale=2.0, size=150, random_state=rng),
    ][case]()
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        expected = genextreme.fit(data)
    assert gev_fit(data) == pytest.approx(expected, rel=1e-4, abs=1e-9)
    # and the moments that start it, against scipy's
    for c in (0.5, -0.5):
        assert _gev_moments(c) == pytest.approx(genextreme.stats(c, moments="mv"), rel=1e-12)


@pytest.fixture(scope="module")
def static_reports():
    study = load_study(STUDIES / "paper_static.toml")
    return {
        "single": analyse(study, samples=20_000)[0],
        "double": analyse(study, alpha=2 * study.gains.values(), samples=20_000)[0],
    }


def test_static_target_C_N_vanishes_and_C_M_scales_with_the_gains(static_reports):
    single, double = static_reports["single"], static_reports["double"]
    assert single.C_N == 0.0 and single.C_N_sampled == 0.0
    assert double.C_M_sampled == pytest.approx(2 * single.C_M_sampled, rel=1e-12)
    assert double.C_M == pytest.approx(2 * single.C_M, rel=1e-3)
    assert double.margin == pytest.approx(single.margin, rel=1e-3)


def test_worst_case_deficit_from_the_truth_plant(static_reports):
    """Delta at the worst case, by finite differences of the 3-D projection."""
    report = static_reports["single"]
    study = load_study(STUDIES / "paper_static.toml")
    nominal = study.nominal.to_nominal()
    wc = report.worst_case
    p, sim = wc["parameters"], wc["simulation"]
    pose0, P = np.array(sim["pose0"]), np.array(sim["target_start"])
    true = dict(fx=p["fx"], fy=p["fy"], W=p["W"], dy=p["dy"])
    X, _ = project(P, pose0[:3], pose0[3], **true)
    np.testing.assert_allclose(X, wc["state"]["X"], atol=1e-9)
    alpha = np.array(report.gains)
    u, stopped = control(
        X,
        pose0[3] + p["tilt_bias"],
        pose0[2] + p["heading_bias"],
        np.zeros(3),
        alpha,
        fx=nominal.fx,
        fy=nominal.fy,
        W=nominal.W,
        dy=nominal.dy,
    )
    assert not stopped
    # the robot turns at w D^ / D: it is driven by wheel speeds made with D^
    v, w, wt = u[0], u[1] * nominal.D / p["D"], u[2]

    def image(h):
        theta = pose0[2]
        pose = pose0[:3] + h * np.array([v * np.sin(theta), v * np.cos(theta), w])
        return project(P, pose, pose0[3] + h * wt, **true)[0]

    h = 1e-5
    rate = (image(h) - image(-h)) / (2 * h)
    Xe = study.xbar - X
    delta = Xe @ (alpha * Xe) - Xe @ rate
    assert delta == pytest.approx(report.C_M * (Xe @ Xe), rel=1e-6)


def test_verdict():
    v = verdict([0.3, 0.5, 0.2], C_M=0.1, C_N=0.0)
    assert v.holds and v.margin == pytest.approx(2.0) and v.ultimate_bound == 0.0
    v = verdict([0.3, 0.5, 0.2], C_M=0.1, C_N=3.0)
    assert v.holds and v.ultimate_bound == pytest.approx(30.0)
    v = verdict([0.3, 0.5, 0.2], C_M=0.25, C_N=3.0)
    assert not v.holds and v.ultimate_bound is None and "not certified" in verdict_statement(v)
