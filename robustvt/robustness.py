"""The deficit Delta, the robustness constants C_M and C_N, and their certificates.

For a sample s (true parameters, true state, what the controller measured),

    Delta = Xe' diag(alpha) Xe - Xe' (A X + B u + C)       (true A, B, C)

so that V' = -Xe' diag(alpha) Xe + Delta (docs/model.md §5). It splits
exactly into Xe' M Xe + c' Xe with, for E = I - B B^^-1 and the measurement
error dX = X^ - X,

    M = (A - A^) + E K,
    c = -[(A - A^) Xbar + (C - C^) + E (A^ Xbar + C^) - (I - E) K dX].

(The paper states the split for model errors alone, dX = 0; the last term
extends it to the width-measurement error.) Both are affine in alpha:
M = M0 + E diag(alpha), c = c0 + (I - E) diag(alpha) dX.

C_M is the supremum of Xe' M Xe / |Xe|^2, which is Delta / |Xe|^2 wherever
c = 0; C_M^sym of lambda_max(sym M); C_N of |c|. Sampled maxima are lower
bounds of the suprema; the local search from the worst samples raises them.
"""

from __future__ import annotations

import math
import types
import warnings
from dataclasses import dataclass

import numba
import numpy as np
from scipy.optimize import differential_evolution, minimize
from scipy.stats import genextreme

from . import parameters
from .control import control
from .errors import InputError
from .model import interaction, interaction_entries
from .parameters import Nominal
from .quantities import (
    D_,
    DY,
    FX,
    FY,
    HEADING_BIAS,
    TILT_BIAS,
    W_,
    WIDTH_ABS,
    WIDTH_REL,
    columns,
    truth_columns,
)
from .results import Constants, Verdict
from .uncertainty import Samples, Space, child_seed

__all__ = [
    "DeficitTerms",
    "analyse",
    "deficit",
    "deficit_terms",
    "estimate",
    "evt_estimate",
    "order_statistic_eps",
    "samples_needed",
    "scenario_eps",
    "search",
    "terms_at",
    "verdict",
    "worst_case",
]

KINDS = ("ratio", "sym", "c_norm")


def true_model(samples: Samples, nominal: Nominal):
    """True A, B, C at the samples' true states, with the direct perturbations.

    The robot takes wheel speeds made with the nominal wheel base, so its
    turn rate is w D^ / D: the true B acts on (v, w D^ / D, w_t).
    """
    A, B, C = interaction(
        samples.X,
        samples.phi,
        samples.theta,
        samples.V,
        fx=samples.fx,
        fy=samples.fy,
        W=samples.W,
        dy=samples.dy,
    )
    A = A.copy()
    A[:, 0, 0] += samples.dA[:, 0]
    A[:, 2, 2] += samples.dA[:, 0]
    A[:, 1, 1] += samples.dA[:, 1]
    B = B * (1 + samples.dB_rel) + samples.dB_abs
    B[:, :, 1] *= (nominal.D / samples.D)[:, None]
    return A, B, C + samples.dC


def image_rate(samples, alpha, nominal, xbar, *, with_B=False):
    """X' = A X + B u + C per sample (true A, B, C; u the controller's command), px/s.

    Returns shape (n, 3); with ``with_B`` also the true B, shape (n, 3, 3).
    """
    V_hat = samples.V * (1 + samples.velocity_rel) + samples.velocity_abs
    u, _ = control(
        samples.measured,
        samples.phi + samples.tilt_bias,
        samples.theta + samples.heading_bias,
        V_hat,
        np.asarray(alpha, dtype=float),
        fx=nominal.fx,
        fy=nominal.fy,
        W=nominal.W,
        dy=nominal.dy,
        Xbar=xbar,
        sigma_min=0.0,
    )
    A, B, C = true_model(samples, nominal)
    rate = np.einsum("nij,nj->ni", A, samples.X) + np.einsum("nij,nj->ni", B, u) + C
    return (rate, B) if with_B else rate


