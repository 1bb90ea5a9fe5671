"""Sound upper bounds: enclosures against 40-digit evaluations, brackets against dense grids."""

import dataclasses
import itertools
import types

import mpmath
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robustvt.analysis import intervals as iv
from robustvt.analysis.bounds import (
    KINDS,
    RATE_KINDS,
    SLOTS,
    STANDING_KINDS,
    Problem,
    bound_supremum,
)
from robustvt.analysis.constants import verdict
from robustvt.analysis.deficit import deficit_terms
from robustvt.model import interaction
from robustvt.output.text.constants import verdict_statement
from robustvt.study.schema import load_study
from robustvt.study.space import Space

EVERYTHING = """
seed = 3
[uncertainty]
fx = { rel = 0.1 }
fy = { rel = 0.1 }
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
radius = 40.0
d_x = [20.0, 60.0]
[target]
motion = "circle"
speed = [5.0, 15.0]
"""

# The same with the latency's measurement error: a delay box on the measured x, y, d_x
# (asymmetric, so that a sign error in it shows).
DELAYED = EVERYTHING.replace(
    "dC = { abs = 0.3 }",
    "dC = { abs = 0.3 }\ndelay = { abs = [[-1.5, 2.0], [-1.0, 1.0], [-3.0, 2.5]] }",
)

# A small problem for the brackets: one uncertain quantity, a narrow region.
SMALL = """
seed = 11
[uncertainty]
fy = { rel = 0.1 }
tilt_bias = { abs = 0.03 }
[region]
radius = 10.0
d_x = [30.0, 40.0]
phi = [-0.1, 0.1]
"""

ALPHA = np.array([0.3, 0.5, 0.2])


@pytest.fixture(scope="module")
def everything():
    return Space(load_study(EVERYTHING))


@pytest.fixture(scope="module")
def delayed():
    return Space(load_study(DELAYED))


@pytest.fixture(scope="module")
def spaces(everything, delayed):
    return {"everything": everything, "delayed": delayed}


@pytest.fixture(scope="module")
def small():
    return Space(load_study(SMALL))


# --- an independent evaluation: the matrix formulas of the model, in 40 digits ----------


class _MP:
    sin = staticmethod(mpmath.sin)
    cos = staticmethod(mpmath.cos)


# interaction.interaction_entries, with mpmath in place of numpy: the same formula, 40 digits
_entries_mp = types.FunctionType(
    interaction.interaction_entries.__code__,
    {**interaction.interaction_entries.__globals__, "np": _MP},
)


def exact(problem: Problem, z, face, *, matrix=False) -> mpmath.mpf:
    """The value of problem's kind at the point z on face, by E = I - B B^^-1 in 40 digits
    (with ``matrix``, the loop matrix M there instead)."""
    mpmath.mp.dps = 40
    f = mpmath.mpf
    value = {name: f(float(c)) for name, c in zip(_slot_names(), problem.constv, strict=True)}
    value |= {name: f(float(x)) for name, x in zip(problem.names, z, strict=True)}
    nom = problem.space.nominal

    def physical(name):
        return f(getattr(nom, name)) * (1 + value[f"{name}.rel"]) + value[f"{name}.abs"]

    def direction(g, s1, s2):
        d = [s1, s2]
        d.insert(g // 2, f(1) if g % 2 == 0 else f(-1))
        return mpmath.matrix(d)

    n = direction(face[0], value["n[0]"], value["n[1]"])
    xbar = mpmath.matrix([f(x) for x in problem.space.xbar])
    X = xbar - value["rho"] * n
    psi = value["theta"] + value["direction"]
    V = [value["speed"] * mpmath.sin(psi), f(0), value["speed"] * mpmath.cos(psi)]
    fx, fy, W, dy, D = (physical(k) for k in ("fx", "fy", "W", "dy", "D"))
    e = _entries_mp(X[0], X[1], X[2], value["phi"], value["theta"], *V, fx, fy, W, dy)
    # the measurement: the latency's delay, then the width error (docs/model.md §11)
    delay = [value[f"delay[{k}]"] for k in range(3)]
    measured = [
        X[0] + delay[0],
        X[1] + delay[1],
        (X[2] + delay[2]) * (1 + value["width.rel"]) + value["width.abs"],
    ]
    dX = mpmath.matrix(measured) - X
    Vh = [V[k] * (1 + value[f"velocity.rel[{k}]"]) + value[f"velocity.abs[{k}]"] for k in range(3)]
    hat = [f(getattr(nom, k)) for k in ("fx", "fy", "W", "dy")]
    h = _entries_mp(
        *measured,
        value["phi"] + value["tilt_bias"],
        value["theta"] + value["heading_bias"],
        *Vh,
        *hat,
    )
    A = mpmath.diag([e[0] + value["dA[0]"], e[1] + value["dA[1]"], e[0] + value["dA[0]"]])
    Ah = mpmath.diag([h[0], h[1], h[0]])
    B = mpmath.matrix(3, 3)
    Bh = mpmath.matrix(3, 3)
    for k in range(9):
        i, j = divmod(k, 3)
        B[i, j] = e[2 + k] * (1 + value[f"dB.rel[{k}]"]) + value[f"dB.abs[{k}]"]
        if j == 1:
            B[i, j] *= f(nom.D) / D
        Bh[i, j] = h[2 + k]
    C = mpmath.matrix([e[11] + value["dC[0]"], e[12] + value["dC[1]"], value["dC[2]"]])
    Ch = mpmath.matrix([h[11], h[12], 0])
    eye = mpmath.eye(3)
    E = eye - B * mpmath.inverse(Bh)
    alpha = [f(float(a)) for a in problem.alpha]
    K = Ah + mpmath.diag(alpha)
    if problem.kind == "c_norm":
        c = -((A - Ah) * xbar + (C - Ch) + E * (Ah * xbar + Ch)) + (eye - E) * K * dX
        return mpmath.norm(c)
    M = (A - Ah) + E * K
    if matrix:
        return M
    if problem.kind == "excess":
        M = M - mpmath.diag(alpha)
    if problem.kind == "sym":  # lambda_max(sym M), 40 digits
        return max(mpmath.eigsy((M + M.T) / 2, eigvals_only=True))
    return (n.T * M * n)[0] / (n.T * n)[0]


def _slot_names():
    from robustvt.analysis.bounds import SLOTS

    return SLOTS


def _random_boxes(problem, rng, count, width):
    """Boxes of the given relative half-width around random centres, and a point in each."""
    lo0, hi0 = problem.lower, problem.upper
    span = hi0 - lo0
    centre = lo0 + span * rng.random((count, problem.dim))
    half = width * span
    lo, hi = np.maximum(centre - half, lo0), np.minimum(centre + half, hi0)
    point = lo + (hi - lo) * rng.random((count, problem.dim))
    faces = problem.faces[rng.integers(len(problem.faces), size=count)]
    return lo, hi, faces, point


def violations(problem, evaluate, lo, hi, faces, points):
    """Boxes whose upper bound is below the exact value at a point of the box, or
    whose lower bound at its centre is above the exact value there."""
    out, grad, centre = evaluate(lo, hi, faces, centres=True)
    # the corner the gradient points to: where the value is near its largest on the box
    with np.errstate(invalid="ignore"):  # unbounded gradients: inf - inf
        ascent = np.where(grad[:, 0] + grad[:, 1] > 0, hi, lo)
    bad = []
    for b in range(len(lo)):
        if out[b, 2] == 0:  # wholly outside the region: dropped, no claim
            continue
        try:
            at_points = [exact(problem, z[b], faces[b]) for z in (points, ascent)]
            at_mid = exact(problem, centre[b], faces[b])
            assert np.all(lo[b] <= centre[b]) and np.all(centre[b] <= hi[b])
        except ZeroDivisionError:
            continue  # B^ singular at the point: the value is not defined there
        if not out[b, 0] >= max(at_points) or not out[b, 1] <= at_mid:
            bad.append(b)
    return bad


# --- enclosures ----------------------------------------------------------------------


@pytest.mark.parametrize("study", ["everything", "delayed"])
@pytest.mark.parametrize("kind", KINDS)
def test_enclosures_contain_the_exact_values(spaces, study, kind):
    problem = Problem(spaces[study], ALPHA, kind)
    rng = np.random.default_rng(1)
    for width in (1e-6, 1e-3, 0.05, 0.5):
        lo, hi, faces, points = _random_boxes(problem, rng, 40, width)
        assert violations(problem, problem.evaluate, lo, hi, faces, points) == []


@pytest.mark.parametrize("study", ["everything", "delayed"])
@pytest.mark.parametrize("kind", [k for k in KINDS if k != "sym"])  # (sym: its entries, below)
def test_the_slope_form_alone_contains_the_exact_values(spaces, study, kind):
    """The slope form's bound by itself (not the least of the three forms) is at or
    above the 40-digit value at a random point and at the midpoint of each box, and
    its value at the midpoint encloses the exact one."""
    from robustvt.analysis import enclosures as en

    problem = Problem(spaces[study], ALPHA, kind)
    xbar = np.asarray(problem.space.xbar, dtype=float)
    rng = np.random.default_rng(np.random.SeedSequence(7, spawn_key=(KINDS.index(kind),)))
    checked = 0
    for width in (1e-4, 0.01, 0.1):
        lo, hi, faces, points = _random_boxes(problem, rng, 12, width)
        for b in range(len(lo)):
            q, status = en._enclose(
                lo[b], hi[b], -(problem.dim + 1), faces[b, 0], faces[b, 1],
                en._KIND_CODE[kind], problem.coord, problem.constv, problem.alpha,
                problem.nominal_vector(), xbar, problem.geom,
            )  # fmt: skip
            if status == 0:
                continue
            upper = en._slope_form(q, lo[b], hi[b])
            if kind == "c_norm":  # the kernel's q is |c|^2
                upper = np.sqrt(max(upper, 0.0)) * (1 + 1e-15)
            middle = iv.midpoint(lo[b], hi[b])
            try:
                at_point, at_middle = (exact(problem, z, faces[b]) for z in (points[b], middle))
            except ZeroDivisionError:
                continue
            assert upper >= max(at_point, at_middle), (kind, width, b)
            centre = at_middle**2 if kind == "c_norm" else at_middle
            assert q[2, 0] <= centre <= q[3, 0], (kind, width, b)
            checked += 1
    assert checked >= 12


def test_the_slope_form_of_a_linear_function_is_its_maximum():
    """2 x - 3 y on [0, 1] x [-1, 2]: slopes (2, -3) about the midpoint (0.5, 0.5), so
    the form's bound is the value at the corner (1, -1), 5, up to rounding."""
    from robustvt.analysis import enclosures as en

    lo, hi = np.array([0.0, -1.0]), np.array([1.0, 2.0])
    x, y = iv.var(lo[0], hi[0], 0, -3), iv.var(lo[1], hi[1], 1, -3)
    q = iv.sub(iv.mul(iv.const(2.0, -3), x), iv.mul(iv.const(3.0, -3), y))
    assert q[2, 0] <= -0.5 <= q[3, 0] and q[3, 0] - q[2, 0] < 1e-12  # f(c), outward
    assert q[2, 1] <= 2 <= q[3, 1] and q[2, 2] <= -3 <= q[3, 2]
    assert np.all(q[3, 1:] - q[2, 1:] < 1e-12)  # slopes of a linear function: points
    assert 5.0 <= en._slope_form(q, lo, hi) <= 5.0 + 1e-12
    assert en._slope_form(q[:2], lo, hi) == np.inf  # a number without slopes: no bound


def test_the_norm_bound_takes_each_components_range_apart():
    """c = ((x + y) - y, (x - y) + y, y) on [0, 1] x [-1, 2]: c_i's natural ranges keep
    the dependency ([-3, 4] for c_0), their slope forms do not (c_0 = x exactly), so
    sum_i max c_i^2 over each range is sup |c|^2 = 1 + 1 + 4, up to rounding, where
    sum_i c_i^2's own enclosure is above 30."""
    from robustvt.analysis import enclosures as en

    lo, hi = np.array([0.0, -1.0]), np.array([1.0, 2.0])
    x, y = iv.var(lo[0], hi[0], 0, -3), iv.var(lo[1], hi[1], 1, -3)
    c = (iv.sub(iv.add(x, y), y), iv.add(iv.sub(x, y), y), y)
    upper = en._norm_upper(c, lo, hi)
    assert 6.0 <= upper <= 6.0 + 1e-12
    square = iv.add(iv.add(iv.sqr(c[0]), iv.sqr(c[1])), iv.sqr(c[2]))
    assert square[1, 0] > 30.0


def test_the_slope_form_tightens_the_bound_of_wide_boxes(everything):
    """On boxes a tenth of the region wide, the slope form is the least of the three
    forms on most boxes, and the bound with it never above the bound without it."""
    problem = Problem(everything, ALPHA, "ratio")
    without = Problem(everything, ALPHA, "ratio", slopes=False)
    lo, hi, faces, _ = _random_boxes(problem, np.random.default_rng(5), 200, 0.05)
    tight, _ = problem.evaluate(lo, hi, faces)
    loose, _ = without.evaluate(lo, hi, faces)
    kept = tight[:, 2] > 0
    assert np.all(tight[kept, 0] <= loose[kept, 0])
    assert np.mean(tight[kept, 0] < loose[kept, 0]) > 0.5
    assert np.array_equal(tight[:, 1:], loose[:, 1:])  # the centres' values are the same


@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])  # fmt: skip
@given(
    study=st.sampled_from(["everything", "delayed"]),
    kind=st.sampled_from(KINDS),
    seed=st.integers(0, 2**32 - 1),
    width=st.floats(1e-9, 1.0),
)
def test_enclosures_contain_the_exact_values_hypothesis(spaces, study, kind, seed, width):
    problem = Problem(spaces[study], ALPHA, kind)
    lo, hi, faces, points = _random_boxes(problem, np.random.default_rng(seed), 1, width)
    assert violations(problem, problem.evaluate, lo, hi, faces, points) == []


