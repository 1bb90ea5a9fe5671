"""The worst-case search in lockstep (issue 22): the same climbs, batched, and what shares.

The climbs of :func:`robustvt.analysis.search.local_maxima` are held to
scipy's own ``minimize(method='L-BFGS-B')`` on the objective the search had
before it was batched (written out here, an independent driver); the
evolution to never losing its best; the sweep's shared analyses and the
advice's budget to what they promise.
"""

import numpy as np
import pytest
from scipy.optimize import minimize

from robustvt.analysis import search
from robustvt.design import advice
from robustvt.seeds import child_seed
from robustvt.study.schema import load_study
from robustvt.study.space import Space
from robustvt.validation import montecarlo


@pytest.fixture(scope="module")
def static():
    study = load_study("paper_static")
    space = Space(study)
    samples = space.draw(2000, child_seed(study.seed, 0))
    return study, space, samples


def _scipy_climb(space, u0, alpha, kind, h=1e-6):
    """The search's climb before issue 22: scipy's minimize calling the objective point by point."""
    d = space.dim
    eye = np.eye(d)
    f_start = search._values(space, np.atleast_2d(u0), alpha, kind)[0]
    scale = abs(f_start) if np.isfinite(f_start) and f_start != 0 else 1.0
    best = [f_start]

    def fun(u):
        U = np.vstack([u, np.clip(u + h * eye, 0, 1), np.clip(u - h * eye, 0, 1)])
        v = search._values(space, U, alpha, kind) / scale
        f0, fp, fm = v[0], v[1 : d + 1], v[d + 1 :]
        if not np.isfinite(f0):
            return 1e6, np.zeros(d)
        best[0] = max(best[0], f0 * scale)
        step_p, step_m = np.clip(u + h, 0, 1) - u, u - np.clip(u - h, 0, 1)
        both = np.isfinite(fp) & np.isfinite(fm) & (step_p + step_m > 0)
        grad = np.zeros(d)
        grad[both] = (fp[both] - fm[both]) / (step_p + step_m)[both]
        one = np.isfinite(fp) & ~both & (step_p > 0)
        grad[one] = (fp[one] - f0) / step_p[one]
        other = np.isfinite(fm) & ~both & ~one & (step_m > 0)
        grad[other] = (f0 - fm[other]) / step_m[other]
        return -f0, -grad

    options = {"maxiter": 200, "ftol": 1e-13, "gtol": 1e-10}
    minimize(fun, u0, jac=True, method="L-BFGS-B", bounds=[(0, 1)] * d, options=options)
    return best[0]


@pytest.mark.parametrize("kind", ["ratio", "sym"])
def test_a_climb_alone_is_scipys_l_bfgs_b(static, kind):
    study, space, samples = static
    alpha = study.gains.values()
    values = getattr(search.deficit_terms(samples, space.nominal, space.xbar), kind)(alpha)
    u0 = samples.u[int(np.argmax(values))]
    _, found = search.local_maxima(space, [u0], [kind], alpha)[0]
    assert found == _scipy_climb(space, u0, alpha, kind)
    assert found > values.max()  # the climb went somewhere


def test_climbs_in_lockstep_are_the_climbs_alone(static):
    study, space, samples = static
    alpha = study.gains.values()
    terms = search.deficit_terms(samples, space.nominal, space.xbar)
    starts, kinds = [], []
    for kind in ("ratio", "sym", "c_norm"):
        top = np.argsort(getattr(terms, kind)(alpha))[::-1][:2]
        starts += list(samples.u[top])
        kinds += [kind] * 2
    ticks = []
    together = search.local_maxima(space, starts, kinds, alpha, progress=lambda: ticks.append(1))
    assert len(ticks) == len(starts)  # progress once per climb
    for (u, f), u0, kind in zip(together, starts, kinds, strict=True):
        _, alone = search.local_maxima(space, [u0], [kind], alpha)[0]
        # a row's value may differ in the last bit with the batch around it (BLAS)
        assert f == pytest.approx(alone, rel=1e-9, abs=1e-12)
        assert search._values(space, [u], alpha, kind)[0] == pytest.approx(f, rel=1e-12)