def deficit(samples: Samples, alpha, nominal: Nominal, xbar) -> np.ndarray:
    """Delta computed directly from the true rates under the controller's command.

    Returns shape (n,).
    """
    alpha = np.asarray(alpha, dtype=float)
    rate = image_rate(samples, alpha, nominal, xbar)
    Xe = xbar - samples.X
    return np.einsum("ni,ni->n", Xe, alpha * Xe) - np.einsum("ni,ni->n", Xe, rate)


@dataclass
class DeficitTerms:
    """Delta = Xe' M Xe + c' Xe per sample, with M and c affine in the gains.

    Attributes
    ----------
    Xe : (n, 3) true error Xbar - X, px.
    M0, E : (n, 3, 3); M(alpha) = M0 + E diag(alpha).
    c0 : (n, 3); c(alpha) = c0 + (I - E) diag(alpha) dX.
    dX : (n, 3) measurement error X^ - X, px.
    """

    Xe: np.ndarray
    M0: np.ndarray
    E: np.ndarray
    c0: np.ndarray
    dX: np.ndarray

    def __len__(self):
        return len(self.Xe)

    def take(self, index) -> DeficitTerms:
        """The terms of the samples at ``index`` (an index array, mask or slice)."""
        return DeficitTerms(**{k: np.asarray(v)[index] for k, v in vars(self).items()})

    @classmethod
    def concatenate(cls, parts) -> DeficitTerms:
        return cls(**{k: np.concatenate([vars(p)[k] for p in parts]) for k in vars(parts[0])})

    def M(self, alpha) -> np.ndarray:
        return self.M0 + self.E * np.asarray(alpha, dtype=float)[..., None, :]

    def c(self, alpha) -> np.ndarray:
        alpha = np.asarray(alpha, dtype=float)
        return self.c0 + self.dX * alpha - np.einsum("nij,nj->ni", self.E, alpha * self.dX)

    def quadratic_coefficients(self) -> tuple[np.ndarray, np.ndarray]:
        """(q0, g) with Xe' M(alpha) Xe = q0 + g . alpha; shapes (n,), (n, 3)."""
        q0 = np.einsum("ni,nij,nj->n", self.Xe, self.M0, self.Xe)
        g = np.einsum("ni,nij->nj", self.Xe, self.E) * self.Xe
        return q0, g

    def quadratic(self, alpha) -> np.ndarray:
        q0, g = self.quadratic_coefficients()
        return q0 + g @ np.asarray(alpha, dtype=float)

    def deficit(self, alpha) -> np.ndarray:
        return self.quadratic(alpha) + np.einsum("ni,ni->n", self.c(alpha), self.Xe)

    def ratio(self, alpha) -> np.ndarray:
        """Xe' M Xe / |Xe|^2, whose supremum is C_M."""
        return self.quadratic(alpha) / np.einsum("ni,ni->n", self.Xe, self.Xe)

    def sym(self, alpha) -> np.ndarray:
        """lambda_max(sym M), whose supremum is C_M^sym."""
        return _sym_lambda_max(self.M(alpha))

    def c_norm(self, alpha) -> np.ndarray:
        """|c|, whose supremum is C_N."""
        return np.linalg.norm(self.c(alpha), axis=-1)

    def excess(self, alpha) -> np.ndarray:
        """Xe' (M - diag(alpha)) Xe / |Xe|^2: minus the decay rate in Xe's direction."""
        Xe2 = self.Xe**2
        return (self.quadratic(alpha) - Xe2 @ np.asarray(alpha, float)) / Xe2.sum(axis=-1)

    def sym_excess(self, alpha) -> np.ndarray:
        """lambda_max(sym M - diag(alpha)): minus the decay rate in every direction."""
        return _sym_lambda_max(self.M(alpha) - np.diag(np.asarray(alpha, dtype=float)))