@pytest.mark.parametrize("kind", ["ratio", "excess"])
def test_each_coordinate_alone_bounds_a_dense_sample_of_its_slice(everything, kind):
    """Each coordinate in turn free over a wide interval, the others fixed at a random
    point: the box's bound is above the float path's values on a dense grid of it (a
    slice where that one coordinate's share of the mean-value form is all there is)."""
    problem = Problem(everything, ALPHA, kind)
    rng = np.random.default_rng(12)
    span = problem.upper - problem.lower
    checked = 0
    for j in range(problem.dim):
        for _ in range(3):
            point = problem.lower + span * rng.random(problem.dim)
            lo, hi = point.copy(), point.copy()
            a, b = np.sort(rng.random(2))
            lo[j], hi[j] = problem.lower[j] + span[j] * a, problem.lower[j] + span[j] * b
            face = problem.faces[rng.integers(len(problem.faces))]
            out, _ = problem.evaluate(lo[None], hi[None], face[None])
            if out[0, 2] == 0:
                continue
            z = np.tile(point, (401, 1))
            z[:, j] = np.linspace(lo[j], hi[j], 401)
            samples = problem.samples(z, np.tile(face, (401, 1)))
            ok = problem.space.valid(samples) & np.any(samples.X != everything.xbar, axis=1)
            if not ok.any():
                continue
            terms = deficit_terms(samples.take(ok), everything.nominal, everything.xbar)
            values = getattr(terms, kind)(ALPHA)
            assert values.max() <= out[0, 0] + 1e-9 * (1 + abs(out[0, 0])), problem.names[j]
            checked += 1
    assert checked > problem.dim


def test_a_planted_underestimate_is_caught(everything):
    """Pull each box's upper bound a quarter of the way toward its midpoint value.

    (Not toward its centre's: Baumann's centre sits at the corner where a monotone
    value is largest, so its value is close to the box's maximum.)
    """
    problem = Problem(everything, ALPHA, "ratio")

    def shrunk(lo, hi, faces, centres):
        out, grad, centre = problem.evaluate(lo, hi, faces, centres=centres)
        mid = 0.5 * (lo + hi)
        at_mid = problem.evaluate(mid, mid, faces)[0][:, 1]  # a point's box: its value
        finite = np.isfinite(out[:, 0]) & np.isfinite(at_mid)
        out[finite, 0] -= 0.25 * (out[finite, 0] - at_mid[finite])
        return out, grad, centre

    lo, hi, faces, points = _random_boxes(problem, np.random.default_rng(2), 40, 1e-3)
    assert violations(problem, shrunk, lo, hi, faces, points) != []


@pytest.mark.parametrize("component", [0, 1, 2])
def test_a_planted_drop_of_a_delay_component_is_caught(delayed, component):
    """An enclosure that forgets one component of the delay (reads it as 0) is caught."""
    problem = Problem(delayed, ALPHA, "c_norm")
    forgetful = object.__new__(Problem)
    coord, constv = problem.coord.copy(), problem.constv.copy()
    slot = SLOTS.index(f"delay[{component}]")
    coord[slot], constv[slot] = -1, 0.0
    forgetful.__dict__.update(problem.__dict__, coord=coord, constv=constv)
    lo, hi, faces, points = _random_boxes(problem, np.random.default_rng(4), 40, 1e-3)
    assert violations(problem, forgetful.evaluate, lo, hi, faces, points) != []
    assert violations(problem, problem.evaluate, lo, hi, faces, points) == []


