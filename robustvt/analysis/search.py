"""Worst-case search: the suprema's sampled maxima raised by global and local search.

C_M is the supremum of Xe' M Xe / |Xe|^2, which is Delta / |Xe|^2 wherever
c = 0; C_M^sym of lambda_max(sym M); C_N of |c|. Sampled maxima are lower
bounds of the suprema; the search from the worst samples raises them, and
stays a lower bound.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.optimize import differential_evolution, minimize

from robustvt.analysis.deficit import DeficitTerms, deficit_terms
from robustvt.seeds import child_seed
from robustvt.study.space import Samples, Space

KINDS = ("ratio", "sym", "c_norm")


# --- the constants ----------------------------------------------------------


def terms_at(space: Space, U) -> tuple[np.ndarray, DeficitTerms]:
    """Which cube points U (clipped into the region) are valid, and the terms at those."""
    samples = space.decode(np.atleast_2d(U), clip=True)
    ok = space.valid(samples)
    kept = samples if ok.all() else samples.take(ok)  # the search's points are mostly valid
    return ok, deficit_terms(kept, space.nominal, space.xbar)


def _values(space: Space, U, alpha, kind):
    """One kind of value at cube points U; -inf where invalid or at Xe = 0."""
    ok, terms = terms_at(space, U)
    values = np.full(len(ok), -np.inf)
    with np.errstate(invalid="ignore", divide="ignore"):
        found = getattr(terms, kind)(alpha)
    good = np.isfinite(found) & (np.einsum("ni,ni->n", terms.Xe, terms.Xe) > 1e-12)
    values[np.flatnonzero(ok)[good]] = found[good]
    return values


def _local_max(space: Space, u0, alpha, kind, h=1e-6, maxiter=200):
    """Maximise one kind of value over the cube from u0 (L-BFGS-B, batched FD gradient).

    The objective is scaled by its start value, so that the search does not
    depend on the scale of the gains; the best valid point seen is returned.
    """
    d = space.dim
    eye = np.eye(d)
    f_start = _values(space, np.atleast_2d(u0), alpha, kind)[0]
    scale = abs(f_start) if np.isfinite(f_start) and f_start != 0 else 1.0
    best = [f_start, np.asarray(u0, dtype=float)]

    def fun(u):
        U = np.vstack([u, np.clip(u + h * eye, 0, 1), np.clip(u - h * eye, 0, 1)])
        v = _values(space, U, alpha, kind) / scale
        f0, fp, fm = v[0], v[1 : d + 1], v[d + 1 :]
        if not np.isfinite(f0):
            return 1e6, np.zeros(d)
        if f0 * scale > best[0]:
            best[:] = [f0 * scale, u.copy()]
        step_p = np.clip(u + h, 0, 1) - u
        step_m = u - np.clip(u - h, 0, 1)
        both = np.isfinite(fp) & np.isfinite(fm) & (step_p + step_m > 0)
        grad = np.zeros(d)
        grad[both] = (fp[both] - fm[both]) / (step_p + step_m)[both]
        one = np.isfinite(fp) & ~both & (step_p > 0)
        grad[one] = (fp[one] - f0) / step_p[one]
        other = np.isfinite(fm) & ~both & ~one & (step_m > 0)
        grad[other] = (f0 - fm[other]) / step_m[other]
        return -f0, -grad

    minimize(
        fun,
        u0,
        jac=True,
        method="L-BFGS-B",
        bounds=[(0, 1)] * d,
        options={"maxiter": maxiter, "ftol": 1e-13, "gtol": 1e-10},
    )
    return best[1], best[0]


def _global_max(space: Space, starts, alpha, kind, seed, maxiter=150):
    """Differential evolution over the cube, its population seeded with the worst samples."""
    d = space.dim
    rng = np.random.default_rng(seed)
    size = max(15 * d, len(starts))
    population = np.vstack([starts, rng.random((size - len(starts), d))])
    f_scale = np.abs(_values(space, starts[:1], alpha, kind)[0]) or 1.0

    def energies(U):
        v = _values(space, U.T, alpha, kind)
        return np.where(np.isfinite(v), -v / f_scale, 1e6)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # DE warns when it stops at maxiter
        res = differential_evolution(
            energies,
            [(0, 1)] * d,
            init=population,
            maxiter=maxiter,
            tol=1e-9,
            polish=False,
            vectorized=True,
            updating="deferred",
            rng=rng,
        )
    return res.x


def search(space: Space, starts, alpha, kind: str, seed, progress=None) -> list[np.ndarray]:
    """Worst-case search for one kind of value from the worst samples ``starts`` (k, d).

    Differential evolution over the cube, its population seeded with the
    starts, then local maximisation (L-BFGS-B) from its result and from every
    start. Returns the points the searches end at (the best is among them).
    """
    found = _global_max(space, starts, alpha, kind, seed)
    points = []
    for u0 in [found, *starts]:
        points.append(_local_max(space, u0, alpha, kind)[0])
        if progress is not None:
            progress()
    return points


@dataclass
class Estimate:
    """Sampled and refined suprema of the three kinds, and where they are."""

    sampled: dict  # kind -> sampled maximum
    refined: dict  # kind -> best value found (>= sampled)
    worst_u: dict  # kind -> cube point of the best value
    values: dict  # kind -> the sampled values, for plots and the EVT fit


def estimate(
    space: Space, samples: Samples, alpha, *, starts: int = 8, seed=0, progress=None, kinds=KINDS
) -> Estimate:
    """Sampled maxima of ratio, lambda_max(sym M) and |c|, then worst-case search.

    For each kind: differential evolution over the cube, its population seeded
    with the worst samples, then local maximisation (L-BFGS-B) from its result
    and from the ``starts`` worst samples. Every point a search ends at is a
    candidate for every kind (lambda_max of sym M is never under the ratio at
    the same point).

    Parameters
    ----------
    space : Space
    samples : Samples
        Valid i.i.d. samples of ``space``.
    alpha : array_like, shape (3,)
        Gains, 1/s.
    starts : int
        Local searches per kind, from the worst samples.
    seed : int or SeedSequence
        Seed of the differential evolution.
    progress : callable, optional
        Called once after each local search.
    kinds : tuple of str
        Kinds to search, default ('ratio', 'sym', 'c_norm'); 'excess' may join.
    """
    alpha = np.asarray(alpha, dtype=float)
    terms = deficit_terms(samples, space.nominal, space.xbar)
    values = {kind: getattr(terms, kind)(alpha) for kind in kinds}
    candidates = []
    for i, kind in enumerate(kinds):
        if kind == "c_norm" and values[kind].max() == 0.0:
            continue  # c vanishes identically (no velocity or width error)
        top = samples.u[np.argsort(values[kind])[::-1][: max(starts, 1)]]
        candidates += search(
            space, top, alpha, kind, child_seed(seed, i), progress=progress
        )  # child i: the kind's search
    candidates = np.array(candidates).reshape(-1, space.dim)
    sampled, refined, worst_u = {}, {}, {}
    for kind in kinds:
        best = int(np.argmax(values[kind]))
        sampled[kind] = float(values[kind][best])
        refined[kind], worst_u[kind] = sampled[kind], samples.u[best]
        if len(candidates):
            found = _values(space, candidates, alpha, kind)
            if found.max() > sampled[kind]:
                refined[kind], worst_u[kind] = float(found.max()), candidates[int(np.argmax(found))]
    return Estimate(sampled, refined, worst_u, values)


def local_searches(study_starts: int, kinds=KINDS) -> int:
    """How many local searches :func:`estimate` runs (for progress bars)."""
    return (study_starts + 1) * len(kinds)