def deficit_terms(samples: Samples, nominal: Nominal, xbar) -> DeficitTerms:
    """The split of Delta into M and c for a batch of samples (compiled, parallel)."""
    n = len(samples)
    out = {k: np.empty((n, 3, 3)) for k in ("M0", "E")} | {
        k: np.empty((n, 3)) for k in ("Xe", "c0", "dX")
    }
    _terms_kernel(
        samples.X,
        samples.phi,
        samples.theta,
        samples.V,
        samples.truth().table(n, nominal),
        samples.velocity_rel,
        samples.velocity_abs,
        samples.dA,
        samples.dB_rel,
        samples.dB_abs,
        samples.dC,
        samples.delay,
        np.array([nominal.fx, nominal.fy, nominal.W, nominal.dy, nominal.D]),
        np.asarray(xbar, dtype=float),
        out["Xe"],
        out["M0"],
        out["E"],
        out["c0"],
        out["dX"],
    )
    return DeficitTerms(**out)


def _terms_loop(
    X, phi, theta, V, p, vrel, vabs, dA, dBr, dBa, dC, delay, nom, xbar, Xe, M0, E, c0, dX
):
    # No allocation in the loop: M0[k] and E[k] serve as scratch for B, B^^-1.
    for k in numba.prange(X.shape[0]):
        x, y, d = X[k, 0], X[k, 1], X[k, 2]
        v1, v2, v3 = V[k, 0], V[k, 1], V[k, 2]
        e = interaction_entries(
            x, y, d, phi[k], theta[k], v1, v2, v3, p[k, FX], p[k, FY], p[k, W_], p[k, DY]
        )
        # the measurement: the latency's delay (docs/model.md §11), then the width error
        xm, ym = x + delay[k, 0], y + delay[k, 1]
        dm = (d + delay[k, 2]) * (1.0 + p[k, WIDTH_REL]) + p[k, WIDTH_ABS]
        h = interaction_entries(
            xm,
            ym,
            dm,
            phi[k] + p[k, TILT_BIAS],
            theta[k] + p[k, HEADING_BIAS],
            V[k, 0] * (1.0 + vrel[k, 0]) + vabs[k, 0],
            V[k, 1] * (1.0 + vrel[k, 1]) + vabs[k, 1],
            V[k, 2] * (1.0 + vrel[k, 2]) + vabs[k, 2],
            nom[0],
            nom[1],
            nom[2],
            nom[3],
        )
        a = (e[0] + dA[k, 0], e[1] + dA[k, 1], e[0] + dA[k, 0])
        C = (e[11] + dC[k, 0], e[12] + dC[k, 1], dC[k, 2])
        ah = (h[0], h[1], h[0])
        Ch = (h[11], h[12], 0.0)
        dx = (xm - x, ym - y, dm - d)
        for i in range(3):
            for j in range(3):
                M0[k, i, j] = e[2 + 3 * i + j] * (1.0 + dBr[k, i, j]) + dBa[k, i, j]
            M0[k, i, 1] *= nom[4] / p[k, D_]  # wheel speeds made with the nominal D
        # B^^-1 by the adjugate
        h11, h12, h13, h21, h22, h23, h31, h32, h33 = h[2:11]
        det = (
            h11 * (h22 * h33 - h23 * h32)
            - h12 * (h21 * h33 - h23 * h31)
            + h13 * (h21 * h32 - h22 * h31)
        )
        E[k, 0, 0], E[k, 0, 1], E[k, 0, 2] = (
            h22 * h33 - h23 * h32,
            h13 * h32 - h12 * h33,
            h12 * h23 - h13 * h22,
        )
        E[k, 1, 0], E[k, 1, 1], E[k, 1, 2] = (
            h23 * h31 - h21 * h33,
            h11 * h33 - h13 * h31,
            h13 * h21 - h11 * h23,
        )
        E[k, 2, 0], E[k, 2, 1], E[k, 2, 2] = (
            h21 * h32 - h22 * h31,
            h12 * h31 - h11 * h32,
            h11 * h22 - h12 * h21,
        )
        # E = I - B B^^-1, row by row into M0[k] (row i of B is not needed afterwards)
        for i in range(3):
            r0 = (
                M0[k, i, 0] * E[k, 0, 0] + M0[k, i, 1] * E[k, 1, 0] + M0[k, i, 2] * E[k, 2, 0]
            ) / det
            r1 = (
                M0[k, i, 0] * E[k, 0, 1] + M0[k, i, 1] * E[k, 1, 1] + M0[k, i, 2] * E[k, 2, 1]
            ) / det
            r2 = (
                M0[k, i, 0] * E[k, 0, 2] + M0[k, i, 1] * E[k, 1, 2] + M0[k, i, 2] * E[k, 2, 2]
            ) / det
            M0[k, i, 0], M0[k, i, 1], M0[k, i, 2] = -r0, -r1, -r2
            M0[k, i, i] += 1.0
        for i in range(3):
            Xe[k, i] = xbar[i] - X[k, i]
            dX[k, i] = dx[i]
            Ed = 0.0
            Ea = 0.0
            for j in range(3):
                E[k, i, j] = M0[k, i, j]
                M0[k, i, j] *= ah[j]
                Ed += E[k, i, j] * (ah[j] * xbar[j] + Ch[j])
                Ea += E[k, i, j] * ah[j] * dx[j]
            M0[k, i, i] += a[i] - ah[i]
            c0[k, i] = -((a[i] - ah[i]) * xbar[i] + C[i] - Ch[i] + Ed) + ah[i] * dx[i] - Ea