@pytest.mark.parametrize("study", ["everything", "delayed"])
def test_the_float_path_agrees_with_the_exact_evaluation(spaces, study):
    """Problem.samples feeds the analysis' own kernel: a third formula for the same values."""
    space = spaces[study]
    rng = np.random.default_rng(3)
    for kind in ("ratio", "excess", "c_norm"):
        problem = Problem(space, ALPHA, kind)
        _, _, faces, points = _random_boxes(problem, rng, 20, 0.1)
        samples = problem.samples(points, faces)
        if study == "delayed":  # the delay reaches the kernel, and moves the measurement
            assert np.abs(samples.delay).min(axis=0).max() > 0
        terms = deficit_terms(samples, space.nominal, space.xbar)
        floats = getattr(terms, kind)(ALPHA)
        exacts = [float(exact(problem, z, g)) for z, g in zip(points, faces, strict=True)]
        np.testing.assert_allclose(floats, exacts, rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("kind", ["ratio", "excess", "c_norm"])  # (sym: m' M m, exact() has it)
def test_the_enclosure_contains_the_float_values_at_random_points_of_random_boxes(delayed, kind):
    """deficit_terms on Problem.samples (the analysis' kernel) inside every box's enclosure."""
    problem = Problem(delayed, ALPHA, kind)
    rng = np.random.default_rng(5)
    for width in (1e-4, 0.05, 0.5):
        lo, hi, faces, _ = _random_boxes(problem, rng, 60, width)
        out, _ = problem.evaluate(lo, hi, faces)
        for b in range(len(lo)):
            if out[b, 2] == 0:
                continue
            z = lo[b] + (hi[b] - lo[b]) * rng.random((20, problem.dim))
            samples = problem.samples(z, np.tile(faces[b], (20, 1)))
            ok = problem.space.valid(samples) & np.any(samples.X != delayed.xbar, axis=1)
            if not ok.any():
                continue
            terms = deficit_terms(samples.take(ok), delayed.nominal, delayed.xbar)
            values = getattr(terms, kind)(ALPHA)
            # the float path's own rounding: a relative 1e-9
            assert np.all(values <= out[b, 0] + 1e-9 * (1 + abs(out[b, 0]))), (width, b)


def test_a_delay_box_of_zero_width_is_no_delay(everything):
    """delay = 0 written in the study gives the enclosure of a study without it, bit for bit."""
    zero = Space(load_study(EVERYTHING.replace("dC = { abs = 0.3 }", "dC = { abs = 0.3 }\n"
                                               "delay = { abs = 0.0 }")))  # fmt: skip
    rng = np.random.default_rng(6)
    for kind in KINDS:
        a, b = Problem(everything, ALPHA, kind), Problem(zero, ALPHA, kind)
        assert a.names == b.names
        lo, hi, faces, _ = _random_boxes(a, rng, 30, 0.05)
        np.testing.assert_array_equal(a.evaluate(lo, hi, faces)[0], b.evaluate(lo, hi, faces)[0])


def _linear_term(g_lo, g_hi, lo, hi, c):
    """sup over g in [g_lo, g_hi], z in [lo, hi] of g (z - c): a bilinear form's corners."""
    return max(g * (z - c) for g in (g_lo, g_hi) for z in (lo, hi))


def test_baumanns_centre_minimises_the_mean_value_forms_linear_term():
    """By hand (g in [-1, 3] on [0, 1]: 3 (1 - c) = c, so c = 3/4; monotone: the end where
    the value is largest; unbounded: the midpoint), and against a grid of centres."""
    from robustvt.analysis.bounds import _baumann_centre

    g = np.array([[-1.0, 0.5, -2.0, -np.inf, 1.0], [3.0, 2.0, -0.1, 1.0, 2.0]])
    lo = np.array([0.0, 0.0, 0.0, 0.0, 0.5])
    hi = np.array([1.0, 1.0, 1.0, 1.0, 0.5])
    q = np.column_stack([np.zeros(2), g])
    np.testing.assert_allclose(_baumann_centre(q, lo, hi), [0.75, 1.0, 0.0, 0.5, 0.5])
    rng = np.random.default_rng(8)
    grid = np.linspace(0.0, 1.0, 2001)
    for _ in range(200):
        g_lo, g_hi = np.sort(rng.normal(size=2)) + rng.normal(scale=0.5)
        q = np.array([[0.0, g_lo], [0.0, g_hi]])
        c = _baumann_centre(q, np.zeros(1), np.ones(1))[0]
        assert 0.0 <= c <= 1.0
        best = min(_linear_term(g_lo, g_hi, 0.0, 1.0, x) for x in grid)
        assert _linear_term(g_lo, g_hi, 0.0, 1.0, c) <= best + 1e-12


def test_theta_is_a_coordinate_exactly_where_it_changes_the_value():
    """Static, no absolute velocity error: theta no coordinate, and the float path's ratio
    at random points does not change with theta; a moving target or V^ != 0: a coordinate."""
    import dataclasses

    static = Space(load_study(SMALL))
    problem = Problem(static, ALPHA, "ratio")
    assert "theta" not in problem.names
    rng = np.random.default_rng(9)
    _, _, faces, points = _random_boxes(problem, rng, 200, 0.5)
    samples = problem.samples(points, faces)
    ok = static.valid(samples)
    turned = dataclasses.replace(samples, theta=rng.uniform(-np.pi, np.pi, len(points)))
    ratio = deficit_terms(samples.take(ok), static.nominal, static.xbar).ratio(ALPHA)
    again = deficit_terms(turned.take(ok), static.nominal, static.xbar).ratio(ALPHA)
    assert ok.sum() > 50
    np.testing.assert_array_equal(ratio, again)
    circling = SMALL + '[target]\nmotion = "circle"\nspeed = [5.0, 15.0]\n'
    assert "theta" in Problem(Space(load_study(circling)), ALPHA, "ratio").names
    drift = SMALL.replace("[region]", "velocity = { abs = 0.5 }\n[region]")
    assert "theta" in Problem(Space(load_study(drift)), ALPHA, "ratio").names


def test_the_motion_terms_are_rotated_in_closed_form():
    """A moving target with a heading error and no velocity error: A, C, A^ and C^ depend
    on theta - psi alone (gamma, `_moving_entries`), so every kind's bound of a box is the
    same with theta across its whole range as with theta at one value (the operation-by-
    operation form, `_entries`, meets theta four times in each and widens with it)."""

    study = SMALL.replace("[region]", "heading_bias = { abs = 0.05 }\n[region]")
    study += '[target]\nmotion = "circle"\nspeed = [5.0, 15.0]\n'
    space = Space(load_study(study))
    rng = np.random.default_rng(4)
    for kind in ("ratio", "c_norm"):
        problem = Problem(space, ALPHA, kind)
        j = problem.names.index("theta")
        lo, hi, faces, _ = _random_boxes(problem, rng, 60, 0.1)
        point = lo.copy(), hi.copy()
        point[0][:, j] = point[1][:, j] = 0.5 * (lo[:, j] + hi[:, j])
        lo[:, j], hi[:, j] = problem.lower[j], problem.upper[j]  # theta: all of it
        wide = problem.evaluate(lo, hi, faces)[0]
        narrow = problem.evaluate(*point, faces)[0]
        kept = wide[:, 2] > 0
        assert kept.sum() > 10
        np.testing.assert_allclose(wide[kept, 0], narrow[kept, 0], rtol=1e-9)


# paper_circle's errors (velocity rel only, no width error: dX = 0) on a circling target
CIRCLE = (
    SMALL.replace(
        "fy = { rel = 0.1 }\ntilt_bias = { abs = 0.03 }",
        "fx = { rel = 0.1 }\nfy = { rel = 0.1 }\nW = { rel = 0.1 }\ndy = { abs = 2.0 }\n"
        "D = { rel = 0.05 }\ntilt_bias = { abs = 0.03 }\nheading_bias = { abs = 0.03 }\n"
        "velocity = { rel = 0.1 }",
    )
    + '[target]\nmotion = "circle"\nspeed = 10.5\n'
)


def _c_both(problem, lo, hi, face):
    """|c|^2 on a box by the kernel (`_c_norm`) and by the reference `_c_squared`."""
    from robustvt.analysis import enclosures as en

    m, xbar, nom = problem.dim + 1, np.asarray(problem.space.xbar, float), problem.nominal_vector()
    args = (problem.coord, problem.constv)
    new, status = en._enclose(lo, hi, m, face[0], face[1], en._KIND_CODE["c_norm"], *args,
                              problem.alpha, nom, xbar, problem.geom)  # fmt: skip
    t = en._true_side(lo, hi, m, face[0], *args, nom, xbar, problem.geom)
    a, C, b = t[9]
    Bt = en._true_input(b, t[0][4], nom[4], lo, hi, *args, m)
    ah, h, Ch, _ = en._estimated_model(t[6], t[7], nom, lo, hi, *args, m)
    # E from h - Bt, each side alone (not the kernel's B^ - B as differences)
    E = en._mismatch(h, tuple(Bt), t[6][2], t[8], iv.const(nom[2], m), iv.const(nom[1], m))
    old = en._c_squared(a, C, ah, Ch, tuple(E), t[5], t[4], problem.alpha, xbar, m)
    return new, old, status


def _following_both(x, y, d, phi, along, q, g, xbar, m=1):
    """u = B^^-1 (A^ Xbar + C^) in closed form (`_following`) and as adj(B^) z / det B^
    (`_feed_forward`), from the same interval numbers (paper_static's nominal values)."""
    from robustvt.analysis import enclosures as en

    nom = np.array([294.0, 312.0, 12.0, 5.0, 30.0])
    fx, fy, W, dy = (iv.const(v, m) for v in nom[:4])
    kx = iv.div(d, W)
    ky = iv.div(iv.mul(kx, fy), fx)
    h = en._image(x, y, d, phi, fx, fy, W, dy)[4]
    Y = iv.add(y, iv.div(iv.mul(iv.mul(d, fy), dy), iv.mul(fx, W)))
    sig = iv.sub(iv.cos(phi), iv.div(iv.mul(Y, iv.sin(phi)), fy))
    A1, A2 = iv.neg(iv.mul(iv.div(kx, fx), along)), iv.neg(iv.mul(iv.div(ky, fy), along))
    X1, X2, X3 = (iv.const(v, m) for v in xbar)
    z = (
        iv.add(iv.mul(A1, X1), iv.mul(kx, q)),
        iv.add(iv.mul(A2, X2), iv.mul(ky, g)),
        iv.mul(A1, X3),
    )
    closed = en._following((x, y, d), phi, (along, q, g), sig, nom, np.asarray(xbar), m)
    return closed, en._feed_forward(h, d, sig, W, fy, z, m)


def test_the_command_that_follows_the_target_in_closed_form_is_adj_z_over_det():
    """At random points (Xbar with all three components) the closed form and the adjugate
    agree to 1e-9; on boxes 2% wide each contains the other's value at the box's
    midpoint, and the closed form is the narrower on most of them."""
    rng = np.random.default_rng(np.random.SeedSequence(21, spawn_key=(1,)))
    narrower = 0
    for _ in range(60):
        point = rng.uniform([-60, -50, 20, -0.4, -5, -8, -3], [60, 50, 60, 0.4, 5, 8, 3])
        xbar = [rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(30, 40)]
        closed, adj = _following_both(*(iv.var(v, v, 0, 1) for v in point), xbar)
        for k in range(3):
            assert closed[k][0, 0] == pytest.approx(adj[k][0, 0], rel=1e-9, abs=1e-12)
        box = [iv.var(v - 0.01 * abs(v), v + 0.01 * abs(v), 0, 1) for v in point]
        closed_box, adj_box = _following_both(*box, xbar)
        for k in range(3):
            assert closed_box[k][0, 0] <= adj[k][1, 0] and adj[k][0, 0] <= closed_box[k][1, 0]
            assert adj_box[k][0, 0] <= closed[k][1, 0] and closed[k][0, 0] <= adj_box[k][1, 0]
            width = closed_box[k][1, 0] - closed_box[k][0, 0]
            narrower += width < adj_box[k][1, 0] - adj_box[k][0, 0]
    assert narrower >= 0.8 * 180


@pytest.mark.parametrize("study", ["everything", "delayed", "circle"])
def test_c_as_differences_is_the_same_c_and_narrower(spaces, study):
    """The kernel's c (A - A^ and C - C^ as differences, E met through u = B^^-1 z) and
    the operation-by-operation reference are the same reals: at points both enclosures
    agree to rounding, on boxes each contains the other's value at the point; and on
    boxes 5% wide the differences' natural enclosure is narrower on most of them."""
    space = Space(load_study(CIRCLE)) if study == "circle" else spaces[study]
    problem = Problem(space, ALPHA, "c_norm")
    rng = np.random.default_rng(np.random.SeedSequence(20, spawn_key=(len(study),)))
    lo, hi, faces, points = _random_boxes(problem, rng, 40, 0.05)
    narrower = kept = 0
    for b in range(len(lo)):
        new_p, old_p, status = _c_both(problem, points[b], points[b], faces[b])
        if status == 0 or not np.isfinite(old_p[:2, 0]).all():
            continue
        scale = 1e-9 * abs(old_p[1, 0]) + 1e-12
        assert abs(new_p[0, 0] - old_p[0, 0]) <= scale and abs(new_p[1, 0] - old_p[1, 0]) <= scale
        new, old, _ = _c_both(problem, lo[b], hi[b], faces[b])
        assert new[0, 0] <= old_p[1, 0] and old_p[0, 0] <= new[1, 0]  # the point's value
        kept += 1
        narrower += new[1, 0] - new[0, 0] < old[1, 0] - old[0, 0]
    assert kept >= 20 and narrower >= 0.8 * kept


@pytest.mark.parametrize("study", ["everything", "delayed", "circle"])
def test_the_mismatch_as_differences_is_the_same_E_and_narrower(spaces, study):
    """B^ - B as differences (`_mismatch_difference`, which E = (B^ - B) B^^-1 and so
    M, C_M and the excess take) and h - B of the two sides alone are the same reals: at
    points E agrees to rounding; on boxes 5% wide the differences' E is narrower in sum."""
    from robustvt.analysis import enclosures as en

    space = Space(load_study(CIRCLE)) if study == "circle" else spaces[study]
    problem = Problem(space, ALPHA, "ratio")
    m, xbar, nom = problem.dim + 1, np.asarray(problem.space.xbar, float), problem.nominal_vector()
    args = (problem.coord, problem.constv)
    rng = np.random.default_rng(np.random.SeedSequence(21, spawn_key=(len(study),)))
    lo, hi, faces, points = _random_boxes(problem, rng, 30, 0.05)

    def both(zlo, zhi, face):
        t = en._true_side(zlo, zhi, m, face[0], *args, nom, xbar, problem.geom)
        Bt = en._true_input(t[9][2], t[0][4], nom[4], zlo, zhi, *args, m)
        _, h, _, _ = en._estimated_model(t[6], t[7], nom, zlo, zhi, *args, m)
        rest = (t[6][2], t[8], iv.const(nom[2], m), iv.const(nom[1], m))
        dB = en._mismatch_difference(t, zlo, zhi, *args, nom, m)
        new = np.array(en._mismatch_of(h, tuple(dB), *rest))[:, :2, 0]
        return new, np.array(en._mismatch(h, tuple(Bt), *rest))[:, :2, 0], t[11]

    kept, new_width, old_width = 0, 0.0, 0.0
    for b in range(len(lo)):
        new_p, old_p, status = both(points[b], points[b], faces[b])
        if status == 0 or not np.isfinite(old_p).all():
            continue
        np.testing.assert_allclose(new_p, old_p, rtol=1e-9, atol=1e-12)
        new, old, _ = both(lo[b], hi[b], faces[b])
        assert np.all(new[:, 0] <= old_p[:, 1]) and np.all(old_p[:, 0] <= new[:, 1])
        kept += 1
        new_width += np.sum(new[:, 1] - new[:, 0])
        old_width += np.sum(old[:, 1] - old[:, 0])
    assert kept >= 15 and new_width < 0.8 * old_width


def test_interval_primitives_are_outward():
    """x = 0.1 + 0.2 is not representable: the enclosure of the sum must straddle it."""
    a = iv.var(0.1, 0.1, 0, 1)
    b = iv.const(0.2, 1)
    s = iv.add(a, b)
    exact_sum = mpmath.mpf(0.1) + mpmath.mpf(0.2)
    assert s[0, 0] < exact_sum < s[1, 0]
    p = iv.mul(a, iv.const(3.0, 1))
    assert p[0, 0] <= mpmath.mpf(0.1) * 3 <= p[1, 0]
    # sin of [1, 2] reaches 1 at pi/2; cos of [3, 4] reaches -1 at pi
    assert iv.sin(iv.var(1.0, 2.0, 0, 1))[1, 0] == 1.0
    assert iv.cos(iv.var(3.0, 4.0, 0, 1))[0, 0] == -1.0
    # a zero gradient stays an exact zero (no subnormals), 1 / [-1, 1] is unbounded
    assert iv.mul(iv.var(1.0, 2.0, 0, 2), iv.const(0.0, 2))[1, 1] == 0.0
    r = iv.recip(iv.var(-1.0, 1.0, 0, 1))
    assert r[0, 0] == -np.inf and r[1, 0] == np.inf


# --- branch and bound ------------------------------------------------------------------


def _grid_max(problem, face, axes, points=41):
    """Dense grid over the free axes (the others fixed by restrict), float path."""
    grids = np.meshgrid(*[np.linspace(problem.lower[j], problem.upper[j], points) for j in axes])
    Z = np.tile(problem.lower, (grids[0].size, 1))
    for j, g in zip(axes, grids, strict=True):
        Z[:, j] = g.ravel()
    faces = np.tile(face, (len(Z), 1))
    samples = problem.samples(Z, faces)
    ok = problem.space.valid(samples) & np.any(samples.X != problem.space.xbar, axis=1)
    terms = deficit_terms(samples.take(ok), problem.space.nominal, problem.space.xbar)
    return float(getattr(terms, problem.kind)(problem.alpha).max())


@pytest.mark.parametrize("free", [("rho", "n[0]"), ("fy.rel", "rho", "n[1]")])
def test_bound_brackets_a_dense_grid_on_a_slice(small, free):
    problem = Problem(small, ALPHA, "ratio")
    fixed = {  # three quarters up each range: a model that is really wrong
        name: 0.25 * problem.lower[j] + 0.75 * problem.upper[j]
        for j, name in enumerate(problem.names)
        if name not in free
    }
    face = np.array([4, 0])  # Xe along +d_x: the target farther than desired
    sliced = problem.restrict(faces=face, **fixed)
    axes = [sliced.names.index(n) for n in free]
    grid = _grid_max(sliced, face, axes)
    result = bound_supremum(sliced, time_limit=60, gap=0.01)
    assert result.reached
    assert result.upper >= grid  # sound
    assert result.lower >= grid * 0.98  # the search inside the bound finds the maximum too
    assert result.upper <= grid * 1.02  # within the gap (and the grid's resolution)


def test_upper_bound_is_never_below_the_searched_value(small):
    from robustvt.analysis.constants import analyse

    report, _ = analyse(small.study, alpha=ALPHA, samples=5000, prove=True, time_limit=20)
    for key in ("C_M", "C_M_sym", "C_N", "excess"):
        assert getattr(report, f"{key}_upper") >= getattr(report, key)
    assert report.proof["suprema"]["ratio"]["boxes"] > 0
    assert report.verdict.status in ("proved", "undecided", "refuted")


def test_verdict_three_ways():
    alpha = [0.3, 0.5, 0.2]
    proved = verdict(alpha, 0.1, 0.0, C_M_upper=0.15, C_N_upper=0.0, excess=-0.1,
                     excess_upper=-0.05, radius=15.0)  # fmt: skip
    assert proved.status == "proved" and proved.decay_status == "proved"
    assert "proved" in verdict_statement(proved) and "holds" not in verdict_statement(proved)
    undecided = verdict(alpha, 0.1, 0.0, C_M_upper=0.25, C_N_upper=0.0, excess=-0.1,
                        excess_upper=0.01, radius=15.0)  # fmt: skip
    assert undecided.status == "undecided" and undecided.decay_status == "undecided"
    assert "by 0.05" in verdict_statement(undecided)
    refuted = verdict(alpha, 0.2, 0.0, excess=0.01)
    assert refuted.status == "refuted" and refuted.decay_status == "refuted"
    # the threshold itself: alpha_min = C_M upper bound is not a proof
    assert verdict(alpha, 0.1, 0.0, C_M_upper=0.2).status == "undecided"
    # an ultimate bound outside the invariant ball is no claim
    far = verdict(alpha, 0.1, 3.0, C_M_upper=0.15, C_N_upper=3.0, radius=15.0)
    assert far.status == "proved" and far.ultimate_bound_proved is None
    near = verdict(alpha, 0.1, 0.3, C_M_upper=0.15, C_N_upper=0.3, radius=15.0)
    assert near.ultimate_bound_proved == pytest.approx(0.3 / 0.05)


def test_each_step_bounds_a_full_batch(small):
    """Best first, in batches: once enough boxes are alive, a step splits `batch` of them
    (a step of one box at a time is a slow search that still looks right)."""
    problem = Problem(small, ALPHA, "ratio")
    steps = []
    # no budget of boxes (its arithmetic with inf once made every step one box): the
    # search stops when 3000 boxes are alive
    bound_supremum(
        problem, time_limit=np.inf, gap=0.0, batch=256, max_boxes=3000,
        progress=lambda lower, upper, boxes, left: steps.append((boxes, left)),
    )  # fmt: skip
    assert steps[-1][1] >= 3000
    grown = [b1 - b0 for (b0, left), (b1, _) in itertools.pairwise(steps) if left >= 256]
    assert grown and min(grown) >= 256


@pytest.mark.parametrize("name", ["paper_static", "paper_circle"])
def test_upper_bounds_of_the_shipped_studies_are_above_what_search_finds(name):
    from robustvt.analysis.constants import analyse

    study = load_study(name, analysis={"samples": 5000, "starts": 2})
    # the default budget, each gap closed in turn (decision mode spends nothing on a
    # supremum whose verdict is refuted at once: no upper bound to compare)
    report, _ = analyse(study, prove=True, evaluations=20_000, gap=0.02)
    assert report.C_M_upper is not None and report.excess_upper is not None
    for key in ("C_M", "C_M_sym", "C_N", "excess"):
        upper = getattr(report, f"{key}_upper")  # None: no finite bound within the budget, no claim
        assert upper is None or upper >= getattr(report, key)
    # lambda_max(sym M) bounds the ratio, and the excess is the ratio less a positive term
    assert report.C_M_sym_upper is None or report.C_M_sym_upper >= report.C_M
    assert report.excess <= report.C_M - min(report.gains) * (1 - 1e-9)


# --- the image rate, for the latency's delay box ------------------------------------------


def test_interval_abs_encloses_the_value_and_a_generalized_gradient():
    rng = np.random.default_rng(7)
    for _ in range(300):
        lo, hi = np.sort(rng.uniform(-2, 2, 2))
        c = rng.uniform(-1, 1)
        x = iv.var(lo, hi, 0, 2)
        # f(z) = |sin(z) - c|: the mean-value form from the midpoint holds at every point
        f = iv.absolute(iv.sub(iv.sin(x), iv.const(c, 2)))
        mid = 0.5 * (lo + hi)
        fm = iv.absolute(iv.sub(iv.sin(iv.var(mid, mid, 0, 2)), iv.const(c, 2)))
        for z in np.linspace(lo, hi, 25):
            exact_value = abs(mpmath.sin(mpmath.mpf(z)) - mpmath.mpf(c))
            assert f[0, 0] <= exact_value <= f[1, 0]
            g_lo, g_hi = iv._mul_iv(f[0, 1], f[1, 1], z - mid, z - mid)
            assert fm[0, 0] + g_lo - 1e-12 <= exact_value <= fm[1, 0] + g_hi + 1e-12
    # by hand: |z - 0.3| on [0, 1] is [0, 0.7] with slope in [-1, 1]; on [0.5, 1] slope 1
    straddle = iv.absolute(iv.sub(iv.var(0.0, 1.0, 0, 2), iv.const(0.3, 2)))
    assert straddle[0, 0] == 0.0 and 0.7 <= straddle[1, 0] < 0.7 + 1e-15
    assert -1 - 1e-15 < straddle[0, 1] <= -1.0 and 1.0 <= straddle[1, 1] < 1 + 1e-15
    right = iv.absolute(iv.sub(iv.var(0.5, 1.0, 0, 2), iv.const(0.3, 2)))
    assert right[0, 0] <= 0.2 <= right[1, 0] and 1 - 1e-15 < right[0, 1] <= 1.0 <= right[1, 1]
    left = iv.absolute(iv.var(-1.0, -0.5, 0, 2))
    assert (left[0, 0], left[1, 0], left[0, 1], left[1, 1]) == (0.5, 1.0, -1.0, -1.0)


def _rate_values(problem, z, faces):
    """The float path of a rate kind: robustness.image_rate (u from control) and its B."""
    from robustvt.analysis.deficit import image_rate, true_model
    from robustvt.model.quantization import command_error

    space = problem.space
    samples = problem.samples(z, faces)
    ok = space.valid(samples)
    samples = samples.take(ok)
    kind = problem.kind
    i, sign = int(kind[-2]), (1.0 if "+" in kind else -1.0)
    if kind.startswith("standing"):
        A, _, C = true_model(samples, space.nominal)
        return ok, sign * (np.einsum("nj,nj->n", A[:, i], samples.X) + C[:, i])
    rate, B = image_rate(samples, problem.alpha, space.nominal, space.xbar, with_B=True)
    return ok, sign * rate[:, i] + np.abs(B[:, i]) @ command_error(space.study)


def rate_violations(problem, evaluate, lo, hi, faces, rng, per_box=20):
    """Boxes whose enclosure misses the float rate at a random point of the box."""
    out, _, centre = evaluate(lo, hi, faces, centres=True)
    bad = []
    for b in range(len(lo)):
        if out[b, 2] == 0:
            continue
        z = lo[b] + (hi[b] - lo[b]) * rng.random((per_box, problem.dim))
        z[0] = centre[b]  # where the lower bound is taken
        ok, values = _rate_values(problem, z, np.tile(faces[b], (per_box, 1)))
        if not len(values):
            continue
        slack = 1e-9 * (1 + np.abs(values))  # the float path's own rounding
        above = values > out[b, 0] + slack
        mid_below = ok[0] and out[b, 3] == 2 and out[b, 1] > values[0] + slack[0]
        if above.any() or mid_below:
            bad.append(b)
    return bad


@pytest.mark.parametrize("kind", [*RATE_KINDS, *STANDING_KINDS])
def test_the_rate_enclosures_contain_the_image_rate(delayed, kind):
    """Against image_rate: the command from control(), then A X + B u + C, a second formula."""
    problem = Problem(delayed, ALPHA, kind)
    rng = np.random.default_rng(8)
    for width in (1e-6, 1e-3, 0.05, 0.5):
        lo, hi, faces, _ = _random_boxes(problem, rng, 30, width)
        assert rate_violations(problem, problem.evaluate, lo, hi, faces, rng) == []


@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])  # fmt: skip
@given(
    kind=st.sampled_from([*RATE_KINDS, *STANDING_KINDS]),
    seed=st.integers(0, 2**32 - 1),
    width=st.floats(1e-9, 1.0),
)
def test_the_rate_enclosures_contain_the_image_rate_hypothesis(delayed, kind, seed, width):
    problem = Problem(delayed, ALPHA, kind)
    rng = np.random.default_rng(seed)
    lo, hi, faces, _ = _random_boxes(problem, rng, 2, width)
    assert rate_violations(problem, problem.evaluate, lo, hi, faces, rng) == []


