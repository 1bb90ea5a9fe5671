"""What samples certify: order statistics, the scenario bound and an extreme-value estimate.

The order-statistic and scenario statements are probabilistic; the GEV fit is an
estimate. None of them is a bound of a supremum (docs/model.md §8).
"""

from __future__ import annotations

import math
import warnings

import numpy as np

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
        c, loc, scale = gev_fit(maxima)
    endpoint = loc + scale / c if c > 0 else None
    return {
        "estimate": None if endpoint is None else float(endpoint),
        "shape_c": float(c),
        "blocks": blocks,
        "block_size": size,
        "label": "extreme-value estimate of the supremum (GEV of block maxima), not a bound",
    }


# --- the GEV fit ---------------------------------------------------------------
# ``scipy.stats.genextreme.fit`` step for step (its start, its penalised likelihood,
# the same Nelder-Mead), in scipy's parametrisation: shape c, loc, scale, with
# F(x) = exp(-(1 - c z)^(1/c)), z = (x - loc) / scale. Written out because importing
# scipy.stats costs about a second of a ``cm`` that takes three (issue 22);
# tests/test_robustness.py checks it against scipy's fit.

_XMAX = np.finfo(float).max


def _gev_logpdf(z, c):
    """log f(z; c) of the standard GEV, -inf outside its support."""
    if c == 0.0:
        return -np.exp(-z) - z
    log_t = np.log1p(-c * z)  # log(1 - c z); nan or -inf outside the support
    return -np.exp(log_t / c) + log_t / c - log_t


def _gev_nnlf(theta, x):
    """Negative log-likelihood with scipy's penalty for points outside the support."""
    c, loc, scale = theta
    if not np.isfinite(c) or scale <= 0:
        return np.inf
    z = (x - loc) / scale
    lo = 1.0 / min(c, -np.finfo(float).tiny) if c < 0 else -np.inf
    hi = 1.0 / max(c, np.finfo(float).tiny) if c > 0 else np.inf
    inside = (lo < z) & (z < hi)
    logpdf = _gev_logpdf(z[inside], c)
    finite = np.isfinite(logpdf)
    bad = int(np.count_nonzero(~inside)) + int(np.count_nonzero(~finite))
    penalty = bad * math.log(_XMAX) * 100 if bad else 0.0
    return -np.sum(logpdf[finite]) + penalty + len(x) * math.log(scale)


def _gev_moments(c):
    """Mean and variance of the standard GEV of shape c != 0 (scipy's formulas)."""
    mean = -math.expm1(math.lgamma(c + 1)) / c
    if 2 * c + 1 <= 0:
        return mean, np.inf
    # Gamma(1 + 2c) / Gamma(1 + c)^2 - 1
    ratio = math.expm1(math.lgamma(2 * c + 1) - 2 * math.lgamma(c + 1))
    return mean, math.gamma(c + 1) ** 2 * ratio / c**2


def _gev_start(x):
    """scipy's start: c = +-1/2 by the skew's sign, loc and scale by moments in the support."""
    mu, m2 = x.mean(), ((x - x.mean()) ** 2).mean()
    c = 0.5 if ((x - mu) ** 3).mean() / m2**1.5 < 0 else -0.5
    mean, var = _gev_moments(c)
    scale = math.sqrt(x.var() / var)
    loc = x.mean() - scale * mean  # with the scale before its fallback, as scipy
    if not np.isfinite(loc):
        loc = 0.0
    if not (np.isfinite(scale) and scale > 0):
        scale = 1.0
    a, b = (-np.inf, 1 / c) if c > 0 else (1 / c, np.inf)
    if loc + a * scale < x.min() and x.max() < loc + b * scale:
        return c, loc, scale
    margin = (x.max() - x.min()) * 0.1  # one-sided support: move loc, scale 1
    if a > -np.inf:
        return c, x.min() - a - margin, 1.0
    return c, x.max() - b + margin, 1.0


def gev_fit(x) -> tuple[float, float, float]:
    """Maximum-likelihood GEV (c, loc, scale) of ``x``, as ``scipy.stats.genextreme.fit``."""
    from scipy.optimize import fmin

    x = np.ravel(np.asarray(x, dtype=float))
    c, loc, scale = fmin(_gev_nnlf, _gev_start(x), args=(x,), disp=0)
    return float(c), float(loc), float(scale)
