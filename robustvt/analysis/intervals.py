"""Interval arithmetic with interval gradients, outward-rounded, for numba.

A number is an array of shape (2, m): row 0 holds lower bounds, row 1 upper
bounds; column 0 encloses the value, columns 1..m-1 enclose its partial
derivatives with respect to the box's coordinates (m = 1: value only). Every
bound is rounded outward by one ulp after each floating-point operation
(``np.nextafter``), so an enclosure contains the exact real result whatever
the rounding (IEEE 754: ``+``, ``-``, ``*``, ``/``, ``sqrt`` are correctly rounded). ``sin`` and
``cos`` are widened by 1e-15 absolute, far above any libm's error on the
angles met here. A NaN anywhere (0 times infinity) widens to (-inf, inf).

This is the enclosure layer of :mod:`robustvt.analysis.bounds`; the functions mirror
the scalar formulas of :mod:`robustvt.model.interaction` one operation at a time.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = [
    "absolute", "add", "const", "cos", "div", "is_zero", "mul", "neg", "recip", "sin", "sqr",
    "sub", "var",
]  # fmt: skip

_TWO_PI = 2.0 * np.pi
_TRIG_PAD = 1e-15  # absolute widening of sin and cos
_SLACK = 1e-12  # conservative slack of the critical-point tests of sin and cos
_EPS = 2.0**-52
_TINY = 5e-324

jit = njit(cache=True, error_model="numpy")


@jit
def _dn(x):
    """x rounded down past the exact result of the + or - that gave x.

    A sum is exact where it is subnormal, and its error is at most 2^-53 |x|
    elsewhere: one |x| 2^-52 down covers it, and no exact 0 ever becomes a
    subnormal (subnormal arithmetic is a hundred times slower).
    """
    r = x - abs(x) * _EPS
    return r if r == r else -np.inf


@jit
def _up(x):
    r = x + abs(x) * _EPS
    return r if r == r else np.inf


@jit
def _dn_u(x):
    """x rounded down past the exact result of a *, / or sqrt, which may underflow."""
    r = x - (abs(x) * _EPS + _TINY)
    return r if r == r else -np.inf


@jit
def _up_u(x):
    r = x + (abs(x) * _EPS + _TINY)
    return r if r == r else np.inf


@jit
def _prod_dn(a, b):
    return 0.0 if a == 0.0 or b == 0.0 else _dn_u(a * b)


@jit
def _prod_up(a, b):
    return 0.0 if a == 0.0 or b == 0.0 else _up_u(a * b)


@jit
def _mul_iv(alo, ahi, blo, bhi):
    """Product of [alo, ahi] and [blo, bhi], outward; a zero factor gives an exact 0."""
    if (alo == 0.0 and ahi == 0.0) or (blo == 0.0 and bhi == 0.0):
        return 0.0, 0.0
    p = alo * blo + alo * bhi + ahi * blo + ahi * bhi
    if p != p:  # 0 times infinity, or infinities of both signs
        return -np.inf, np.inf
    lo = min(
        min(_prod_dn(alo, blo), _prod_dn(alo, bhi)), min(_prod_dn(ahi, blo), _prod_dn(ahi, bhi))
    )
    hi = max(
        max(_prod_up(alo, blo), _prod_up(alo, bhi)), max(_prod_up(ahi, blo), _prod_up(ahi, bhi))
    )
    return lo, hi


@jit
def const(c, m):
    """The constant c (exactly representable), with zero gradient."""
    a = np.zeros((2, m))
    a[0, 0] = c
    a[1, 0] = c
    return a


@jit
def var(lo, hi, j, m):
    """Coordinate j of the box, ranging over [lo, hi]: its gradient is e_j."""
    a = np.zeros((2, m))
    a[0, 0] = lo
    a[1, 0] = hi
    if m > 1:
        a[0, 1 + j] = 1.0
        a[1, 1 + j] = 1.0
    return a


@jit
def is_zero(a):
    """Whether a is the exact 0 (value and gradient): an operand that changes nothing."""
    for k in range(a.shape[1]):
        if a[0, k] != 0.0 or a[1, k] != 0.0:
            return False
    return True


@jit
def add(a, b):
    m = a.shape[1]
    r = np.empty((2, m))
    for k in range(m):
        r[0, k] = _dn(a[0, k] + b[0, k])
        r[1, k] = _up(a[1, k] + b[1, k])
    return r


@jit
def neg(a):
    m = a.shape[1]
    r = np.empty((2, m))
    for k in range(m):
        r[0, k] = -a[1, k]
        r[1, k] = -a[0, k]
    return r


@jit
def sub(a, b):
    m = a.shape[1]
    r = np.empty((2, m))
    for k in range(m):
        r[0, k] = _dn(a[0, k] - b[1, k])
        r[1, k] = _up(a[1, k] - b[0, k])
    return r


@jit
def mul(a, b):
    """a b, with the gradient a' b + a b'."""
    m = a.shape[1]
    r = np.empty((2, m))
    r[0, 0], r[1, 0] = _mul_iv(a[0, 0], a[1, 0], b[0, 0], b[1, 0])
    for k in range(1, m):
        lo1, hi1 = _mul_iv(a[0, k], a[1, k], b[0, 0], b[1, 0])
        lo2, hi2 = _mul_iv(a[0, 0], a[1, 0], b[0, k], b[1, k])
        r[0, k] = _dn(lo1 + lo2)
        r[1, k] = _up(hi1 + hi2)
    return r


@jit
def sqr(a):
    """a^2 (tighter than a a: never negative), with the gradient 2 a a'."""
    m = a.shape[1]
    r = np.empty((2, m))
    lo, hi = a[0, 0], a[1, 0]
    small, large = (lo, hi) if lo >= 0.0 else (-hi, -lo)
    if lo < 0.0 < hi:
        small, large = 0.0, max(-lo, hi)
    r[0, 0] = max(_prod_dn(small, small), 0.0)
    r[1, 0] = _prod_up(large, large)
    for k in range(1, m):
        glo, ghi = _mul_iv(lo, hi, a[0, k], a[1, k])
        r[0, k] = 2.0 * glo
        r[1, k] = 2.0 * ghi
    return r