@pytest.mark.parametrize("planted", ["command error", "delay[1]"])
def test_a_planted_drop_in_the_rate_enclosure_is_caught(delayed, planted):
    """Forget the command error's share, or one delay component: the float rate escapes."""
    problem = Problem(delayed, ALPHA, "rate+[1]")
    forgetful = object.__new__(Problem)
    geom, coord, constv = problem.geom.copy(), problem.coord.copy(), problem.constv.copy()
    if planted == "command error":
        geom[8:] = 0.0
    else:
        slot = SLOTS.index(planted)
        coord[slot], constv[slot] = -1, 0.0
    forgetful.__dict__.update(problem.__dict__, geom=geom, coord=coord, constv=constv)
    rng = np.random.default_rng(9)
    lo, hi, faces, _ = _random_boxes(problem, rng, 40, 1e-4)
    assert rate_violations(problem, forgetful.evaluate, lo, hi, faces, rng) != []


def test_the_image_rate_is_alpha_xe_less_m_xe_less_c(delayed):
    """X' = diag(alpha) Xe - M Xe - c (the split the rate enclosure uses), to rounding."""
    from robustvt.analysis.deficit import image_rate

    problem = Problem(delayed, ALPHA, "ratio")
    _, _, faces, points = _random_boxes(problem, np.random.default_rng(10), 500, 0.5)
    samples = problem.samples(points, faces)
    samples = samples.take(delayed.valid(samples))
    rate = image_rate(samples, ALPHA, delayed.nominal, delayed.xbar)
    terms = deficit_terms(samples, delayed.nominal, delayed.xbar)
    split = ALPHA * terms.Xe - np.einsum("nij,nj->ni", terms.M(ALPHA), terms.Xe) - terms.c(ALPHA)
    # to 1e-14 of the largest rate (the rate is a sum of terms that cancel)
    np.testing.assert_allclose(rate, split, rtol=0, atol=1e-14 * np.abs(rate).max())
    assert np.abs(samples.delay).max() > 0.5  # the delay is in it