def test_the_evolution_keeps_its_best_and_beats_its_starts(static):
    study, space, samples = static
    alpha = study.gains.values()
    values = search.deficit_terms(samples, space.nominal, space.xbar).ratio(alpha)
    top = samples.u[np.argsort(values)[::-1][:4]]
    run = search._Evolution(top, "ratio", child_seed(1, 2), space.dim)
    best = -np.inf
    while not run.done:
        points = run.ask()
        assert points.min() >= 0 and points.max() <= 1
        run.tell(search._values(space, points, alpha, "ratio"))
        now = -run.energy.min() * run.scale
        assert now >= best
        best = now
    assert best >= values.max()
    assert search._values(space, [run.best], alpha, "ratio")[0] == pytest.approx(best, rel=1e-12)


def test_donors_differ_from_each_other_and_from_their_member():
    run = search._Evolution(np.full((1, 3), 0.5), "ratio", 0, 3)
    run.energy = np.arange(len(run.population), dtype=float)
    rng = np.random.default_rng(0)
    p = len(run.population)
    for _ in range(20):  # the draws of ask(), repeated with the same generator
        members = np.arange(p)
        r0 = rng.integers(0, p - 1, p)
        r0 += r0 >= members
        r1 = rng.integers(0, p - 2, p)
        low, high = np.minimum(members, r0), np.maximum(members, r0)
        r1 += r1 >= low
        r1 += r1 >= high
        assert np.all(r0 != members) and np.all(r1 != members) and np.all(r1 != r0)
        assert r0.max() < p and r1.max() < p
    run.ask()  # and ask() itself runs


def test_one_blas_thread_restores_the_count():
    libs = search._openblas_libraries()
    before = [get() for _, get in libs]
    with search.one_blas_thread():
        assert all(get() == 1 for _, get in libs)
    assert [get() for _, get in libs] == before


def test_cells_that_share_a_world_share_an_analysis():
    study = load_study("theorem1_sweep")
    grid = montecarlo.cells(study)
    keys = [montecarlo.analysis_key(montecarlo.cell_study(study, c.values)[0]) for c in grid]
    by_scale = {}
    for cell, key in zip(grid, keys, strict=True):
        by_scale.setdefault(cell.values["uncertainty_scale"], set()).add(key)
    assert all(len(k) == 1 for k in by_scale.values())  # law on or off: one analysis
    assert len(set(keys)) == len(by_scale)  # another box: another analysis


def test_with_latency_the_quantizer_is_part_of_the_analysis():
    study = load_study("latency")
    a, _ = montecarlo.cell_study(study, {"latency": 2, "tilt_step": 0.028})
    b, _ = montecarlo.cell_study(study, {"latency": 2, "tilt_step": 0.05})
    c, _ = montecarlo.cell_study(study, {"latency": 0, "tilt_step": 0.028})
    d, _ = montecarlo.cell_study(study, {"latency": 0, "tilt_step": 0.05})
    assert montecarlo.analysis_key(a) != montecarlo.analysis_key(b)
    assert montecarlo.analysis_key(c) == montecarlo.analysis_key(d)


def test_the_advice_stops_at_its_budget_and_says_what_it_skipped():
    study = load_study(
        "paper_static", analysis={"samples": 400, "advice_samples": 200, "advice_seconds": 1e-9}
    )
    cm = advice.analyse(study)[0]
    seen = []
    out = advice.advise(study, cm, progress=seen.append)
    b = out["budget"]
    assert not b["complete"] and "sensitivity" in b["skipped"] and b["samples"] == 200
    assert out["sensitivity"] is None and out["certified_scale"] is None and out["next"] == []
    assert seen == []  # nothing started past the budget


@pytest.mark.slow  # some fifteen analyses: 10 s idle, minutes on a busy machine
def test_the_advice_within_its_budget_runs_at_its_samples():
    study = load_study("paper_static", analysis={"samples": 400, "advice_samples": 200})
    cm = advice.analyse(study)[0]
    seen = []
    out = advice.advise(study, cm, progress=seen.append)
    assert out["budget"]["complete"] and out["budget"]["steps"] == len(seen) > 0
    assert out["sensitivity"]["samples"] == 200
    assert all(text.startswith("advice: ") for text in seen)
