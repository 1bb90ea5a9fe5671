"""The vectorised CMA-ES against the ``cma`` package, its reference implementation."""

from __future__ import annotations

import statistics

import cma
import numpy as np
import pytest

from robustvt.validation.cmaes import CMAES


def sphere(X):
    return np.einsum("ij,ij->i", X, X)


def rotated_ellipsoid(n, seed=5):
    """sum_i 10^(6 i / (n - 1)) (R x)_i^2: condition 1e6, axes not the coordinates."""
    R = np.linalg.qr(np.random.default_rng(seed).standard_normal((n, n)))[0]
    scale = 10.0 ** (6 * np.arange(n) / (n - 1))
    return lambda X: ((X @ R.T) ** 2 * scale).sum(axis=1)


def cigar(X):
    """x_0^2 + 1e6 sum_(i>0) x_i^2: one long axis, which the rank-one update learns."""
    return X[:, 0] ** 2 + 1e6 * np.einsum("ij,ij->i", X[:, 1:], X[:, 1:])


def evaluations_to(f, n, popsize, seed, *, package, target=1e-10, budget=60_000):
    """Evaluations until the population's best value is below target (None: budget spent)."""
    rng = np.random.default_rng(seed)
    x0 = np.ones(n)
    if package:
        es = cma.CMAEvolutionStrategy(
            x0,
            0.5,
            {
                "popsize": popsize,
                "seed": np.nan,
                "randn": lambda *shape: rng.standard_normal(shape),
                "verbose": -9,
                "tolfun": 0.0,
            },
        )
    else:
        es = CMAES(x0, 0.5, popsize, rng, tolfun=0.0)
    spent = 0
    while spent < budget:
        X = np.array(es.ask())
        values = f(X)
        spent += popsize
        if values.min() < target:
            return spent
        if package:
            es.tell(list(X), list(values))
        else:
            es.tell(values)
    return None


@pytest.mark.parametrize(
    ("name", "n", "popsize"),
    [("sphere", 10, 10), ("sphere", 10, 64), ("ellipsoid", 8, 16), ("cigar", 10, 10)],
)
def test_converges_as_fast_as_the_cma_package(name, n, popsize):
    # the sphere needs the step size to shrink by ten orders (step-size adaptation);
    # the rotated ellipsoid needs the covariance to learn its axes (without it, the
    # evaluations grow with the condition number, 1e6, not its log); the cigar's long
    # axis is learnt by the evolution path pc, and measured in C's metric by ps
    f = {"sphere": sphere, "ellipsoid": rotated_ellipsoid(n), "cigar": cigar}[name]
    ours = [evaluations_to(f, n, popsize, s, package=False) for s in range(3)]
    theirs = [evaluations_to(f, n, popsize, s, package=True) for s in range(3)]
    assert None not in ours and None not in theirs
    assert statistics.median(ours) <= 1.25 * statistics.median(theirs)


def test_a_seed_gives_one_run():
    def run(seed):
        es = CMAES(np.full(4, 0.5), 0.3, 8, np.random.default_rng(seed))
        points = []
        for _ in range(5):
            X = es.ask()
            points.append(X)
            es.tell(sphere(X - 0.2))
        return np.concatenate(points)

    assert np.array_equal(run(1), run(1))
    assert not np.array_equal(run(1), run(2))


def test_the_first_population_is_centred_and_isotropic():
    es = CMAES(np.array([1.0, -2.0, 3.0]), 0.1, 20_000, np.random.default_rng(0))
    X = es.ask()
    np.testing.assert_allclose(X.mean(axis=0), [1.0, -2.0, 3.0], atol=5e-3)
    np.testing.assert_allclose(np.cov(X.T), 0.01 * np.eye(3), atol=5e-4)


def test_random_selection_leaves_the_covariance_unbiased():
    # values that ignore the points: E[C'] = (1 - c1 - cmu sum w) C + c1 E[pc pc'] +
    # cmu sum w C (each rank, negative ones rescaled, has E[w y y'] = w C), and from
    # pc = 0, E[pc pc'] = cc (2 - cc) C, so E[C'] = (1 - c1 + c1 cc (2 - cc)) C. h_sigma,
    # which keeps the longest steps out of pc, lowers that by a part of c1 cc (2 - cc)
    rng = np.random.default_rng(0)
    after = []
    for _ in range(4000):
        es = CMAES(np.zeros(3), 1.0, 6, rng)
        es.ask()
        es.tell(rng.random(6))
        after.append(es.C)
    after = np.array(after)
    mean, se = after.mean(axis=0), after.std(axis=0) / np.sqrt(len(after))
    expected = 1 - es.c1 + es.c1 * es.cc * (2 - es.cc)
    h_sigma_share = 0.2 * es.c1 * es.cc * (2 - es.cc)
    assert np.all(np.diag(mean) > expected - h_sigma_share - 4 * np.diag(se))
    assert np.all(np.diag(mean) < expected + 4 * np.diag(se))
    off = ~np.eye(3, dtype=bool)
    assert np.all(np.abs(mean[off]) < 4 * se[off])


def test_the_step_size_grows_on_a_slope_and_shrinks_at_an_optimum():
    # cumulative step-size adaptation: steps that agree lengthen the path (linear f),
    # steps that cancel shorten it (at the sphere's optimum)
    slope = CMAES(np.zeros(5), 1.0, 10, np.random.default_rng(0))
    bowl = CMAES(np.zeros(5), 1.0, 10, np.random.default_rng(0))
    for _ in range(30):
        slope.tell(slope.ask()[:, 0])
        bowl.tell(sphere(bowl.ask()))
    assert slope.sigma > 10.0
    assert bowl.sigma < 0.1


def test_stops_with_a_reason():
    flat = CMAES(np.zeros(3), 1.0, 8, np.random.default_rng(0))
    for _ in range(3):
        flat.tell(np.zeros(8) + 0.0 * flat.ask()[:, 0])
    assert flat.stop() == "flatfitness"
    bowl = CMAES(np.ones(3), 0.5, 8, np.random.default_rng(0), tolfun=1e-6)
    for _ in range(2000):
        if bowl.stop():
            break
        bowl.tell(sphere(bowl.ask()))
    assert bowl.stop() == "tolfun"
    assert sphere(bowl.mean[None])[0] < 1e-4


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"x0": [0.0]}, "x0"),
        ({"sigma0": 0.0}, "sigma0"),
        ({"popsize": 1}, "popsize"),
    ],
)
def test_bad_arguments_name_their_field(kwargs, field):
    args = {"x0": [0.0, 0.0], "sigma0": 1.0, "popsize": 4, "rng": np.random.default_rng(0)}
    with pytest.raises(ValueError, match=f"^{field}:"):
        CMAES(**{**args, **kwargs})


def test_tell_wants_the_values_of_the_points_asked_for():
    es = CMAES(np.zeros(2), 1.0, 4, np.random.default_rng(0))
    with pytest.raises(RuntimeError, match="tell"):
        es.tell(np.zeros(4))
    es.ask()
    with pytest.raises(ValueError, match="values"):
        es.tell(np.zeros(3))