def _sym_loop(M):
    """Largest eigenvalue of sym(M) per 3 x 3 matrix, in closed form (Smith 1961)."""
    out = np.empty(M.shape[0])
    for k in numba.prange(M.shape[0]):
        a00, a11, a22 = M[k, 0, 0], M[k, 1, 1], M[k, 2, 2]
        a01 = 0.5 * (M[k, 0, 1] + M[k, 1, 0])
        a02 = 0.5 * (M[k, 0, 2] + M[k, 2, 0])
        a12 = 0.5 * (M[k, 1, 2] + M[k, 2, 1])
        p1 = a01 * a01 + a02 * a02 + a12 * a12
        q = (a00 + a11 + a22) / 3.0
        p2 = (a00 - q) ** 2 + (a11 - q) ** 2 + (a22 - q) ** 2 + 2.0 * p1
        if p2 == 0.0:
            out[k] = q
            continue
        p = np.sqrt(p2 / 6.0)
        b00, b11, b22 = (a00 - q) / p, (a11 - q) / p, (a22 - q) / p
        b01, b02, b12 = a01 / p, a02 / p, a12 / p
        r = 0.5 * (
            b00 * (b11 * b22 - b12 * b12)
            - b01 * (b01 * b22 - b12 * b02)
            + b02 * (b01 * b12 - b11 * b02)
        )
        r = min(max(r, -1.0), 1.0)
        out[k] = q + 2.0 * p * np.cos(np.arccos(r) / 3.0)
    return out


def _renamed(fn, suffix):
    """A copy of fn under another name, so that numba caches its builds apart."""
    copy = types.FunctionType(fn.__code__, fn.__globals__, fn.__name__ + suffix)
    copy.__qualname__ = fn.__qualname__ + suffix
    return copy


def _compiled(loop):
    """A serial and a parallel build of a loop over samples; small batches run serially.

    Waking the thread pool costs milliseconds, far more than the local
    searches' batches of a few dozen samples take.
    """
    serial = numba.njit(cache=True, error_model="numpy")(_renamed(loop, "_serial"))
    parallel = numba.njit(parallel=True, cache=True, error_model="numpy")(loop)

    def run(*args):
        return (parallel if len(args[0]) >= 4096 else serial)(*args)

    run.__doc__ = loop.__doc__
    return run


_terms_kernel = _compiled(_terms_loop)
_sym_lambda_max = _compiled(_sym_loop)


# --- certificates ------------------------------------------------------------


def order_statistic_eps(n: int, beta: float) -> float:
    """The eps that the maximum of n i.i.d. samples guarantees at confidence 1 - beta.

    With probability at least 1 - beta, a fresh sample exceeds the empirical
    maximum with probability at most eps = 1 - beta^(1/n) (docs/model.md §8).
    """
    return -math.expm1(math.log(beta) / n)