# --- decision mode: thresholds, parking, the witness ---------------------------------------

from robustvt.analysis.bounds import Search, prove, thresholds  # noqa: E402


def test_a_search_parked_at_a_threshold_decides_and_then_tightens_soundly(small):
    """Boxes below the threshold are never split; the decision and the later gap both
    bracket the dense grid's maximum (a planted park above the threshold decides wrongly)."""
    problem = Problem(small, ALPHA, "ratio")
    face = np.array([4, 0])
    sliced = problem.restrict(faces=face, **{"fy.rel": 0.05, "tilt_bias": 0.02, "phi": 0.05})
    axes = [sliced.names.index(n) for n in ("rho", "n[0]", "n[1]")]
    grid = _grid_max(sliced, face, axes, points=25)
    above = Search(sliced, threshold=grid * 0.9)  # the maximum above it: never decided below
    above.run(evaluations=20_000, target=grid * 0.9)
    assert above.stopped == "decided" and above.best >= grid * 0.9 and above.upper >= grid
    # a threshold just above the maximum: decided only once every box is below it
    below = Search(sliced, threshold=grid * 1.05)
    below.run(evaluations=200_000, target=grid * 1.05)
    assert below.stopped == "decided" and grid <= below.upper < grid * 1.05
    assert below.boxes_left > 0 and len(below.pool) == 0  # every box left is parked
    below.set_threshold(-np.inf)
    below.run(evaluations=200_000, gap=0.01)
    assert below.stopped == "gap" and grid <= below.upper <= grid * 1.02


