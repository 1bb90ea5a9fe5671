"""Interval arithmetic with interval gradients, outward-rounded, for numba.

A number is an array of shape (2, m): row 0 holds lower bounds, row 1 upper
bounds; column 0 encloses the value, columns 1..m-1 enclose its partial
derivatives with respect to the box's coordinates (m = 1: value only). Every
bound is rounded outward by one ulp after each floating-point operation
(``np.nextafter``), so an enclosure contains the exact real result whatever
the rounding (IEEE 754: ``+``, ``-``, ``*``, ``/``, ``sqrt`` are correctly rounded). ``sin`` and
``cos`` are widened by 1e-15 absolute, far above any libm's error on the
angles met here. A NaN anywhere (0 times infinity) widens to (-inf, inf).

A number of shape (4, m) also carries a *slope* form about the box's centre c
(the midpoint of each coordinate, :func:`midpoint`): row 2 and 3 of column 0
enclose the value at c, columns 1..m-1 of rows 2 and 3 enclose slopes s_j with
f(z) - f(c) = sum_j s_j(z) (z_j - c_j) for every z of the box. A slope is no
derivative (it proves no monotonicity) but about half as wide: the product's
slope is s_a b(box) + a(c) s_b where its gradient is a' b(box) + a(box) b'.
:func:`const` and :func:`var` make such numbers where ``m`` is negative (|m|
columns); an operand of two rows joins as its own slope form (its value over
the box encloses its value at c, its gradient its slopes: the mean value theorem).

This is the enclosure layer of :mod:`robustvt.analysis.bounds`; the functions mirror
the scalar formulas of :mod:`robustvt.model.interaction` one operation at a time.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = [
    "absolute", "add", "const", "cos", "div", "is_zero", "midpoint", "mul", "neg", "recip", "sin",
    "sqr", "sub", "var",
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
def _s(a, k):
    """Column k of a's slope form: k = 0 its value at the centre, else its slope k.

    A number of two rows has none of its own: its value over the box and its
    gradient stand in (both enclose the slope form's, by the mean value theorem).
    """
    if a.shape[0] == 4:
        return a[2, k], a[3, k]
    return a[0, k], a[1, k]


@jit
def _rows(a, b):
    return max(a.shape[0], b.shape[0])


@jit
def midpoint(lo, hi):
    """The centre of [lo, hi] about which the slope form is taken (a point of it)."""
    return 0.5 * (lo + hi)


@jit
def const(c, m):
    """The constant c (exactly representable), with zero gradient (and slopes for m < 0)."""
    rows, m = (4, -m) if m < 0 else (2, m)
    a = np.zeros((rows, m))
    a[:, 0] = c
    return a


@jit
def var(lo, hi, j, m):
    """Coordinate j of the box, ranging over [lo, hi]: its gradient is e_j.

    For m < 0 (|m| columns) also its slope form: the value midpoint(lo, hi) at the
    centre, the slope e_j.
    """
    rows, m = (4, -m) if m < 0 else (2, m)
    a = np.zeros((rows, m))
    a[0, 0] = lo
    a[1, 0] = hi
    if m > 1:
        a[0, 1 + j] = 1.0
        a[1, 1 + j] = 1.0
    if rows == 4:
        a[2, 0] = a[3, 0] = midpoint(lo, hi)
        if m > 1:
            a[2, 1 + j] = a[3, 1 + j] = 1.0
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
    r = np.empty((_rows(a, b), m))
    for k in range(m):
        r[0, k] = _dn(a[0, k] + b[0, k])
        r[1, k] = _up(a[1, k] + b[1, k])
    if r.shape[0] == 4:  # slopes add, as the values at the centre do
        for k in range(m):
            (alo, ahi), (blo, bhi) = _s(a, k), _s(b, k)
            r[2, k], r[3, k] = _dn(alo + blo), _up(ahi + bhi)
    return r


@jit
def neg(a):
    m = a.shape[1]
    r = np.empty((a.shape[0], m))
    for k in range(m):
        for row in range(0, a.shape[0], 2):
            r[row, k] = -a[row + 1, k]
            r[row + 1, k] = -a[row, k]
    return r


@jit
def sub(a, b):
    m = a.shape[1]
    r = np.empty((_rows(a, b), m))
    for k in range(m):
        r[0, k] = _dn(a[0, k] - b[1, k])
        r[1, k] = _up(a[1, k] - b[0, k])
    if r.shape[0] == 4:
        for k in range(m):
            (alo, ahi), (blo, bhi) = _s(a, k), _s(b, k)
            r[2, k], r[3, k] = _dn(alo - bhi), _up(ahi - blo)
    return r


@jit
def mul(a, b):
    """a b, with the gradient a' b + a b'; the slope s_a b(box) + a(c) s_b."""
    m = a.shape[1]
    r = np.empty((_rows(a, b), m))
    r[0, 0], r[1, 0] = _mul_iv(a[0, 0], a[1, 0], b[0, 0], b[1, 0])
    for k in range(1, m):
        lo1, hi1 = _mul_iv(a[0, k], a[1, k], b[0, 0], b[1, 0])
        lo2, hi2 = _mul_iv(a[0, 0], a[1, 0], b[0, k], b[1, k])
        r[0, k] = _dn(lo1 + lo2)
        r[1, k] = _up(hi1 + hi2)
    if r.shape[0] == 4:
        # a b - a(c) b(c) = (a - a(c)) b + a(c) (b - b(c)): one factor at the centre
        (clo, chi), (dlo, dhi) = _s(a, 0), _s(b, 0)
        r[2, 0], r[3, 0] = _mul_iv(clo, chi, dlo, dhi)
        for k in range(1, m):
            slo, shi = _s(a, k)
            tlo, thi = _s(b, k)
            lo1, hi1 = _mul_iv(slo, shi, b[0, 0], b[1, 0])
            lo2, hi2 = _mul_iv(clo, chi, tlo, thi)
            r[2, k] = _dn(lo1 + lo2)
            r[3, k] = _up(hi1 + hi2)
    return r


@jit
def _sqr_iv(lo, hi):
    """[lo, hi]^2, outward (never negative)."""
    small, large = (lo, hi) if lo >= 0.0 else (-hi, -lo)
    if lo < 0.0 < hi:
        small, large = 0.0, max(-lo, hi)
    return max(_prod_dn(small, small), 0.0), _prod_up(large, large)


@jit
def sqr(a):
    """a^2 (tighter than a a: never negative), with the gradient 2 a a'; the slope
    (a(box) + a(c)) s_a."""
    m = a.shape[1]
    r = np.empty((a.shape[0], m))
    lo, hi = a[0, 0], a[1, 0]
    r[0, 0], r[1, 0] = _sqr_iv(lo, hi)
    for k in range(1, m):
        glo, ghi = _mul_iv(lo, hi, a[0, k], a[1, k])
        r[0, k] = 2.0 * glo
        r[1, k] = 2.0 * ghi
    if r.shape[0] == 4:
        # a^2 - a(c)^2 = (a + a(c)) (a - a(c))
        clo, chi = a[2, 0], a[3, 0]
        r[2, 0], r[3, 0] = _sqr_iv(clo, chi)
        slo, shi = _dn(lo + clo), _up(hi + chi)
        for k in range(1, m):
            r[2, k], r[3, k] = _mul_iv(slo, shi, a[2, k], a[3, k])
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
    m, rows = a.shape[1], a.shape[0]
    if lo != lo or hi != hi:  # no enclosure: none of |a| either
        r = np.empty((rows, m))
        for row in range(0, rows, 2):
            r[row, :], r[row + 1, :] = -np.inf, np.inf
            r[row, 0] = 0.0
        return r
    if lo >= 0.0:  # so is a at the centre (a point of the box): |a| - |a(c)| = a - a(c)
        return a.copy()
    if hi <= 0.0:
        return neg(a)
    r = np.empty((rows, m))
    r[0, 0], r[1, 0] = 0.0, max(-lo, hi)
    for k in range(1, m):
        g = max(abs(a[0, k]), abs(a[1, k]))
        r[0, k], r[1, k] = -g, g
    if rows == 4:  # |a| - |a(c)| = t (a - a(c)) with t in [-1, 1]
        clo, chi = a[2, 0], a[3, 0]
        if clo >= 0.0:
            r[2, 0], r[3, 0] = clo, chi
        elif chi <= 0.0:
            r[2, 0], r[3, 0] = -chi, -clo
        else:
            r[2, 0], r[3, 0] = 0.0, max(-clo, chi)
        for k in range(1, m):
            g = max(abs(a[2, k]), abs(a[3, k]))
            r[2, k], r[3, k] = -g, g
    return r


@jit
def recip(a):
    """1 / a, with the gradient -a' / a^2; (-inf, inf) where a may vanish."""
    m = a.shape[1]
    r = np.empty((a.shape[0], m))
    lo, hi = a[0, 0], a[1, 0]
    r[:, :] = np.inf
    for row in range(0, a.shape[0], 2):
        r[row, :] = -np.inf
    if lo <= 0.0 <= hi or lo != lo or hi != hi:
        return r
    r[0, 0], r[1, 0] = _dn_u(1.0 / hi), _up_u(1.0 / lo)
    s_lo, s_hi = _sqr_iv(r[0, 0], r[1, 0])  # 1 / a^2
    for k in range(1, m):
        glo, ghi = _mul_iv(-a[1, k], -a[0, k], s_lo, s_hi)
        r[0, k] = glo
        r[1, k] = ghi
    if a.shape[0] == 4:
        clo, chi = a[2, 0], a[3, 0]
        if clo <= 0.0 <= chi or clo != clo or chi != chi:
            return r  # (the slope form unbounded: the gradient's bound stands)
        r[2, 0], r[3, 0] = _dn_u(1.0 / chi), _up_u(1.0 / clo)
        # 1/a - 1/a(c) = -(a - a(c)) / (a a(c)), a and a(c) of one sign (both in a(box))
        plo, phi = _mul_iv(lo, hi, clo, chi)
        ilo, ihi = _dn_u(1.0 / phi), _up_u(1.0 / plo)
        for k in range(1, m):
            r[2, k], r[3, k] = _mul_iv(-a[3, k], -a[2, k], ilo, ihi)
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
    r = np.empty((a.shape[0], m))
    r[0, 0], r[1, 0] = _sin_iv(a[0, 0], a[1, 0])
    clo, chi = _cos_iv(a[0, 0], a[1, 0])
    if m > 1:
        for k in range(1, m):
            r[0, k], r[1, k] = _mul_iv(clo, chi, a[0, k], a[1, k])
    if a.shape[0] == 4:
        # sin a - sin a(c) = cos(xi) (a - a(c)), xi between a and a(c): in a(box)
        r[2, 0], r[3, 0] = _sin_iv(a[2, 0], a[3, 0])
        if m > 1:
            for k in range(1, m):
                r[2, k], r[3, k] = _mul_iv(clo, chi, a[2, k], a[3, k])
    return r


@jit
def cos(a):
    """cos a, with the gradient -sin(a) a'."""
    m = a.shape[1]
    r = np.empty((a.shape[0], m))
    r[0, 0], r[1, 0] = _cos_iv(a[0, 0], a[1, 0])
    slo, shi = _sin_iv(a[0, 0], a[1, 0])
    if m > 1:
        for k in range(1, m):
            r[0, k], r[1, k] = _mul_iv(-shi, -slo, a[0, k], a[1, k])
    if a.shape[0] == 4:
        r[2, 0], r[3, 0] = _cos_iv(a[2, 0], a[3, 0])
        if m > 1:
            for k in range(1, m):
                r[2, k], r[3, k] = _mul_iv(-shi, -slo, a[2, k], a[3, k])
    return r
