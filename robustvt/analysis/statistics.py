"""What samples certify: order statistics, the scenario bound and an extreme-value estimate.

The order-statistic and scenario statements are probabilistic; the GEV fit is an
estimate. None of them is a bound of a supremum (docs/model.md §8).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy.stats import genextreme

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
