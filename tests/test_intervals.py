"""Every interval operation rounds outward: each result contains the exact one.

The exact results are computed without rounding: ``fractions.Fraction`` for
+, -, *, / of floats (exact rationals), python-flint's ``arb`` balls at 2500
bits for sin, cos and pi (rigorous enclosures, ordered against a float only
where the order is certain). The operands are chosen where rounding matters:
floats a few ulps from powers of two, of either sign, intervals a few ulps wide,
numbers whose products underflow to subnormals or overflow, angles a few ulps
from the extrema of sin and cos. Removing any single outward rounding of
:mod:`robustvt.analysis.intervals` fails a test here (tests/mutants.py plants
each removal).

An exact result of an operation over intervals is the hull of its values at
the corners of the operands' box where the operation is multilinear (+, -, *,
the gradients' a' b + a b'), or monotone in each operand on it (1/a, -a'/a^2
where a keeps its sign); sin and cos add the extrema inside the interval.
Containing the value at each corner and extremum is containing the hull.
"""

from __future__ import annotations

import itertools
import math
from fractions import Fraction

import flint
import mpmath
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from robustvt.analysis import intervals as iv

# 2500 bits: cos of a subnormal angle is 1 - 2^-2148, still ordered against 1.0
flint.ctx.prec = 2500
PROPERTY = settings(
    max_examples=200,
    deadline=None,
    derandomize=True,  # the same examples every run: a mutant caught once is caught always
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)


# --- operands where rounding matters -------------------------------------------------


def _step(x: float, k: int) -> float:
    """x moved k ulps (toward +inf for k > 0)."""
    for _ in range(abs(k)):
        x = math.nextafter(x, math.inf if k > 0 else -math.inf)  # no overflow warning
    return x


@st.composite
def floats(draw, exponents=None):
    """A finite float near a power of two, of either sign, or anywhere."""
    exponent = draw(
        exponents
        if exponents is not None
        else st.one_of(
            st.integers(-60, 60),  # ordinary magnitudes
            st.integers(-1074, -1000),  # subnormal and just above
            st.integers(-560, -500),  # products underflow
            st.integers(500, 1023),  # products overflow
        )
    )
    mantissa = draw(
        st.one_of(
            st.just(1.0),
            st.integers(1, 8).map(lambda k: 2.0 - k * 2.0**-52),  # the top of a binade
            st.floats(1.0, 2.0, exclude_max=True),
        )
    )
    x = math.ldexp(mantissa, exponent)
    x = _step(x, draw(st.integers(-3, 3)))
    x = x if math.isfinite(x) else 1.0
    return draw(st.sampled_from([1.0, -1.0])) * x


@st.composite
def intervals(draw, values=None):
    """[lo, hi]: a few ulps wide, or between two such floats, or a single point."""
    lo = draw(values if values is not None else floats())
    kind = draw(st.sampled_from(["point", "ulps", "wide"]))
    if kind == "point":
        return lo, lo
    if kind == "ulps":
        hi = _step(lo, draw(st.integers(1, 4)))
        return (lo, hi) if math.isfinite(hi) else (lo, lo)
    other = draw(values if values is not None else floats())
    return min(lo, other), max(lo, other)


def _number(value, gradient=None):
    """An interval number of shape (2, m): value column, then one gradient column."""
    columns = [value] if gradient is None else [value, gradient]
    return np.array([[c[0] for c in columns], [c[1] for c in columns]], dtype=float)


def _inside(lo: float, hi: float, exact) -> bool:
    """Whether [lo, hi] (float bounds, perhaps infinite) contains the exact value."""
    if math.isnan(lo) or math.isnan(hi):
        return False
    return (lo == -math.inf or Fraction(lo) <= exact) and (hi == math.inf or exact <= Fraction(hi))


def _corners(*boxes):
    """Every corner of a box of intervals, as exact rationals."""
    return itertools.product(*[(Fraction(lo), Fraction(hi)) for lo, hi in boxes])


def _check(result, column, box, f):
    """result[:, column] contains f at every corner of box."""
    lo, hi = float(result[0, column]), float(result[1, column])
    for corner in _corners(*box):
        exact = f(*corner)
        assert _inside(lo, hi, exact), (lo, hi, float(exact), corner)


# --- +, -, *, the square, 1 / a, |a|, -a --------------------------------------------