def test_the_witness_is_a_point_of_the_region_whose_exact_value_is_the_lower_bound(small):
    problem = Problem(small, ALPHA, "ratio")
    result = bound_supremum(problem, time_limit=np.inf, gap=0.0, evaluations=4000)
    w = result.witness
    assert w is not None and w["value"] == result.lower
    z = np.array([w["point"][n] for n in problem.names])
    assert np.all(problem.lower <= z) and np.all(z <= problem.upper)
    samples = problem.samples(z[None, :], np.array([w["face"]]))
    assert problem.space.valid(samples).all()  # inside the region (the guard included)
    assert float(exact(problem, z, w["face"])) >= result.lower - 1e-12 * abs(result.lower)


class _Stub:
    def __init__(self, best, upper):
        self.best, self.upper = best, upper


def test_thresholds_follow_the_verdicts():
    """Theorem 1 first (alpha_min), the excess at 0; once proved, the ultimate bound's pair."""

    def need(m, x, n, radius=10.0):
        s = {"ratio": _Stub(*m), "excess": _Stub(*x), "c_norm": _Stub(*n)}
        return thresholds(s, 0.2, radius)

    assert need((0.1, 0.3), (-0.1, 0.05), (0.0, 0.0)) == {"ratio": 0.2, "excess": 0.0}
    assert need((0.25, 0.3), (-0.1, -0.01), (1.0, 5.0)) == {}  # refuted; decay proved
    assert need((0.1, 0.15), (0.01, 0.2), (0.0, 0.0)) == {}  # C_N = 0: nothing more
    # C_M in [0.1, 0.17], C_N in [0.2, 0.6]: gaps g_M = 0.7, g_N = 2, each closed by the
    # same fraction lam: 0.2 (1 + 2 lam) = 10 (0.2 - 0.1 (1 + 0.7 lam)), lam = 0.8 / 1.1,
    # so C_M below 0.1 (1 + 0.7 lam); C_N below 10 (0.2 - 0.17) for now
    lam = 0.8 / 1.1
    got = need((0.1, 0.17), (-0.1, -0.01), (0.2, 0.6))
    assert got["ratio"] == pytest.approx(0.1 * (1 + 0.7 * lam)) and got["c_norm"] == pytest.approx(
        0.3
    )
    assert 0.2 * (1 + 2 * lam) == pytest.approx(10 * (0.2 - got["ratio"]))  # the plan's bound
    # C_M upper 0.19: C_N's threshold 10 (0.2 - 0.19) = 0.1 is below C_N found (0.2), so a
    # search of C_N could only stop at once; C_M alone, below its plan (g_M = 0.9,
    # lam = 0.8 / 1.3; < 0.2 - 0.2 / 10)
    want = {"ratio": pytest.approx(0.1 * (1 + 0.9 * 0.8 / 1.3))}
    assert need((0.1, 0.19), (-0.1, -0.01), (0.2, 0.6)) == want
    # C_M found <= 0 (planned: halfway to alpha_min, 0.1), C_N found 1.5 at its threshold
    # 10 (0.2 - 0.18): C_M below 0.2 - 1.5 / 10 = 0.05, what lets C_N's search decide
    assert need((-0.01, 0.18), (-0.1, -0.01), (1.5, 3.0)) == {"ratio": pytest.approx(0.05)}
    # g_M = 0.5, g_N = 3.5: lam = 0.8 / 1.2, C_M planned below 0.1 (1 + 0.5 lam) < 0.15 too
    want = {"ratio": pytest.approx(0.1 * (1 + 0.5 * 0.8 / 1.2)), "c_norm": pytest.approx(0.5)}
    assert need((0.1, 0.15), (-0.1, -0.01), (0.2, 0.9)) == want
    # C_M's gap small (10%), C_N's large (650%), as on paper_circle: C_M is asked for part
    # of its gap too, lam = 0.8 / 1.4 (the same relative room, 0.1 * 5/3 > 0.11, asked
    # nothing more of C_M and all of the proof of C_N, whose gap closes slowly)
    want = {"ratio": pytest.approx(0.1 * (1 + 0.1 * 0.8 / 1.4)), "c_norm": pytest.approx(0.9)}
    assert need((0.1, 0.11), (-0.1, -0.01), (0.2, 1.5)) == want
    # C_N's gap not finite: the same relative room, 0.1 * 5/3 > 0.15: C_N alone
    assert need((0.1, 0.15), (-0.1, -0.01), (0.2, np.inf)) == {"c_norm": pytest.approx(0.5)}
    assert need((0.1, 0.15), (-0.1, -0.01), (0.2, 0.4)) == {}  # 0.4 < 10 (0.2 - 0.15): proved
    assert need((0.1, 0.15), (-0.1, -0.01), (1.0, 2.0)) == {}  # found outside: out of reach
    assert need((0.1, 0.15), (-0.1, -0.01), (0.2, 0.6), radius=None) == {}


@dataclasses.dataclass
class _Result:
    lower: float
    upper: float
    decision: dict | None = None


class _Toy:
    """Stands in for :class:`Search` in decide_verdicts, with its stopping rules: each
    batch of 16 boxes takes a tenth off the gap between the value found and the upper
    bound; a run against a target stops at once where that target is decided (below
    it, or the value found at it), as the real search does."""

    def __init__(self, kind, best, upper, shrink=0.9):
        self.kind, self.best, self.upper, self.shrink = kind, best, upper, shrink
        self.boxes, self.seconds, self.batch, self.stopped = 0, 0.0, 16, ""
        self.runs = []  # (target, value found) per run
        self.marks = []  # (boxes, gap), as Search keeps them

    def set_threshold(self, threshold):
        pass

    def run(self, *, time_limit=np.inf, evaluations=np.inf, gap=0.0, target=None,
            progress=None):  # fmt: skip
        self.runs.append((target, self.best))
        assert len(self.runs) < 1000, f"{self.kind}: the decision loop goes round for ever"
        budget = self.boxes + evaluations
        while True:
            self.marks.append((self.boxes, self.upper - self.best))
            if target is not None and (self.upper < target or self.best >= target):
                self.stopped = "decided"
            elif self.upper - self.best <= gap * abs(self.best):
                self.stopped = "gap"
            elif self.boxes >= budget:
                self.stopped = "boxes"
            else:
                self.boxes += self.batch
                self.upper = self.best + self.shrink * (self.upper - self.best)
                continue
            return self.stopped

    def result(self, *, time_limit, gap, target):
        return _Result(self.best, self.upper)


def _toy_decision(monkeypatch, start, a, **options):
    """decide_verdicts over :class:`_Toy` searches started at ``start`` (kind -> the toy's
    arguments), alpha_min ``a``: (its result, the toys by kind)."""
    from robustvt.analysis import bounds

    made = {}

    def search(kind, **kw):
        made[kind] = _Toy(kind, *start[kind])
        return made[kind]

    monkeypatch.setattr(bounds, "Search", search)
    monkeypatch.setattr(bounds, "Problem", lambda space, alpha, kind: kind)
    monkeypatch.setattr(bounds, "warm", lambda space, alpha: None)
    return bounds.decide_verdicts(None, [a, 0.3, 0.3], {}, **options), made


def test_the_decision_loop_ends_where_c_n_found_is_at_its_threshold(monkeypatch):
    """As in the latency cell of test_a_sweep_with_proofs_proves_its_latency_cells_too:
    Theorem 1 just proved (C_M upper 0.2499 < 0.25 there), C_N found 2.03 above its
    threshold radius (0.25 - C_M upper). A search of C_N stops at once there (its value
    found is at its target) without a box: picked again each turn (it had the fewest
    boxes), it went round for ever. C_M must fall first; then C_N is searched and the
    ultimate bound decided."""
    # (value found, upper bound) of each supremum when the decision starts: C_M's search
    # proves Theorem 1 first (two batches), just below alpha_min
    start = {"ratio": (0.0369, 0.3), "excess": (-0.23, -1e-4), "c_norm": (2.03, 10.0),
             "sym": (0.0, 1.0)}  # fmt: skip
    radius, a = 14.6, 0.25
    out, made = _toy_decision(monkeypatch, start, a, evaluations=4000, radius=radius)
    assert all(best < target for target, best in made["c_norm"].runs if target is not None)
    assert out["ratio"].upper < a and out["c_norm"].upper < radius * (a - out["ratio"].upper)
    assert out["ratio"].decision["boxes"] < 16_000  # decided within the pool


def test_boxes_to_decide_extrapolates_the_gap_over_the_last_doubling():
    """gap = 10 / boxes: from 1,600 boxes, 4,800 more bring it to 10 / 6,400."""
    from robustvt.analysis.bounds import boxes_to_decide

    marks = [(b, 10.0 / b) for b in (100, 200, 400, 800, 1600)]
    assert boxes_to_decide(marks, 10.0 / 6400) == pytest.approx(4800, rel=1e-9)
    assert boxes_to_decide([(b, 1e-3 * b**-2) for b in (100, 400)], 1e-3 / 800**2) == (
        pytest.approx(400, rel=1e-9)  # the fit takes the mark at half the boxes, or below
    )
    bends = [(100, 1.0), (400, 0.25), (800, 0.2), (1600, 0.16)]  # the last doubling rules
    slow = np.log(0.2 / 0.16) / np.log(2)
    assert boxes_to_decide(bends, 0.08) == pytest.approx(1600 * (2 ** (1 / slow) - 1))
    assert boxes_to_decide(marks, 1.0) == 0.0  # below it already
    assert boxes_to_decide(marks, 0.0) == np.inf  # the value found is at the threshold
    assert boxes_to_decide([(100, 1.0), (200, 1.0)], 0.5) == np.inf  # not closing
    assert boxes_to_decide([(800, 1.0), (1000, 0.5)], 0.1) == np.inf  # no doubling yet