def samples_needed(eps: float, beta: float) -> int:
    """Least N with (1 - eps)^N <= beta: N >= ln(1/beta) / ln(1/(1 - eps))."""
    return math.ceil(math.log(beta) / math.log1p(-eps) - 1e-12)


def scenario_eps(n: int, d: int, beta: float) -> float:
    """Least eps with sum_{i<d} binom(n, i) eps^i (1-eps)^(n-i) <= beta (Campi-Garatti)."""
    from scipy.optimize import brentq
    from scipy.stats import binom

    if n < d:
        return 1.0
    return brentq(lambda e: binom.cdf(d - 1, n, e) - beta, 1e-15, 1 - 1e-15, xtol=1e-14)


def evt_estimate(values, blocks: int = 200) -> dict:
    """Extreme-value estimate of the supremum from block maxima (a GEV fit).

    A negative GEV shape (scipy's c > 0, reverse Weibull) has a finite upper
    endpoint, loc + scale / c: an *estimate* of the supremum, never a bound.
    """
    values = np.asarray(values, dtype=float)
    size = len(values) // blocks
    if size < 1:
        return {"estimate": None, "note": "too few samples for the block maxima"}
    maxima = values[: size * blocks].reshape(blocks, size).max(axis=1)
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        c, loc, scale = genextreme.fit(maxima)
    endpoint = loc + scale / c if c > 0 else None
    return {
        "estimate": None if endpoint is None else float(endpoint),
        "shape_c": float(c),
        "blocks": blocks,
        "block_size": size,
        "label": "extreme-value estimate of the supremum (GEV of block maxima), not a bound",
    }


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
        candidates += search(space, top, alpha, kind, child_seed(seed, i), progress=progress)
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


# --- the analysis of a study -------------------------------------------------


def worst_case(space: Space, u, alpha) -> dict:
    """A sample as a user would feed it back into a simulation (like robstab's wcu).

    Returns ``parameters`` (the true values, as for TrueParameters, plus any
    direct perturbations), ``state`` (true X, tilt, heading, target velocity,
    Xe, Delta) and ``simulation`` (``pose0`` and ``target_start`` placing the
    3-D world so that the plant's image is that state).
    """
    from .plant import unproject

    s = space.decode(np.atleast_2d(u), clip=True)
    terms = deficit_terms(s, space.nominal, space.xbar)
    first = s.take(slice(0, 1))
    params = {name: np.asarray(first.values[name])[0].tolist() for name in truth_columns()}
    if first.has_direct:
        params |= {name: np.asarray(first.values[name])[0].tolist() for name in columns("analysis")}
    pose0 = [0.0, 0.0, float(s.theta[0]), float(s.phi[0])]
    target = unproject(s.X[0], pose0[:3], s.phi[0], fx=s.fx[0], fy=s.fy[0], W=s.W[0], dy=s.dy[0])
    return {
        "parameters": params,
        "state": {
            "X": s.X[0].tolist(),
            "phi": float(s.phi[0]),
            "theta": float(s.theta[0]),
            "V": s.V[0].tolist(),
            "Xe": terms.Xe[0].tolist(),
            "delta": float(terms.deficit(alpha)[0]),
            "ratio": float(terms.ratio(alpha)[0]),
        },
        "simulation": {"pose0": pose0, "target_start": target.tolist()},
    }


def inner_radius(space: Space) -> float:
    """Radius of the largest ball |Xe| <= r inside the region's states, px.

    The sublevel sets of V = |Xe|^2 / 2 are these balls: the largest one
    inside the region is the set that V' < 0 on the region keeps invariant.
    """
    lo, hi = space._box()
    xbar = np.asarray(space.xbar, dtype=float)
    room = float(np.min(np.minimum(xbar - lo, hi - xbar)))
    radius = space.study.region.radius
    return max(0.0, room if radius is None else min(radius, room))