@PROPERTY
@given(intervals(), intervals(), intervals(), intervals())
@example((0.1, 0.1), (0.2, 0.2), (0.1, 0.1), (0.2, 0.2))  # 0.1 + 0.2 rounds both ways
@example((-0.1, -0.1), (-0.2, -0.2), (-0.1, -0.1), (-0.2, -0.2))
def test_a_sum_contains_the_exact_sum(a, b, ga, gb):
    r = iv.add(_number(a, ga), _number(b, gb))
    _check(r, 0, (a, b), lambda x, y: x + y)
    _check(r, 1, (ga, gb), lambda x, y: x + y)


@PROPERTY
@given(intervals(), intervals(), intervals(), intervals())
@example((0.1, 0.1), (-0.2, -0.2), (0.1, 0.1), (-0.2, -0.2))  # opposite signs
@example((-0.1, -0.1), (0.2, 0.2), (-0.1, -0.1), (0.2, 0.2))
def test_a_difference_contains_the_exact_difference(a, b, ga, gb):
    r = iv.sub(_number(a, ga), _number(b, gb))
    _check(r, 0, (a, b), lambda x, y: x - y)
    _check(r, 1, (ga, gb), lambda x, y: x - y)


@PROPERTY
@given(intervals(), intervals(), intervals(), intervals())
@example((0.1, 0.1), (3.0, 3.0), (0.1, 0.1), (0.2, 0.2))
@example((-0.1, -0.1), (3.0, 3.0), (-0.1, -0.1), (0.2, 0.2))
@example((1e-200, 1e-200), (1e-200, 1e-200), (1.0, 1.0), (1.0, 1.0))  # underflows to 0
@example((-1e-200, -1e-200), (1e-200, 1e-200), (1.0, 1.0), (1.0, 1.0))
# the gradient's sum a' b + a b' of two outward products still rounds past the exact one
# where it crosses into the binade above (found by a search of 2e5 random points)
@example((3.774477093711087,) * 2, (2.8648399209246906,) * 2, (-7.999999999999995,) * 2,
         (-3.032525353740473,) * 2)  # fmt: skip
@example((3.774477093711087,) * 2, (2.8648399209246906,) * 2, (7.999999999999995,) * 2,
         (3.032525353740473,) * 2)  # fmt: skip
def test_a_product_and_its_gradient_contain_the_exact_ones(a, b, ga, gb):
    r = iv.mul(_number(a, ga), _number(b, gb))
    _check(r, 0, (a, b), lambda x, y: x * y)
    # d(ab) = a' b + a b': multilinear in (a, a', b, b')
    _check(r, 1, (a, ga, b, gb), lambda x, dx, y, dy: dx * y + x * dy)


@PROPERTY
@given(intervals(), intervals())
@example((0.1, 0.1), (1.0, 1.0))
@example((-0.1, -0.1), (1.0, 1.0))
@example((-0.3, 0.1), (1.0, 1.0))  # straddles 0: the square's upper bound from -0.3
@example((1e-170, 1e-170), (1.0, 1.0))  # a subnormal square
def test_a_square_contains_the_exact_square(a, ga):
    r = iv.sqr(_number(a, ga))
    lo, hi = Fraction(a[0]), Fraction(a[1])
    # x^2 over [lo, hi]: its values at the ends, and 0 where it straddles 0
    for x in (lo, hi, *([Fraction(0)] if lo < 0 < hi else [])):
        assert _inside(r[0, 0], r[1, 0], x * x), (a, r[:, 0])
    assert r[0, 0] >= 0.0
    _check(r, 1, (a, ga), lambda x, dx: 2 * x * dx)


def _one_signed(a):
    return a if a[0] > 0 or a[1] < 0 else (abs(a[1]) or 1.0, abs(a[1]) or 1.0)


@PROPERTY
@given(intervals().map(_one_signed), intervals())
@example((3.0, 3.0), (1.0, 1.0))  # 1/3 rounds both ways
@example((-3.0, -3.0), (1.0, 1.0))
@example((0.1, 0.1), (1.0, 1.0))
@example((1e308, 1e308), (1.0, 1.0))  # 1 / 1e308: subnormal
def test_a_reciprocal_and_its_gradient_contain_the_exact_ones(a, ga):
    r = iv.recip(_number(a, ga))
    _check(r, 0, (a,), lambda x: 1 / x)
    # d(1/a) = -a' / a^2: linear in a', monotone in a where a keeps its sign
    _check(r, 1, (a, ga), lambda x, dx: -dx / (x * x))