@jit
def absolute(a):
    """|a|, with the gradient sign(a) a'; where a may vanish, sign(a) in [-1, 1].

    |.| is Lipschitz, not differentiable at 0: on a box where a changes sign
    the gradient enclosure is the hull of a' and -a' (Clarke's generalized
    gradient), which the mean-value form |a|(z) - |a|(c) in grad . (z - c)
    (Lebourg's mean value theorem) and a monotonicity test both accept.
    """
    lo, hi = a[0, 0], a[1, 0]
    m = a.shape[1]
    if lo != lo or hi != hi:  # no enclosure: none of |a| either
        r = np.empty((2, m))
        r[0, :], r[1, :] = -np.inf, np.inf
        r[0, 0] = 0.0
        return r
    if lo >= 0.0:
        return a.copy()
    if hi <= 0.0:
        return neg(a)
    r = np.empty((2, m))
    r[0, 0], r[1, 0] = 0.0, max(-lo, hi)
    for k in range(1, m):
        g = max(abs(a[0, k]), abs(a[1, k]))
        r[0, k], r[1, k] = -g, g
    return r


@jit
def recip(a):
    """1 / a, with the gradient -a' / a^2; (-inf, inf) where a may vanish."""
    m = a.shape[1]
    r = np.empty((2, m))
    lo, hi = a[0, 0], a[1, 0]
    if lo <= 0.0 <= hi or lo != lo or hi != hi:
        r[:, :] = np.inf
        r[0, :] = -np.inf
        return r
    r[0, 0], r[1, 0] = _dn_u(1.0 / hi), _up_u(1.0 / lo)
    q = sqr(r[:, :1])  # 1 / a^2
    s_lo, s_hi = q[0, 0], q[1, 0]
    for k in range(1, m):
        glo, ghi = _mul_iv(-a[1, k], -a[0, k], s_lo, s_hi)
        r[0, k] = glo
        r[1, k] = ghi
    return r


@jit
def div(a, b):
    return mul(a, recip(b))


@jit
def _contains(lo, hi, x0):
    """Whether [lo, hi] (with slack) contains x0 + 2 k pi for some integer k."""
    k = np.ceil((lo - _SLACK - x0) / _TWO_PI)
    return x0 + k * _TWO_PI <= hi + _SLACK


@jit
def _sin_iv(lo, hi):
    if not (hi - lo < _TWO_PI):
        return -1.0, 1.0
    s1, s2 = np.sin(lo), np.sin(hi)
    slo = min(s1, s2) - _TRIG_PAD
    shi = max(s1, s2) + _TRIG_PAD
    if _contains(lo, hi, 0.5 * np.pi):
        shi = 1.0
    if _contains(lo, hi, -0.5 * np.pi):
        slo = -1.0
    return max(slo, -1.0), min(shi, 1.0)


@jit
def _cos_iv(lo, hi):
    if not (hi - lo < _TWO_PI):
        return -1.0, 1.0
    c1, c2 = np.cos(lo), np.cos(hi)
    clo = min(c1, c2) - _TRIG_PAD
    chi = max(c1, c2) + _TRIG_PAD
    if _contains(lo, hi, 0.0):
        chi = 1.0
    if _contains(lo, hi, np.pi):
        clo = -1.0
    return max(clo, -1.0), min(chi, 1.0)


@jit
def sin(a):
    """sin a, with the gradient cos(a) a'."""
    m = a.shape[1]
    r = np.empty((2, m))
    r[0, 0], r[1, 0] = _sin_iv(a[0, 0], a[1, 0])
    if m > 1:
        clo, chi = _cos_iv(a[0, 0], a[1, 0])
        for k in range(1, m):
            r[0, k], r[1, k] = _mul_iv(clo, chi, a[0, k], a[1, k])
    return r


@jit
def cos(a):
    """cos a, with the gradient -sin(a) a'."""
    m = a.shape[1]
    r = np.empty((2, m))
    r[0, 0], r[1, 0] = _cos_iv(a[0, 0], a[1, 0])
    if m > 1:
        slo, shi = _sin_iv(a[0, 0], a[1, 0])
        for k in range(1, m):
            r[0, k], r[1, k] = _mul_iv(-shi, -slo, a[0, k], a[1, k])
    return r