def verdict(
    alpha,
    C_M: float,
    C_N: float,
    *,
    C_M_upper: float | None = None,
    C_N_upper: float | None = None,
    excess: float | None = None,
    excess_upper: float | None = None,
    radius: float | None = None,
    proof_run: bool = False,
    delay_box: str | None = None,
) -> Verdict:
    """Theorem 1's condition and the direct decay condition: proved, refuted or undecided.

    Parameters
    ----------
    alpha : array_like, shape (3,)
        Gains, 1/s.
    C_M, C_N : float
        Best values found (lower bounds of the suprema).
    C_M_upper, C_N_upper : float, optional
        Sound upper bounds (from :mod:`robustvt.bounds`); without them nothing is proved.
    excess, excess_upper : float, optional
        Best value found and sound upper bound of the Lyapunov excess
        sup Xe' (M - diag(alpha)) Xe / |Xe|^2.
    radius : float, optional
        The largest ball |Xe| <= radius inside the region (:func:`inner_radius`), px.
    proof_run : bool
        Whether a proof was attempted (an upper bound of None then means none was found).
    delay_box : {'proved', 'found'} or None
        With latency, what the delay box rests on.

    Returns
    -------
    Verdict
    """
    return Verdict(
        alpha_min=float(np.min(alpha)),
        C_M=C_M,
        C_N=C_N,
        C_M_upper=C_M_upper,
        C_N_upper=C_N_upper,
        excess=excess,
        excess_upper=excess_upper,
        invariant_radius=radius,
        proof_run=bool(proof_run),
        delay_box=delay_box,
    )


