"""The sampled loop's proof (docs/model.md §12) and the invariant ball's guard (issue 26)."""

import types

import mpmath
import numpy as np
import pytest

from robustvt.analysis.bounds import SLOTS
from robustvt.analysis.region import _guard_band, guard_distance, inner_radius
from robustvt.analysis.sampled import (
    QuantizationProblem,
    StepProblem,
    quantization_term,
    step_bound,
)
from robustvt.model import interaction
from robustvt.model.controller import control_entries
from robustvt.model.interaction import sigma_entry
from robustvt.model.quantization import robust_quantize
from robustvt.output.text.constants import verdict_statement
from robustvt.output.text.scope import model_words, sampled_reason, sampled_words
from robustvt.results import SampledVerdict, Scope, Verdict
from robustvt.study.schema import load_study
from robustvt.study.space import Space, child_seed

# every error that reaches Q: the model's, the tilt's, the width's, a delay box (asymmetric)
EVERYTHING = """
seed = 5
[uncertainty]
fx = { rel = 0.1 }
fy = { rel = 0.1 }
W = { rel = 0.1, abs = 0.5 }
dy = { abs = 2.0 }
D = { rel = 0.05 }
tilt_bias = { abs = 0.03 }
width = { rel = 0.05, abs = 0.5 }
dB = { rel = 0.05, abs = 0.01 }
delay = { abs = [[-1.5, 2.0], [-1.0, 1.0], [-3.0, 2.5]] }
[region]
radius = 40.0
d_x = [20.0, 60.0]
"""

ALPHA = np.array([0.3, 0.5, 0.2])


@pytest.fixture(scope="module")
def problem():
    return QuantizationProblem(Space(load_study(EVERYTHING)), ALPHA)


class _MP:
    sin = staticmethod(mpmath.sin)
    cos = staticmethod(mpmath.cos)


_entries_mp = types.FunctionType(
    interaction.interaction_entries.__code__,
    {**interaction.interaction_entries.__globals__, "np": _MP},
)