@PROPERTY
@given(intervals(), intervals().map(_one_signed), intervals(), intervals())
@example((1.0, 1.0), (3.0, 3.0), (1.0, 1.0), (1.0, 1.0))
@example((-1.0, -1.0), (3.0, 3.0), (1.0, 1.0), (1.0, 1.0))
def test_a_quotient_contains_the_exact_quotient(a, b, ga, gb):
    r = iv.div(_number(a, ga), _number(b, gb))
    _check(r, 0, (a, b), lambda x, y: x / y)
    # d(a/b) = a' / b - a b' / b^2: not monotone in b, so the corners are a part of the hull
    _check(r, 1, (a, ga, b, gb), lambda x, dx, y, dy: dx / y - x * dy / (y * y))


def test_a_reciprocal_where_a_may_vanish_is_unbounded():
    for a in [(-1.0, 1.0), (0.0, 1.0), (-1.0, 0.0), (0.0, 0.0), (-5e-324, 5e-324)]:
        r = iv.recip(_number(a, (1.0, 1.0)))
        assert (r[0] == -math.inf).all() and (r[1] == math.inf).all()


@PROPERTY
@given(intervals(), intervals())
@example((-0.3, 0.1), (1.0, 2.0))  # straddles 0: |a| up to 0.3, gradient in [-2, 2]
@example((-0.1, 0.3), (-2.0, -1.0))
@example((-3.0, -2.0), (1.0, 2.0))
@example((-1e-323, -0.0), (1.0, 1.0))  # a <= 0 on the box, 0 at its end: |a| = -a there
@example((0.0, 1.0), (1.0, 1.0))
def test_an_absolute_value_and_its_generalized_gradient_contain_the_exact_ones(a, ga):
    r = iv.absolute(_number(a, ga))
    lo, hi = Fraction(a[0]), Fraction(a[1])
    for x in (lo, hi, *([Fraction(0)] if lo < 0 < hi else [])):
        assert _inside(r[0, 0], r[1, 0], abs(x)), (a, r[:, 0])
    # on the box |a| is a where a >= 0, -a where a <= 0 (0 at an end included: the forms
    # read the gradient of |a| as a function on the box); where a changes sign inside
    # it, Clarke's gradient: sign(a) a' with sign(a) in [-1, 1]
    signs = {1} if lo >= 0 else {-1} if hi <= 0 else {-1, 0, 1}
    for s, dx in itertools.product(signs, (Fraction(ga[0]), Fraction(ga[1]))):
        assert _inside(r[0, 1], r[1, 1], s * dx), (a, ga, r[:, 1])


@PROPERTY
@given(intervals(), intervals())
def test_a_negation_is_exact(a, ga):
    r = iv.neg(_number(a, ga))
    assert (r[0, 0], r[1, 0], r[0, 1], r[1, 1]) == (-a[1], -a[0], -ga[1], -ga[0])


def test_constants_variables_and_zeros_are_exact():
    c = iv.const(0.1, 3)
    assert (c[:, 0] == 0.1).all() and (c[:, 1:] == 0.0).all()
    v = iv.var(-0.1, 0.3, 1, 3)
    assert v[:, 0].tolist() == [-0.1, 0.3] and v[:, 1:].tolist() == [[0.0, 1.0], [0.0, 1.0]]
    assert iv.is_zero(iv.const(0.0, 3)) and not iv.is_zero(iv.var(0.0, 0.0, 0, 2))
    # a zero factor gives an exact 0, even against an infinite one (no NaN)
    z = iv.mul(iv.const(0.0, 2), _number((-math.inf, math.inf), (1.0, 1.0)))
    assert z.tolist() == [[0.0, 0.0], [0.0, 0.0]]


# --- sin and cos ----------------------------------------------------------------------


_PI = flint.arb.pi()