def analyse(
    study,
    *,
    alpha=None,
    samples=None,
    seed=None,
    eps=None,
    beta=None,
    progress=None,
    prove=False,
    time_limit=None,
    gap=None,
    evaluations=None,
    proof_progress=None,
):
    """C_M, C_M^sym and C_N of a study for its gains, with certificate and worst case.

    Parameters
    ----------
    study : Study
    alpha : array_like, shape (3,), optional
        Gains overriding the study's, 1/s.
    samples, seed : int, optional
        Override ``analysis.samples`` and the study's seed.
    eps, beta : float, optional
        Override ``analysis.eps`` and ``analysis.beta``.
    progress : tqdm-like, optional
        Anything with ``update(n)`` and a writable ``total``.
    prove : bool
        Also bound every supremum from above, soundly (:mod:`robustvt.bounds`),
        and search the Lyapunov excess too; default False. With
        ``robot.latency`` > 0 the delay box is first proved self-consistent
        (:func:`robustvt.latency.prove_rate`, up to 10 times ``evaluations``
        boxes per supremum, each search stopping at its trial rate); where that
        fails the box is found and the constants are not proved (no proof over
        a found box).
    time_limit : float, optional
        The proof's time limit, s, shared by the four suprema; default none.
    gap : float, optional
        Target relative gap of each supremum; default ``analysis.prove_gap``.
    evaluations : int, optional
        Boxes bounded at most per supremum; default ``analysis.prove_boxes``
        without a time limit, none with one. A budget of boxes gives the same
        result on any machine; a time limit does not.
    proof_progress : callable, optional
        Called as proof_progress(kind, lower, upper, boxes, boxes_left).

    Returns
    -------
    Constants
        The constants found (and proved, with ``prove``) and their verdict;
        ``to_dict()`` is the JSON of ``robustvt cm``.
    values : ndarray
        The sampled ratios Xe' M Xe / |Xe|^2.
    """
    a = study.analysis
    alpha = study.gains.values() if alpha is None else parameters.gains(alpha)
    n = a.samples if samples is None else int(samples)
    seed = study.seed if seed is None else int(seed)
    eps = a.eps if eps is None else float(eps)
    beta = a.beta if beta is None else float(beta)
    if n < 10:
        raise InputError(f"samples: need at least 10, got {n}")
    for name, value in (("eps", eps), ("beta", beta)):
        if not 0 < value < 1:
            raise InputError(f"{name}: must be in (0, 1), got {value}")
    from .latency import with_latency

    if prove and evaluations is None and time_limit is None:
        evaluations = a.prove_boxes
    # the camera latency as a bounded measurement error: the study's delay box, proved
    # self-consistent where a proof is asked (the constants, found and proved, over it)
    study, latency = with_latency(
        study, alpha, seed=seed, prove=prove, time_limit=time_limit, progress=proof_progress,
        evaluations=None if evaluations is None else RATE_BOXES_PER_BOX * evaluations,
    )  # fmt: skip
    # a box that rests on a rate found admits no proof of the constants: the values found
    prove_constants = prove and (latency is None or latency["box"] == "proved")
    space = Space(study)
    kinds = (*KINDS, "excess") if prove else KINDS
    if progress is not None:
        progress.total = n + local_searches(a.starts, kinds)
    tick = None if progress is None else progress.update
    drawn = space.draw(n, child_seed(seed, 0), progress=tick)
    est = estimate(
        space,
        drawn,
        alpha,
        starts=a.starts,
        seed=child_seed(seed, 1),
        progress=None if tick is None else lambda: tick(1),
        kinds=kinds,
    )
    excess = est.refined.get("excess")
    if excess is None:
        excess = float(deficit_terms(drawn, space.nominal, space.xbar).excess(alpha).max())
    C_M, C_N = est.refined["ratio"], est.refined["c_norm"]
    found = dict(
        study=study.name,
        gains=tuple(float(x) for x in alpha),
        samples=n,
        seed=seed,
        dimension=space.dim,
        coordinates=tuple(space.names),
        C_M=C_M,
        C_M_sampled=est.sampled["ratio"],
        C_M_sym=est.refined["sym"],
        C_M_sym_sampled=est.sampled["sym"],
        C_N=C_N,
        C_N_sampled=est.sampled["c_norm"],
        refinement_gain=C_M / est.sampled["ratio"] - 1 if est.sampled["ratio"] > 0 else None,
        certificate={
            "eps": order_statistic_eps(n, beta),
            "beta": beta,
            "requested_eps": eps,
            "samples_needed": samples_needed(eps, beta),
            "statement": (
                f"with confidence {1 - beta:g}, a fresh sample's ratio exceeds C_M_sampled with "
                f"probability at most {order_statistic_eps(n, beta):.3g} (order statistic of "
                f"{n} i.i.d. samples); C_M (refined) is the best value found, a lower bound "
                "of the true supremum"
            ),
        },
        worst_case=worst_case(space, est.worst_u["ratio"], alpha),
        worst_case_C_N=worst_case(space, est.worst_u["c_norm"], alpha) if C_N > 0 else None,
        evt_estimate=evt_estimate(est.values["ratio"], a.blocks),
        excess=excess,
        latency=latency,
    )
    found["worst_case"]["plant_check"] = plant_deficit(found["worst_case"], alpha, space)
    if prove_constants:
        gap = a.prove_gap if gap is None else float(gap)
        found |= _proved(space, alpha, found, time_limit, gap, evaluations, proof_progress)
    v = verdict(
        alpha,
        found["C_M"],
        found["C_N"],
        C_M_upper=found.get("C_M_upper"),
        C_N_upper=found.get("C_N_upper"),
        excess=found["excess"],
        excess_upper=found.get("excess_upper"),
        radius=inner_radius(space),
        proof_run=prove_constants,
        delay_box=None if latency is None else latency["box"],
    )
    return Constants(**found, verdict=v), est.values["ratio"]