def _point_40(problem, z, face):
    """The coordinates of the point z on face in 40 digits: (values by name, Xbar, Xe, X,
    the true fx, fy, W, dy, D)."""
    mpmath.mp.dps = 40
    f = mpmath.mpf
    value = {name: f(float(c)) for name, c in zip(SLOTS, problem.constv, strict=True)}
    value |= {name: f(float(x)) for name, x in zip(problem.names, z, strict=True)}
    nom = problem.space.nominal

    def physical(name):
        return f(getattr(nom, name)) * (1 + value[f"{name}.rel"]) + value[f"{name}.abs"]

    d = [value["n[0]"], value["n[1]"]]
    d.insert(face[0] // 2, f(1) if face[0] % 2 == 0 else f(-1))
    xbar = [f(x) for x in problem.space.xbar]
    Xe = [value["rho"] * d[k] for k in range(3)]
    X = [xbar[k] - Xe[k] for k in range(3)]
    return value, xbar, Xe, X, tuple(physical(k) for k in ("fx", "fy", "W", "dy", "D"))


def exact_q(problem, z, face) -> mpmath.mpf:
    """Q at the point z on face, from the model's formulas in 40 digits (independent of
    the enclosure: matrices, B' Xe, the wheel map written out)."""
    f = mpmath.mpf
    value, xbar, Xe, X, (fx, fy, W, dy, D) = _point_40(problem, z, face)
    nom = problem.space.nominal
    zero = f(0)
    e = _entries_mp(X[0], X[1], X[2], value["phi"], zero, zero, zero, zero, fx, fy, W, dy)
    measured = [
        X[0] + value["delay[0]"],
        X[1] + value["delay[1]"],
        (X[2] + value["delay[2]"]) * (1 + value["width.rel"]) + value["width.abs"],
    ]
    hat = [f(getattr(nom, k)) for k in ("fx", "fy", "W", "dy")]
    h = _entries_mp(*measured, value["phi"] + value["tilt_bias"], zero, zero, zero, zero, *hat)
    Xe_h = [xbar[k] - measured[k] for k in range(3)]
    gamma, gamma_h = [], []
    for j in range(3):
        col = [e[2 + 3 * i + j] * (1 + value[f"dB.rel[{3 * i + j}]"]) for i in range(3)]
        col = [col[i] + value[f"dB.abs[{3 * i + j}]"] for i in range(3)]
        gamma.append(sum(col[i] * Xe[i] for i in range(3)) * (f(nom.D) / D if j == 1 else 1))
        gamma_h.append(sum(h[2 + 3 * i + j] * Xe_h[i] for i in range(3)))
    Dn = f(nom.D)
    G = [gamma[0] / 2 + gamma[1] / Dn, gamma[0] / 2 - gamma[1] / Dn, gamma[2]]
    g = [gamma_h[0] / 2 + gamma_h[1] / Dn, gamma_h[0] / 2 - gamma_h[1] / Dn, gamma_h[2]]
    q = problem.space.study.quantizer
    steps = [f(q.wheel_step), f(q.wheel_step), f(q.tilt_step)]
    return sum(steps[j] * max(f(0), abs(G[j] - g[j]) - abs(g[j])) for j in range(3))


def _points(problem, rng, count):
    z = problem.lower + (problem.upper - problem.lower) * rng.random((count, problem.dim))
    faces = problem.faces[rng.integers(len(problem.faces), size=count)]
    return z, faces


def test_q_enclosure_contains_the_40_digit_value(problem):
    rng = np.random.default_rng(child_seed(26, 1))
    z, faces = _points(problem, rng, 300)
    # a point as a box: its enclosure must contain the exact value
    out, _ = problem.evaluate(z, z, faces)
    # and boxes about the points: their upper bound at least the value at the point
    half = 0.02 * (problem.upper - problem.lower)
    lo = np.maximum(z - half, problem.lower)
    hi = np.minimum(z + half, problem.upper)
    box, _ = problem.evaluate(lo, hi, faces)
    checked = 0
    for b in range(len(z)):
        if out[b, 2] == 0:
            continue  # outside the region: no claim
        exact = exact_q(problem, z[b], faces[b])
        assert out[b, 1] <= exact <= out[b, 0], (b, out[b], exact)
        assert exact <= box[b, 0], (b, box[b], exact)
        checked += 1
    assert checked > 100
    assert max(out[:, 0]) > 0  # Q is not the trivial 0 on this box


def test_q_float_reference_agrees_with_40_digits(problem):
    rng = np.random.default_rng(child_seed(26, 2))
    z, faces = _points(problem, rng, 60)
    samples = problem.samples(z, faces)
    q = quantization_term(problem.space.study, samples, samples.values["delay"])
    for b in range(len(z)):
        exact = float(exact_q(problem, z[b], faces[b]))
        assert q[b] == pytest.approx(exact, rel=1e-9, abs=1e-9)


def test_quantization_error_against_law17_is_at_most_q():
    """-Xe' B delta <= Q with the simulator's own quantizer and law (17), every mode."""
    study = load_study(EVERYTHING)
    space = Space(study)
    drawn = space.draw(4000, child_seed(26, 3))
    nom = space.nominal
    val = drawn.values
    Xm = drawn.measured
    worst = -np.inf
    for mode in ("truncate", "round", "floor"):
        v, w, wt, _, g1, g2, g3 = control_entries(
            Xm[:, 0], Xm[:, 1], Xm[:, 2], drawn.phi + val["tilt_bias"], drawn.theta,
            0.0, 0.0, 0.0, *ALPHA, *space.xbar, nom.fx, nom.fy, nom.W, nom.dy,
        )  # fmt: skip
        u = np.column_stack([v, w, wt])
        gamma = np.column_stack([g1, g2, g3])
        q = robust_quantize(u, gamma, D=nom.D, mode=mode)
        wheels = np.column_stack([v - 0.5 * nom.D * w, v + 0.5 * nom.D * w, wt])
        delta = q - wheels  # (left, right, tilt)
        applied = np.column_stack(
            [0.5 * (delta[:, 0] + delta[:, 1]), (delta[:, 1] - delta[:, 0]) / val["D"], delta[:, 2]]
        )
        true = {k: val[k] for k in ("fx", "fy", "W", "dy")}
        _, B, _ = interaction.interaction(drawn.X, drawn.phi, drawn.theta, 0 * drawn.X, **true)
        B = B * (1 + val["dB_rel"]) + val["dB_abs"]
        Xe = space.xbar - drawn.X
        push = -np.einsum("ni,nij,nj->n", Xe, B, applied)  # what delta adds to V'
        bound = quantization_term(study, drawn, val["delay"])
        assert np.all(push <= bound + 1e-9 * (1 + np.abs(bound))), mode
        worst = max(worst, float(np.max(push)))
    # law (17)'s sign is the controller's: with model errors the true push can be positive,
    # which is why Q is there at all
    assert worst > 0


def test_band_is_the_root_of_the_decrease():
    scope = Scope("sampled", 0.05, "truncate", True, 0, True, "proved", (-0.3, 0.3), 0.05, 20.0)
    s = SampledVerdict(scope, "proved", None, 0.3, C_M_upper=0.1, C_N_upper=0.5, Q_upper=2.0)
    b = s.band
    assert 0.2 * b * b == pytest.approx(0.5 * b + 2.0)
    assert s.inside
    assert (
        SampledVerdict(scope, "undecided", None, 0.1, C_M_upper=0.1, C_N_upper=0, Q_upper=1).band
        is None
    )


def test_a_sampled_verdict_says_why_in_the_text_layer():
    """The stage hands a reason's key (and what the study lacks); the words are the text
    layer's, with the numbers they quote."""
    scope = Scope("sampled", 0.05, "truncate", True, 0, True, "proved", (-0.3, 0.3), 0.05, 20.0)
    lacking = SampledVerdict(scope, "not covered", "not covered", 0.3,
                             not_covering=("deadband", "no law"))  # fmt: skip
    assert sampled_words(lacking) == (
        "sampled loop: not covered: a deadband (it breaks law (17)'s sign), no law (17)"
    )
    far = SampledVerdict(scope, "undecided", "band beyond reach", 0.3, C_M_found=0.29,
                         C_N_found=0.5, Q_found=2.0)  # fmt: skip
    assert far.band_reach > 20.0
    assert f"a band of {far.band_reach:.4g} px" in sampled_reason(far)
    assert "invariant ball (20 px)" in sampled_reason(far)
    assert sampled_reason(SampledVerdict(scope, "proved", None, 0.3)) is None
    # the per-step method has no band from the values found: its own words, no number lost
    step = SampledVerdict(scope, "undecided", "band beyond reach", 0.3, method="per-step")
    assert sampled_reason(step) == (
        "even the values found hold the per-step bound at or above 0 out to the invariant "
        "ball (20 px): no budget proves a band inside it by this method"
    )
    assert "band beyond reach" not in sampled_words(step)


# --- the invariant ball and the guard ---------------------------------------------------

NEAR_GUARD = """
seed = 7
[region]
radius = 40.0
d_x = [20.0, 60.0]
phi = [1.40, 1.45]
"""


def test_the_issue_counterexample_lies_outside_the_ball():
    space = Space(load_study(NEAR_GUARD))
    nom = space.nominal
    # the issue's state: X = (0, 10, 35) at phi = 1.45 is stopped by the guard
    assert abs(sigma_entry(10.0, 35.0, 1.45, nom.fx, nom.fy, nom.W, nom.dy)) < 0.05
    before, after = inner_radius(space, guard=False), inner_radius(space)
    assert before == 15.0
    assert after < 10.0  # |Xe| = 10 there: it must lie outside the invariant ball
    assert after == pytest.approx(6.1, abs=0.1)


def test_no_state_of_the_ball_is_stopped_and_just_outside_one_is():
    study = load_study(
        NEAR_GUARD.replace(
            "seed = 7",
            "seed = 7\n[uncertainty]\ntilt_bias = { abs = 0.01 }\nwidth = { rel = 0.02 }",
        )
    )
    space = Space(study)
    nom = space.nominal
    r = inner_radius(space)
    rng = np.random.default_rng(child_seed(26, 4))
    n = 200_000
    direction = rng.normal(size=(n, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    phi = rng.uniform(1.40, 1.45, n) + rng.uniform(-0.01, 0.01, n)
    rel = rng.uniform(-0.02, 0.02, n)

    def stopped(radius):
        X = np.asarray(space.xbar) - radius * direction
        d = X[:, 2] * (1 + rel)
        return np.abs(sigma_entry(X[:, 1], d, phi, nom.fx, nom.fy, nom.W, nom.dy)) < 0.05

    assert not stopped(r).any()
    # the bound is tight: toward the guard, at the top tilt and width error, 1% further
    # out the guard stops the robot
    kappa = nom.fy * nom.dy / (nom.fx * nom.W) * 1.02
    toward = np.array([0.0, -1.0, -kappa]) / np.hypot(1.0, kappa)

    def sigma_at(radius):
        X = np.asarray(space.xbar) - radius * toward
        return abs(sigma_entry(X[1], X[2] * 1.02, 1.46, nom.fx, nom.fy, nom.W, nom.dy))

    assert sigma_at(0.9999 * r) >= 0.05 > sigma_at(1.01 * r)


def test_guard_band_is_the_union_of_the_slabs():
    phis = np.linspace(1.40, 1.45, 2001)
    lo = 312 * (np.cos(phis) - 0.05) / np.sin(phis)
    hi = 312 * (np.cos(phis) + 0.05) / np.sin(phis)
    ((p, q),) = _guard_band(1.40, 1.45, 312.0, 0.05)
    assert p == pytest.approx(lo.min()) and q == pytest.approx(hi.max())
    # a range across 0 reaches to infinity on both sides
    assert [b for b in _guard_band(-0.3, 0.3, 312.0, 0.05) if np.isinf(b).any()]


def test_paper_static_ball_is_unchanged():
    space = Space(load_study("paper_static"))
    assert inner_radius(space) == inner_radius(space, guard=False) == 15.0
    assert guard_distance(space) > 100


def test_a_region_without_a_ball_claims_no_invariance():
    v = Verdict(0.2, 0.1, 0.0, C_M_upper=0.15, C_N_upper=0.0, invariant_radius=0.0)
    assert v.status == "proved"
    assert "is invariant" not in verdict_statement(v)
    assert "no invariance claim" in verdict_statement(v)


# --- the per-step bound H (docs/model.md §12): the sample's own image, the chatter absorbed ---

STATIC = load_study("paper_static")
GAINS = np.array([0.1437, 0.1437, 0.1437])
# paper_static with a width error too (the measured image differs from the true one)
WIDTH = """
seed = 11
[uncertainty]
fx = { rel = 0.1 }
fy = { rel = 0.1 }
W = { rel = 0.1 }
dy = { abs = 2.0 }
D = { rel = 0.05 }
tilt_bias = { abs = 0.03 }
width = { rel = 0.03, abs = 0.5 }
[region]
radius = 40.0
d_x = [20.0, 60.0]
"""


def exact_h(problem, z, face, alpha) -> mpmath.mpf:
    """H at the point z on face in 40 digits, written out from docs/model.md §12."""
    f = mpmath.mpf
    value, xbar, Xe, X, (fx, fy, W, dy, D) = _point_40(problem, z, face)
    Xe = mpmath.matrix(Xe)
    study = problem.space.study
    nom = problem.space.nominal
    zero = f(0)
    e = _entries_mp(X[0], X[1], X[2], value["phi"], zero, zero, zero, zero, fx, fy, W, dy)
    B = mpmath.matrix(3, 3)
    for i in range(3):
        for j in range(3):
            B[i, j] = e[2 + 3 * i + j] * (f(nom.D) / D if j == 1 else 1)
    Xm = [X[0], X[1], X[2] * (1 + value["width.rel"]) + value["width.abs"]]
    hat = [f(getattr(nom, k)) for k in ("fx", "fy", "W", "dy")]
    h = _entries_mp(*Xm, value["phi"] + value["tilt_bias"], zero, zero, zero, zero, *hat)
    Bh = mpmath.matrix(3, 3)
    for i in range(3):
        for j in range(3):
            Bh[i, j] = h[2 + 3 * i + j]
    Xeh = mpmath.matrix([xbar[k] - Xm[k] for k in range(3)])
    u = mpmath.lu_solve(Bh, mpmath.matrix([f(float(alpha[k])) * Xeh[k] for k in range(3)]))
    Bu = B * u
    ideal = -sum(Xe[i] * Bu[i] for i in range(3))
    Dn = f(nom.D)
    wheel = [(f(1) / 2, 1 / Dn, 0), (f(1) / 2, -1 / Dn, 0), (0, 0, f(1))]
    cols = [[sum(B[i, c] * wheel[j][c] for c in range(3)) for i in range(3)] for j in range(3)]
    G = [sum(cols[j][i] * Xe[i] for i in range(3)) for j in range(3)]
    g = [sum(sum(Bh[i, c] * wheel[j][c] for c in range(3)) * Xeh[i] for i in range(3))
         for j in range(3)]  # fmt: skip
    q = study.quantizer
    steps = [f(q.wheel_step), f(q.wheel_step), f(q.tilt_step)]
    best = None
    for k in np.ndindex(3, 3, 3):
        delta = [steps[j] * (k[j] - 1) for j in range(3)]
        if any(delta[j] * g[j] < 0 for j in range(3)):
            continue  # law (17) leaves g_j delta_j >= 0
        moved = [Bu[i] + sum(cols[j][i] * delta[j] for j in range(3)) for i in range(3)]
        v = -sum(G[j] * delta[j] for j in range(3)) + f(study.nominal.T) / 2 * sum(
            x * x for x in moved
        )
        best = v if best is None else max(best, v)
    return ideal + best


@pytest.fixture(scope="module")
def step_problems():
    return {
        "static": StepProblem(Space(STATIC), GAINS, 0.0, 15.0, remainder=False),
        "width": StepProblem(Space(load_study(WIDTH)), ALPHA, 0.0, 15.0, remainder=False),
    }


@pytest.mark.parametrize("which", ["static", "width"])
def test_h_enclosure_and_float_reference_against_40_digits(step_problems, which):
    problem = step_problems[which]
    alpha = GAINS if which == "static" else ALPHA
    rng = np.random.default_rng(child_seed(26, 10 + len(which)))
    z, faces = _points(problem, rng, 120)
    out, _ = problem.evaluate(z, z, faces)
    half = 0.02 * (problem.upper - problem.lower)
    box, _ = problem.evaluate(
        np.maximum(z - half, problem.lower), np.minimum(z + half, problem.upper), faces
    )
    ref = step_bound(problem.space.study, problem.samples(z, faces), alpha).total
    checked = 0
    for b in range(len(z)):
        if out[b, 2] == 0:
            continue
        exact = exact_h(problem, z[b], faces[b], alpha)
        assert out[b, 1] <= exact <= out[b, 0], (b, out[b], exact)
        assert exact <= box[b, 0]
        assert ref[b] == pytest.approx(float(exact), rel=1e-9, abs=1e-9)
        checked += 1
    assert checked > 60


def _coordinates(problem, X, phi, truth):
    """A simulated state (true image X, tilt phi) and world (the truth's columns) as the
    problem's coordinates z and face."""
    nom = problem.space.nominal
    Xe = np.asarray(problem.space.xbar) - X
    k = int(np.argmax(np.abs(Xe)))
    rho = abs(Xe[k])
    face = (2 * k + (0 if Xe[k] > 0 else 1), 0)
    rest = [Xe[j] / rho for j in range(3) if j != k]
    value = {
        "fx.rel": truth["fx"] / nom.fx - 1, "fy.rel": truth["fy"] / nom.fy - 1,
        "W.rel": truth["W"] / nom.W - 1, "dy.abs": truth["dy"] - nom.dy,
        "D.rel": truth["D"] / nom.D - 1, "tilt_bias": truth["tilt_bias"], "phi": phi,
        "rho": rho, "n[0]": rest[0], "n[1]": rest[1],
    }  # fmt: skip
    z = np.array([value[name] for name in problem.names])
    return np.clip(z, problem.lower, problem.upper), face


def _simulated_steps(n_trials=12, n_steps=900):
    """paper_static's loop with its quantizer and law (17), truths drawn from its box and
    tilts from its range: per step the true image, tilt, |Xe| and V(k + 1) - V(k)."""
    from robustvt.model.simulation import TrueParameters, simulate

    space = Space(STATIC)
    drawn = space.draw(n_trials, child_seed(26, 20))
    val = drawn.values
    truth = {k: np.asarray(val[k], dtype=float) for k in ("fx", "fy", "W", "dy", "D")}
    truth["tilt_bias"] = np.asarray(val["tilt_bias"], dtype=float)
    rng = np.random.default_rng(child_seed(26, 21))
    pose0 = np.zeros((n_trials, 4))
    pose0[:, 3] = rng.uniform(-0.05, 0.05, n_trials)
    result = simulate(
        TrueParameters(**truth), alpha=list(GAINS), n_steps=n_steps, pose0=pose0,
        nominal=STATIC.nominal.to_nominal(), quantizer=STATIC.quantizer.to_quantizer(),
        Xbar=STATIC.xbar,
    )  # fmt: skip
    return result, truth


@pytest.mark.slow
def test_the_per_step_bound_holds_on_simulated_steps():
    """V(k + 1) - V(k) <= T (H + remainder) on the simulator's own steps inside the ball."""
    problem = StepProblem(Space(STATIC), GAINS, 0.0, 15.0)
    result, truth = _simulated_steps()
    T = STATIC.nominal.T
    V = 0.5 * np.sum(result.error**2, axis=2)
    zs, faces, dV = [], [], []
    for i in range(result.error.shape[0]):
        world = {k: float(v[i]) for k, v in truth.items()}
        for k in range(result.error.shape[1] - 1):
            e = result.error[i, k]
            phi = result.pose[i, k, 3]
            if not (np.linalg.norm(e) <= 15.0 and abs(phi) <= 0.3):
                continue
            X = np.asarray(STATIC.xbar) - e
            z, face = _coordinates(problem, X, phi, world)
            zs.append(z)
            faces.append(face)
            dV.append(V[i, k + 1] - V[i, k])
    z, faces, dV = np.array(zs), np.array(faces), np.array(dV)
    out, _ = problem.evaluate(z, z, faces)
    inside = out[:, 2] > 0
    assert inside.sum() > 1000
    assert np.all(dV[inside] / T <= out[inside, 0] + 1e-9)
    # the bound is not idle: somewhere within a few px^2/s of the step's own change
    assert np.min(out[inside, 0] - dV[inside] / T) < 2.0
    # the decrease claimed outside the band proved on paper_static (14 px) is seen
    norm = problem.space.xbar - np.array([problem.samples(z[j : j + 1], faces[j : j + 1]).X[0]
                                          for j in range(len(z))])  # fmt: skip
    outside = inside & (np.linalg.norm(norm, axis=1) >= 14.0)
    assert outside.sum() > 10
    assert np.all(dV[outside] < 0)


def test_a_per_step_verdict_names_its_band_and_what_it_rests_on():
    scope = Scope("sampled", 0.051, "truncate", True, 0, True, "per step", (-0.3, 0.3), 0.05, 15.0)
    proved = SampledVerdict(scope, "proved", None, 0.1437, method="per-step", step_band=14.0,
                            step_upper=-1e-5, step_found=-5.0)  # fmt: skip
    assert proved.band == 14.0 and proved.inside and proved.band_reach is None
    words = sampled_words(proved)
    assert "14 <= |Xe| <= 15 px" in words and "proved" in words
    assert "the command from the step's own frame" in model_words(scope)
    # an upper bound not below 0 proves nothing
    open_ = SampledVerdict(scope, "undecided", "not below", 0.1437, method="per-step",
                           step_band=14.0, step_upper=0.3, step_found=-5.0)  # fmt: skip
    assert open_.band is None and not open_.inside
    assert "not proved below 0" in sampled_words(open_)
    assert open_.to_dict()["method"] == "per-step"


def test_the_per_step_method_covers_a_static_target_without_latency():
    from robustvt.analysis.sampled import per_step_covers

    assert per_step_covers(STATIC)
    assert not per_step_covers(load_study("latency"))
    assert not per_step_covers(load_study("paper_circle"))


def _period(study, X0, phi0, u, truth, steps=16):
    """One period of X' = B(X, phi) u, phi' = u_t from (X0, phi0), by RK4: the states and
    rates at the substeps (the true B, its turn column by D^ / D)."""
    nom = study.nominal.to_nominal()

    def rate(X, phi):
        _, B, _ = interaction.interaction(X[None], np.array([phi]), np.zeros(1), np.zeros((1, 3)),
                                          fx=truth["fx"], fy=truth["fy"], W=truth["W"],
                                          dy=truth["dy"])  # fmt: skip
        B = B[0].copy()
        B[:, 1] *= nom.D / truth["D"]
        return B @ u

    h = study.nominal.T / steps
    X, phi, states, rates = np.array(X0, float), float(phi0), [], []
    for _ in range(steps + 1):
        states.append(X.copy())
        rates.append(rate(X, phi))
        k1 = rate(X, phi)
        k2 = rate(X + 0.5 * h * k1, phi + 0.5 * h * u[2])
        k3 = rate(X + 0.5 * h * k2, phi + 0.5 * h * u[2])
        k4 = rate(X + h * k3, phi + h * u[2])
        X, phi = X + h * (k1 + 2 * k2 + 2 * k3 + k4) / 6, phi + h * u[2]
    return np.array(states), np.array(rates), h


def test_the_remainder_bounds_the_motion_within_a_period():
    """r_T >= (T / 2) max over the period of |X'|^2 - |X'(t_k)|^2 + |Xe| |X''| (each term as
    large as it can be: |Xe| |X''|, not -Xe' X''), at every command error of the law's box,
    on paper_static's annulus 10 <= |Xe| <= 15 (RK4 over the period, X'' by differences)."""
    full = StepProblem(Space(STATIC), GAINS, 10.0, 15.0)
    bare = StepProblem(Space(STATIC), GAINS, 10.0, 15.0, remainder=False)
    rng = np.random.default_rng(child_seed(26, 30))
    z, faces = _points(full, rng, 40)
    with_r, _ = full.evaluate(z, z, faces)
    without, _ = bare.evaluate(z, z, faces)
    samples = full.samples(z, faces)
    nom = samples.values
    T = STATIC.nominal.T
    q = STATIC.quantizer
    xbar = np.asarray(STATIC.xbar)
    checked, closest = 0, np.inf
    for b in np.flatnonzero(with_r[:, 2] > 0):
        one = samples.take([b])
        truth = {k: float(np.asarray(nom[k])[b]) for k in ("fx", "fy", "W", "dy", "D")}
        Xm = one.measured[0]
        v, w, wt, _, g1, g2, g3 = control_entries(
            *Xm, float(one.phi[0] + one.values["tilt_bias"][0]), 0.0, 0.0, 0.0, 0.0, *GAINS,
            *xbar, 294.0, 312.0, 12.0, 5.0,
        )  # fmt: skip
        Dn = STATIC.nominal.D
        g = np.array([0.5 * g1 + g2 / Dn, 0.5 * g1 - g2 / Dn, g3])
        worst = -np.inf
        for k in np.ndindex(3, 3, 3):
            d = (np.array(k) - 1) * np.array([q.wheel_step, q.wheel_step, q.tilt_step])
            if np.any(d * g < 0):
                continue
            u = np.array([v + 0.5 * (d[0] + d[1]), w + (d[0] - d[1]) / Dn, wt + d[2]])
            states, rates, h = _period(STATIC, one.X[0], one.phi[0], u, truth)
            accel = np.gradient(rates, h, axis=0)
            moved = np.linalg.norm(xbar - states, axis=1) * np.linalg.norm(accel, axis=1)
            term = np.sum(rates**2, axis=1) - np.sum(rates[0] ** 2) + moved
            worst = max(worst, 0.5 * T * term.max())
        remainder = with_r[b, 0] - without[b, 0]
        assert worst <= remainder, (b, worst, remainder)
        closest = min(closest, remainder / worst)
        checked += 1
    assert checked > 15
    assert closest < 6.0  # and not idle: within a small factor of what it bounds somewhere


def test_the_gaps_asked_for_take_the_limit_before_the_sampled_proof(monkeypatch):
    """With --gap, the constants' gaps are what was asked: their proof may take all of the
    limit (it stops once they are closed), the sampled proof what is left."""
    import robustvt.analysis.sampled as sampled
    from robustvt.analysis.constants import analyse

    real, seen = sampled.prove_sampled, {}

    def prove_sampled(study, alpha, settings, **kw):
        seen["limit"] = settings.time_limit
        return real(study, alpha, sampled.SampledSettings(200, step_evaluations=2000), **kw)

    monkeypatch.setattr(sampled, "prove_sampled", prove_sampled)
    limit = 8.0
    found, _ = analyse(STATIC, samples=500, prove=True, sampled=True, time_limit=limit, gap=1e-9)
    assert found.proof["time_limit_constants"] > 0.5 * limit  # all that the sampling left
    # what is left (a proof may overrun its limit by its last batch: then the floor, 1 ms)
    assert 0 < seen["limit"] <= max(limit - found.proof["seconds"], 1e-3) + 1e-6


def test_the_sampled_proof_takes_what_the_constants_proof_leaves_of_the_limit(monkeypatch):
    """With a time limit, the constants' proof gets half of it and the sampled proof what
    is left after (not the whole limit again): the two within the limit together."""
    import robustvt.analysis.sampled as sampled
    from robustvt.analysis.constants import analyse

    real, seen = sampled.prove_sampled, {}

    def prove_sampled(study, alpha, settings, **kw):
        seen["limit"] = settings.time_limit
        return real(study, alpha, sampled.SampledSettings(200, step_evaluations=2000), **kw)

    monkeypatch.setattr(sampled, "prove_sampled", prove_sampled)
    limit = 8.0  # the sampling and search before the proof well inside it, under load too
    found, _ = analyse(STATIC, samples=500, prove=True, sampled=True, time_limit=limit)
    constants = found.proof["time_limit_constants"]
    assert constants <= 0.5 * limit
    assert 0 < seen["limit"] <= limit - found.proof["seconds"]
    assert seen["limit"] >= 0.25 * limit  # half, less the sampling and search before it