def _extrema(lo: float, hi: float, phase):
    """The exact angles phase + k pi inside [lo, hi] (at most a few), as arb balls."""
    a, b = flint.arb(lo), flint.arb(hi)
    k = math.floor((lo - float(phase)) / math.pi) - 1
    found = []
    while True:
        x = phase + k * _PI
        if x > b:
            return found
        if x >= a:
            found.append(x)
        elif not x < a:  # undecided at 2500 bits: never, for floats and a transcendental
            raise AssertionError("undecided order")
        k += 1
        if len(found) > 4:
            return found


def _contains_ball(lo: float, hi: float, exact: flint.arb) -> bool:
    """Whether [lo, hi] certainly contains every value of the ball exact."""
    return bool(flint.arb(lo) <= exact and exact <= flint.arb(hi))


def _trig_range(lo, hi, f, phase):
    """f's values at the ends and at its extrema (phase + k pi) inside [lo, hi]."""
    ends = [f(flint.arb(lo)), f(flint.arb(hi))]
    # at an extremum the value is +-1 exactly (the ball of f there straddles it)
    return ends + [flint.arb(round(float(f(x)))) for x in _extrema(lo, hi, phase)]


@st.composite
def angles(draw):
    """An angle interval: a few ulps from an extremum of sin or cos, or anywhere."""
    near = draw(st.booleans())
    if near:
        k = draw(st.integers(-2000, 2000))
        x = float(k * _PI / 2)  # the float nearest k pi / 2 (an extremum of sin or cos)
        x = _step(x, draw(st.integers(-3, 3)))
    else:
        x = draw(st.floats(-1e4, 1e4))
    width = draw(st.sampled_from(["point", "ulps", "wide"]))
    if width == "point":
        return x, x
    if width == "ulps":
        return x, _step(x, draw(st.integers(1, 4)))
    return x, x + draw(st.floats(0.0, 7.0))


def _check_trig(r, a, ga, f, df, f_phase, df_phase):
    for exact in _trig_range(a[0], a[1], f, f_phase):
        assert _contains_ball(r[0, 0], r[1, 0], exact), (a, r[:, 0], exact)
    for exact in _trig_range(a[0], a[1], df, df_phase):
        for dx in ga:
            assert _contains_ball(r[0, 1], r[1, 1], exact * flint.arb(dx)), (a, ga, r[:, 1])


@PROPERTY
@given(angles(), intervals(floats(st.integers(-4, 4))))
@example((1.0, 1.0), (1.0, 1.0))
@example((2.0, 2.0), (1.0, 1.0))
@example((-1.0, -1.0), (1.0, 1.0))
def test_a_sine_and_its_gradient_contain_the_exact_ones(a, ga):
    """|angles| <= 1e4 (the controller's are a few radians): further out the
    extremum test's slack, 1e-12, would have to grow with the angle."""
    r = iv.sin(_number(a, ga))
    _check_trig(r, a, ga, flint.arb.sin, flint.arb.cos, _PI / 2, 0 * _PI)


@PROPERTY
@given(angles(), intervals(floats(st.integers(-4, 4))))
@example((1.0, 1.0), (1.0, 1.0))
@example((2.0, 2.0), (1.0, 1.0))
@example((-1.0, -1.0), (1.0, 1.0))
def test_a_cosine_and_its_gradient_contain_the_exact_ones(a, ga):
    r = iv.cos(_number(a, ga))
    _check_trig(r, a, ga, flint.arb.cos, lambda x: -x.sin(), 0 * _PI, _PI / 2)


def test_sin_and_cos_reach_their_extrema_inside_and_cap_at_one():
    # sin of [1, 2] reaches 1 at pi/2; cos of [3, 4] reaches -1 at pi; a full turn: [-1, 1]
    assert iv.sin(iv.var(1.0, 2.0, 0, 1))[1, 0] == 1.0
    assert iv.cos(iv.var(3.0, 4.0, 0, 1))[0, 0] == -1.0
    assert iv.sin(iv.var(0.0, 7.0, 0, 1))[:, 0].tolist() == [-1.0, 1.0]
    # an angle on no extremum stays away from +-1
    assert iv.cos(iv.var(0.5, 1.0, 0, 1))[1, 0] < 0.9


# --- the slope form (numbers of four rows) ----------------------------------------------