def _proved(space: Space, alpha, found: dict, time_limit, gap, evaluations, progress) -> dict:
    """The sound upper bounds of the four suprema, and the proof's lower bounds and record."""
    from .bounds import finite_or_none
    from .bounds import prove as prove_bounds

    lowers = {k: found[name] for k, name in PROVED.items()}
    proof = prove_bounds(
        space,
        alpha,
        lowers,
        time_limit=np.inf if time_limit is None else float(time_limit),
        gap=gap,
        evaluations=evaluations,
        progress=progress,
    )
    out = {}
    for kind, name in PROVED.items():
        # the branch and bound may find better points than the search: its lower bounds;
        # an infinite upper bound is no bound: None, "not proved"
        out[name] = proof[kind].lower
        out[f"{name}_upper"] = finite_or_none(proof[kind].upper)
    return out | {
        "gap": finite_or_none(proof["ratio"].gap),
        "proof": {
            "method": proof["ratio"].method,
            "boxes": sum(b.boxes for b in proof.values()),
            "seconds": sum(b.seconds for b in proof.values()),
            "time_limit": time_limit,
            "evaluations": evaluations,
            "target_gap": proof["ratio"].target_gap,
            "reached": all(b.reached for b in proof.values()),
            "label": "deterministic: each upper bound is a proof (outward-rounded "
            "interval enclosures over the whole region)",
            "suprema": {kind: b.to_dict() for kind, b in proof.items()},
        },
    }


#: The rate proof of a latency's delay box may bound this many times the boxes of a
#: constant's proof per supremum: each of its searches stops at its trial rate.
RATE_BOXES_PER_BOX = 10

#: The suprema a proof bounds, by kind of :mod:`robustvt.bounds`, and their names.
PROVED = {"ratio": "C_M", "sym": "C_M_sym", "c_norm": "C_N", "excess": "excess"}


def plant_deficit(case: dict, alpha, space: Space) -> dict:
    """Delta at a worst case, re-evaluated through the 3-D truth plant.

    The image rate comes from central finite differences of the projection
    while the robot, the tilt and the target move under the controller's
    command for +-1e-5 s: an evaluation independent of the interaction
    model. Returns ``delta``, ``ratio`` (Delta / |Xe|^2) and ``model_delta``
    (the model's value, for comparison).
    """
    from .plant import project

    nominal = space.nominal
    p, sim, state = case["parameters"], case["simulation"], case["state"]
    pose0, P = np.array(sim["pose0"]), np.array(sim["target_start"])
    V = np.array(state["V"])
    true = dict(fx=p["fx"], fy=p["fy"], W=p["W"], dy=p["dy"])
    X = np.asarray(state["X"], dtype=float)
    V_hat = V * (1 + np.asarray(p["velocity_rel"])) + np.asarray(p["velocity_abs"])
    X_hat = X + np.asarray(p.get("delay", 0.0))  # the latency's delay, then the width error
    X_hat[2] = X_hat[2] * (1 + p["width_rel"]) + p["width_abs"]
    u, _ = control(
        X_hat,
        pose0[3] + p["tilt_bias"],
        pose0[2] + p["heading_bias"],
        V_hat,
        np.asarray(alpha, dtype=float),
        fx=nominal.fx,
        fy=nominal.fy,
        W=nominal.W,
        dy=nominal.dy,
    )
    v, w, wt = u[0], u[1] * nominal.D / p["D"], u[2]  # wheel speeds made with D^

    def image(h):
        theta = pose0[2]
        pose = pose0[:3] + h * np.array([v * np.sin(theta), v * np.cos(theta), w])
        return project(P + h * V, pose, pose0[3] + h * wt, **true)[0]

    h = 1e-5
    rate = (image(h) - image(-h)) / (2 * h)
    Xe = space.xbar - X
    delta = float(Xe @ (np.asarray(alpha) * Xe) - Xe @ rate)
    return {
        "delta": delta,
        "ratio": delta / float(Xe @ Xe),
        "model_delta": state["delta"],
        "method": "central finite differences of the 3-D projection (h = 1e-5 s)",
    }


def prover(*, samples: int = 5000, evaluations: int = 2000):
    """A ``prove(study) -> {'theorem1': status, 'decay': status}`` for brackets.

    Each call analyses the study (``samples`` i.i.d. samples and the search)
    and proves its bounds with at most ``evaluations`` boxes per supremum: a
    budget, so the statuses are the same on every machine.
    """

    def prove(study) -> dict:
        constants, _ = analyse(study, samples=samples, prove=True, evaluations=evaluations)
        v = constants.verdict
        return {"theorem1": v.status, "decay": v.decay_status}

    return prove