def test_the_decision_spends_its_budget_on_the_verdict_that_closes_first(monkeypatch):
    """Theorem 1 needs ~2,200 boxes, the decay condition ~15,000, of a pool of 4,000:
    an even share (the fewest boxes first) left both undecided; the prediction proves
    Theorem 1 within the pool, and the decay condition keeps what is left."""
    start = {"ratio": (0.1, 0.3, 0.99), "excess": (-0.01, 1.0, 0.995),
             "c_norm": (0.0, 0.0, 0.9), "sym": (0.0, 1.0, 0.9)}  # fmt: skip
    a = 0.15
    out, _ = _toy_decision(monkeypatch, start, a, evaluations=1000, radius=None)
    assert out["ratio"].upper < a  # proved
    assert out["ratio"].decision["boxes"] <= 4000
    assert out["excess"].upper > 0  # undecided: too slow for the pool either way


@pytest.mark.slow
@pytest.mark.parametrize("alpha", [[0.3, 0.5, 0.2], [0.2, 0.2, 0.2], [0.05, 0.5, 0.5]])
def test_decision_mode_and_gap_mode_agree_wherever_both_finish(small, alpha):
    """The same verdicts from both modes, and each bracket holds the other's best value."""
    lowers = {"ratio": -np.inf, "sym": -np.inf, "c_norm": -np.inf, "excess": -np.inf}
    radius = 5.0
    decided = prove(small, alpha, lowers, evaluations=20_000, decide=True, radius=radius)
    gapped = prove(small, alpha, lowers, evaluations=20_000, gap=0.001)

    def verdicts(b):
        v = verdict(alpha, b["ratio"].lower, b["c_norm"].lower, C_M_upper=b["ratio"].upper,
                    C_N_upper=b["c_norm"].upper, excess=b["excess"].lower,
                    excess_upper=b["excess"].upper, radius=radius, proof_run=True)  # fmt: skip
        return {"theorem1": v.status, "decay": v.decay_status}

    one, two = verdicts(decided), verdicts(gapped)
    both = [k for k in one if "undecided" not in (one[k], two[k])]
    assert both, (one, two)  # something to compare
    assert all(one[k] == two[k] for k in both), (one, two)
    for kind in ("ratio", "excess", "c_norm"):
        a, b = decided[kind], gapped[kind]
        assert a.lower <= b.upper and b.lower <= a.upper


def test_a_decision_by_time_alone_counts_its_boxes(small):
    """With a time limit and no box budget (``cm --prove --time-limit``), the decision's
    record counts the boxes it bounded: it read inf - inf = nan, and cm.json refused it."""
    lowers = {"ratio": -np.inf, "sym": -np.inf, "c_norm": -np.inf, "excess": -np.inf}
    found = prove(small, ALPHA, lowers, time_limit=1.0, decide=True, radius=5.0)
    decision = found["ratio"].to_dict()["decision"]
    assert 0 < decision["boxes"] <= sum(found[k].boxes for k in found)  # then the tightening
    assert 0 < decision["seconds"] <= 1.0 + 0.5


@pytest.mark.parametrize("kind", ["ratio", "c_norm", "excess"])
def test_a_small_batch_on_one_thread_is_the_same_kernel_as_a_large_one(delayed, kind):
    """One build serves every batch (a first run compiles the largest kernel once): a
    batch below SERIAL_BELOW runs it on one thread, bit for bit what the same boxes give
    inside a batch the pool shares; numba's thread count is restored after."""
    import numba

    from robustvt.analysis.enclosures import SERIAL_BELOW

    problem = Problem(delayed, ALPHA, kind)
    lo, hi, faces, _ = _random_boxes(problem, np.random.default_rng(7), SERIAL_BELOW + 9, 0.05)
    before = numba.get_num_threads()
    whole, whole_grad = problem.evaluate(lo, hi, faces)
    part, part_grad = problem.evaluate(lo[:9], hi[:9], faces[:9])
    assert numba.get_num_threads() == before
    np.testing.assert_array_equal(part, whole[:9])
    np.testing.assert_array_equal(part_grad, whole_grad[:9])


# --- lambda_max(sym M): the symmetric interval matrix ---------------------------------


def _exact_lambda_max(s6):
    """The largest eigenvalue of the symmetric matrix (S_00, S_11, S_22, S_01, S_02, S_12),
    its floats taken exactly, in 40 digits."""
    mpmath.mp.dps = 40
    a, b, c, d, e, f = (mpmath.mpf(float(x)) for x in s6)
    return max(mpmath.eigsy(mpmath.matrix([[a, d, e], [d, b, f], [e, f, c]]), eigvals_only=True))


def _symmetric_cases(rng):
    """Symmetric 3 x 3 matrices: random, of repeated and clustered eigenvalues, diagonal,
    rank one, zero, and of entries far apart in size."""
    cases = [rng.normal(size=6) * 10.0 ** rng.integers(-6, 4) for _ in range(300)]
    for _ in range(100):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        lam = rng.normal(size=3)
        lam[1] = lam[0] * (1 + rng.choice([0.0, 1e-15, 1e-9, 1e-5]))  # clustered at the top
        lam = -np.sort(-lam) if rng.random() < 0.5 else lam
        S = (q * lam) @ q.T
        cases.append(np.array([S[0, 0], S[1, 1], S[2, 2], S[0, 1], S[0, 2], S[1, 2]]))
    cases += [np.zeros(6), np.array([1.0, 1, 1, 0, 0, 0]), np.array([2.0, -1, 0.5, 0, 0, 0]),
              np.array([1.0, 1, 1, 1, 1, 1]), np.array([1e-300, 0, 0, 1e-300, 0, 0]),
              np.array([1e8, 1e-8, 0, 1e-4, 0, 1e-12])]  # fmt: skip
    return cases


def test_the_lambda_max_bound_is_above_the_exact_eigenvalue_and_close_to_it():
    """_lambda_max_upper against 40-digit eigenvalues of the same floats: never below,
    and within 1e-6 of the matrix's scale above (the margin proved, not Gershgorin's)."""
    from robustvt.analysis import enclosures as en

    rng = np.random.default_rng(np.random.SeedSequence(20, spawn_key=(1,)))
    for s6 in _symmetric_cases(rng):
        upper = en._lambda_max_upper(*s6)
        exact_value = _exact_lambda_max(s6)
        assert upper >= exact_value, s6
        assert upper - exact_value <= 1e-6 * np.abs(s6).max() + 1e-290, s6  # (squares underflow)


def test_positive_definiteness_is_proved_only_where_it_holds():
    """mu I - S is proved positive definite above lambda_max and never at or below it
    (nor for an indefinite or a singular matrix)."""
    from robustvt.analysis import enclosures as en

    def pd(mu, s6):
        return en._positive_definite(
            (mu - s6[0], mu - s6[0]), (mu - s6[1], mu - s6[1]), (mu - s6[2], mu - s6[2]),
            (-s6[3], -s6[3]), (-s6[4], -s6[4]), (-s6[5], -s6[5]),
        )  # fmt: skip

    rng = np.random.default_rng(np.random.SeedSequence(20, spawn_key=(2,)))
    for s6 in _symmetric_cases(rng)[:300]:
        lam = float(_exact_lambda_max(s6))
        scale = np.abs(s6).max()
        assert not pd(lam - 1e-3 * scale, s6) or scale == 0
        assert pd(lam + 1e-3 * scale + 1e-300, s6) or scale == 0
    # the middle eigenvalue's minor and the last minor's sign: each caught alone
    assert not pd(0.0, np.array([-1.0, 1.0, -1.0, 0, 0, 0]))  # second minor negative
    assert not pd(0.0, np.array([-1.0, -1.0, 1.0, 0, 0, 0]))  # det negative, minors 1, 2 > 0
    assert not pd(1.0, np.array([0.0, 0.0, 0.0, 1.0, 0, 0]))  # singular: det = 0
    assert not pd(1.0, np.array([0.0, 0.0, 0.5, 0.0, 1.0, 0.0]))  # leading 2 x 2 fine, det < 0


def test_the_interval_matrix_bound_covers_its_members_and_is_attained():
    """_hertz_upper over [lo, hi]: at or above lambda_max of symmetric matrices drawn in
    it (their corners too), within 1e-6 of the best of them (the bound is attained at a
    vertex matrix), and never above Rohn's lambda_max(S_c) + rho(S_delta)."""
    from robustvt.analysis import enclosures as en

    rng = np.random.default_rng(np.random.SeedSequence(20, spawn_key=(3,)))
    for _ in range(60):
        centre, half = rng.normal(size=6), rng.random(6) * rng.choice([1e-6, 0.1, 1.0])
        lo, hi = centre - half, centre + half
        upper = en._hertz_upper(lo, hi)
        corners = lo + (hi - lo) * rng.integers(0, 2, size=(64, 6))
        inside = lo + (hi - lo) * rng.random((64, 6))
        found = max(float(_exact_lambda_max(s6)) for s6 in np.vstack([corners, inside]))
        vertices = [np.r_[hi[:3], [hi[3] if a > 0 else lo[3], hi[4] if b > 0 else lo[4],
                                   hi[5] if a * b > 0 else lo[5]]]
                    for a in (1, -1) for b in (1, -1)]  # fmt: skip
        attained = max(float(_exact_lambda_max(v)) for v in vertices)
        assert upper >= max(found, attained) and attained >= found - 1e-12
        assert upper - attained <= 1e-6 * (np.abs(np.r_[lo, hi]).max())
        c = lambda x: np.array([[x[0], x[3], x[4]], [x[3], x[1], x[5]], [x[4], x[5], x[2]]])  # noqa: E731
        rohn = np.linalg.eigvalsh(c(centre)).max() + np.abs(c(half)).sum(axis=1).max()
        assert upper <= rohn + 1e-9 * (1 + abs(rohn))