# f(x0, x1) built of every operation, in robustvt's intervals and in mpmath. Constants of
# two rows (iv.const with m > 0) join numbers of four: an operand without a slope form.
_SLOPE_CASES = {
    "product": (
        lambda x, y, m: iv.mul(iv.sin(x), iv.add(y, iv.const(2.0, 3))),
        lambda x, y: mpmath.sin(x) * (y + 2),
    ),
    "square": (lambda x, y, m: iv.sqr(iv.sub(x, y)), lambda x, y: (x - y) ** 2),
    "reciprocal": (
        lambda x, y, m: iv.recip(iv.add(iv.sqr(x), iv.const(0.5, m))),
        lambda x, y: 1 / (x * x + mpmath.mpf(0.5)),
    ),
    "quotient": (
        lambda x, y, m: iv.div(y, iv.add(iv.cos(x), iv.const(2.0, 3))),
        lambda x, y: y / (mpmath.cos(x) + 2),
    ),
    "absolute": (
        lambda x, y, m: iv.absolute(iv.sub(x, iv.mul(y, y))),
        lambda x, y: abs(x - y * y),
    ),
    "cosine": (lambda x, y, m: iv.cos(iv.mul(x, y)), lambda x, y: mpmath.cos(x * y)),
    "negation": (
        lambda x, y, m: iv.neg(iv.mul(x, iv.recip(iv.add(y, iv.const(3.0, m))))),
        lambda x, y: -x / (y + 3),
    ),
    "composite": (
        lambda x, y, m: iv.mul(iv.sqr(iv.add(x, y)), iv.sin(iv.sub(y, x))),
        lambda x, y: (x + y) ** 2 * mpmath.sin(y - x),
    ),
}


@pytest.mark.parametrize("case", sorted(_SLOPE_CASES))
def test_the_slope_form_contains_the_exact_values(case):
    """f(c) lies in rows 2-3 of column 0 (c the box's midpoint), and f(z) in
    f(c) + sum_j s_j (z_j - c_j) at the corners and random points z; rows 0-1 are
    those of the two-row number, bit for bit."""
    f, exact = _SLOPE_CASES[case]
    mpmath.mp.dps = 40
    rng = np.random.default_rng(
        np.random.SeedSequence(2026, spawn_key=(sorted(_SLOPE_CASES).index(case),))
    )
    for width in (1e-6, 0.01, 0.3, 1.5):
        for _ in range(25):
            lo = rng.uniform(-1.5, 1.5, 2)
            hi = lo + width * rng.random(2)
            r = f(iv.var(lo[0], hi[0], 0, -3), iv.var(lo[1], hi[1], 1, -3), -3)
            two = f(iv.var(lo[0], hi[0], 0, 3), iv.var(lo[1], hi[1], 1, 3), 3)
            assert r.shape == (4, 3) and np.array_equal(r[:2], two, equal_nan=True)
            c = [iv.midpoint(lo[j], hi[j]) for j in range(2)]
            fc = exact(*(mpmath.mpf(float(x)) for x in c))
            assert r[2, 0] <= fc <= r[3, 0], (case, lo, hi, r[2:, 0])
            points = [
                *itertools.product(*zip(lo, hi, strict=True)),
                *(lo + (hi - lo) * rng.random((6, 2))),
            ]
            for z in points:
                low, high = mpmath.mpf(float(r[2, 0])), mpmath.mpf(float(r[3, 0]))
                for j in range(2):
                    d = mpmath.mpf(float(z[j])) - mpmath.mpf(float(c[j]))
                    ends = [mpmath.mpf(float(r[k, 1 + j])) * d for k in (2, 3)]
                    low, high = low + min(ends), high + max(ends)
                assert low <= exact(*(mpmath.mpf(float(x)) for x in z)) <= high, (case, z)


def test_a_slope_form_is_not_wider_than_the_mean_value_form_on_a_product():
    """x y over [1, 2] x [1, 2]: the gradient encloses (y, x) in [1, 2]^2, the slopes
    (y(box), x(c)) = ([1, 2], 1.5): narrower where one factor sits at the centre."""
    x, y = iv.var(1.0, 2.0, 0, -3), iv.var(1.0, 2.0, 1, -3)
    r = iv.mul(x, y)
    assert r[2, 0] <= 2.25 <= r[3, 0]
    assert r[2, 2] <= 1.5 <= r[3, 2] and r[3, 2] - r[2, 2] < 1e-12  # x(c) = 1.5: a point
    assert r[0, 2] <= 1.0 and r[1, 2] >= 2.0