@pytest.mark.parametrize("study", ["everything", "delayed"])
def test_the_entries_of_sym_m_are_enclosed_over_each_box(spaces, study):
    """Each entry of sym M, as _range gives it over a box (the natural enclosure cut by
    the slope form), contains the 40-digit entry at random points of the box."""
    from robustvt.analysis import enclosures as en

    problem = Problem(spaces[study], ALPHA, "sym")
    xbar = np.asarray(problem.space.xbar, dtype=float)
    rng = np.random.default_rng(np.random.SeedSequence(20, spawn_key=(4,)))
    checked = 0
    for width in (1e-4, 0.01, 0.2):
        lo, hi, faces, points = _random_boxes(problem, rng, 10, width)
        for b in range(len(lo)):
            M, status = en._sym_entries(
                lo[b], hi[b], -(problem.dim + 1), faces[b, 0], problem.coord, problem.constv,
                problem.alpha, problem.nominal_vector(), xbar, problem.geom,
            )  # fmt: skip
            if status == 0:
                continue
            S = en._sym_matrix(M, -(problem.dim + 1))
            ranges = [en._range(S[k], lo[b], hi[b]) for k in range(6)]
            try:
                exact_m = exact(problem, points[b], faces[b], matrix=True)
            except ZeroDivisionError:
                continue
            sym = (exact_m + exact_m.T) / 2
            for k, (i, j) in enumerate([(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)]):
                assert ranges[k][0] <= sym[i, j] <= ranges[k][1], (width, b, k)
            checked += 1
    assert checked >= 10


def test_the_sym_gradient_bounds_the_change_of_lambda_max(everything):
    """The sym kind's [-g, g] per coordinate bounds |d lambda_max / dz_j| (finite
    differences of the 40-digit lambda_max inside each box)."""
    problem = Problem(everything, ALPHA, "sym")
    rng = np.random.default_rng(np.random.SeedSequence(20, spawn_key=(5,)))
    lo, hi, faces, points = _random_boxes(problem, rng, 12, 0.01)
    out, grad = problem.evaluate(lo, hi, faces)
    checked = 0
    for b in np.flatnonzero(out[:, 2] == 2)[:6]:
        assert np.all(grad[b, 0] <= 0) and np.all(grad[b, 0] == -grad[b, 1])
        base = exact(problem, points[b], faces[b])
        for j in rng.choice(problem.dim, size=4, replace=False):
            step = 1e-7 * (hi[b, j] - lo[b, j])
            if step == 0:
                continue
            z = points[b].copy()
            z[j] = min(z[j] + step, hi[b, j]) if z[j] + step <= hi[b, j] else z[j] - step
            slope = abs(exact(problem, z, faces[b]) - base) / abs(z[j] - points[b][j])
            assert slope <= grad[b, 1, j] * (1 + 1e-6) + 1e-12, (b, problem.names[j])
            checked += 1
    assert checked >= 8


class _TimedToy(_Toy):
    """A toy search whose seconds grow with its boxes (a thousand boxes a second)."""

    def run(self, **kw):
        before = self.boxes
        stopped = super().run(**kw)
        self.seconds += (self.boxes - before) / 1000
        return stopped


def test_closing_the_gaps_together_shares_the_budget_among_those_still_open():
    """close_gaps: a gap closed at once (C_N = 0) takes nothing; two open ones share a
    pool too small for both by turns, within one turn (16 batches) of each other; with
    room, every gap closes."""
    from robustvt.analysis import bounds

    def toys():
        return {"c_norm": _TimedToy("c_norm", 0.0, 0.0), "ratio": _TimedToy("ratio", 1.0, 5.0),
                "sym": _TimedToy("sym", 1.0, 50.0)}  # fmt: skip

    searches = toys()
    pool = 1200  # ratio needs 912 boxes to close, sym 1296

    def room(kind):
        return pool - sum(s.boxes for s in searches.values())

    bounds.close_gaps(searches, list(searches), gap=0.01, deadline=np.inf, room=room)
    assert searches["c_norm"].boxes == 0
    ratio, sym = searches["ratio"].boxes, searches["sym"].boxes
    assert ratio + sym <= pool and abs(ratio - sym) <= 16 * 16, (ratio, sym)
    assert len(searches["ratio"].runs) > 1 and len(searches["sym"].runs) > 1  # by turns
    searches = toys()
    bounds.close_gaps(searches, list(searches), gap=0.01, deadline=np.inf,
                      room=lambda kind: np.inf)  # fmt: skip
    assert all(s.upper - s.best <= 0.01 * abs(s.best) for s in searches.values())


# --- the mirror x -> -x ------------------------------------------------------------------

# A static study with every quantity the mirror leaves alone; phi's range is not symmetric
# (phi is no part of the mirror).
MIRRORED = """
seed = 5
[uncertainty]
fx = { rel = 0.1 }
fy = { rel = 0.1 }
W = { rel = 0.1, abs = 0.5 }
dy = { abs = 2.0 }
D = { rel = 0.05 }
tilt_bias = { abs = 0.03 }
width = { rel = 0.05, abs = 0.5 }
[region]
radius = 40.0
d_x = [20.0, 60.0]
phi = [-0.2, 0.3]
"""


def _mirror_point(z, face, names):
    """The point x -> -x of z on face: face 0 <-> 1, else n[0] (n_x there) negated."""
    z = np.array(z, dtype=float)
    if face[0] < 2:
        return z, np.array([1 - face[0], face[1]])
    z[names.index("n[0]")] *= -1.0
    return z, np.array(face)


def _mirror_differences(problem, rng, count=6):
    """|value(z) - value(mirror z)| / (1 + |value(z)|) in 40 digits at random points."""
    out = []
    for _ in range(count):
        z = problem.lower + (problem.upper - problem.lower) * rng.random(problem.dim)
        face = problem.faces[rng.integers(len(problem.faces))]
        zm, fm = _mirror_point(z, face, problem.names)
        a, b = exact(problem, z, face), exact(problem, zm, fm)
        out.append(float(abs(a - b) / (1 + abs(a))))
    return out


@pytest.mark.parametrize("kind", KINDS)
def test_the_mirror_leaves_every_value_unchanged_where_it_is_used(kind):
    problem = Problem(Space(load_study(MIRRORED)), ALPHA, kind)
    assert problem.mirror
    rng = np.random.default_rng(np.random.SeedSequence(20, spawn_key=(11, KINDS.index(kind))))
    assert max(_mirror_differences(problem, rng, count=10)) < 1e-30
    # half the domain: face 1 gone, n_x >= 0 on the others
    lo, _, faces = problem.initial_boxes()
    assert 1 not in faces[:, 0] and len(faces) == 5
    j = problem.names.index("n[0]")
    assert np.all(lo[faces[:, 0] >= 2, j] == 0.0) and np.all(lo[faces[:, 0] == 0, j] == -1.0)


@pytest.mark.parametrize(
    ("extra", "kind"),
    [("dB = { abs = 0.01 }", "ratio"), ("dC = { abs = 0.3 }", "c_norm"),
     ("velocity = { abs = 1.0 }", "c_norm"),
     ("[target]\nmotion = 'circle'\nspeed = [5.0, 15.0]", "c_norm")],
)  # fmt: skip
def test_the_mirror_is_not_used_where_a_quantity_breaks_it(extra, kind):
    # each of these changes the value at the mirror point: the whole domain is searched
    text = (
        MIRRORED + extra
        if extra.startswith("[")
        else MIRRORED.replace("[region]", f"{extra}\n[region]")
    )
    problem = Problem(Space(load_study(text)), ALPHA, kind)
    assert not problem.mirror
    rng = np.random.default_rng(np.random.SeedSequence(20, spawn_key=(12,)))
    assert max(_mirror_differences(problem, rng)) > 1e-6
    assert len(problem.initial_boxes()[2]) == 6
    # and neither a moving target, a rate kind, nor a slice of the problem
    assert not Problem(everything_space(), ALPHA, "ratio").mirror
    assert not Problem(Space(load_study(MIRRORED)), ALPHA, "rate+[0]").mirror
    assert not Problem(Space(load_study(MIRRORED)), ALPHA, "ratio").restrict(rho=(0, 5)).mirror
    # nor a region that is not its own mirror image (the values are, the domain is not)
    lopsided = load_study(MIRRORED.replace("phi = [-0.2, 0.3]", "x_i = [-10.0, 20.0]"))
    assert not Problem(Space(lopsided), ALPHA, "ratio").mirror


def everything_space():
    return Space(load_study(EVERYTHING))


def test_the_mirrored_search_brackets_the_same_supremum_as_the_whole(small):
    whole = Problem(small, ALPHA, "excess")
    assert whole.mirror
    half = bound_supremum(whole, time_limit=np.inf, gap=0.02, evaluations=40_000)
    object.__setattr__(whole, "mirror", False)
    full = bound_supremum(whole, time_limit=np.inf, gap=0.02, evaluations=80_000)
    assert half.reached and full.reached
    assert half.upper >= full.lower and full.upper >= half.lower
    assert half.boxes < full.boxes  # half the domain: fewer boxes to the same gap
