"""A proof for the loop as the simulator runs it: sampled, quantized, delayed (docs/model.md §12).

The simulator measures at t_k = k T, computes the law's command from the
frame of step k - d (the delay line), quantizes it (with law (17)) and holds
it over [t_k, t_k + T]. At an instant s of that period the command therefore
rests on the image X(t_{k-d}) = X(s) + dX with

    |dX_i| <= (d + 1) T R_i        (R a proved bound of |X_i'| along the loop),

the latency's delay box with the hold's period in it, and the applied command
is the law's plus the quantization error delta, |delta_j| <= q_j per wheel
and the tilt. With gamma = B^' Xe^ the controller's (at its own image and
model), law (17) leaves g_j delta_j >= 0 on each channel j (g_r = gamma_1 / 2
+ gamma_2 / D^, g_l = gamma_1 / 2 - gamma_2 / D^, g_t = gamma_3). The true
channels G (the same map of B' Xe, the true B at the true image, made with
the nominal wheel base as the robot's wheel speeds are) differ from g, and

    -Xe' B delta = -sum_j G_j delta_j <= sum_j q_j max(0, |G_j - g_j| - |g_j|)  =: Q

(-G_j delta_j = -|g_j| |delta_j| - (G_j - g_j) delta_j). So at every instant

    V' <= -(alpha_min - C_M) |Xe|^2 + C_N |Xe| + Q_max

with C_M and C_N the sound bounds over the delay box (latency + 1 periods)
and Q_max a sound bound of Q over the same box (this module's enclosure,
:class:`QuantizationProblem`, through :func:`robustvt.analysis.bounds.bound_supremum`).
V decreases wherever |Xe| exceeds the positive root b of the right-hand side,
and the image moves continuously, so the ball |Xe| <= b is invariant and every
trajectory that stays in the region enters any larger ball: V(k + 1) < V(k)
along every step that stays outside it. It holds only where the study has
no deadband, no lost frames and no saturation, like every proof here along
trajectories that keep the tilt in its range and the image in the region.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numba
import numpy as np

from robustvt.analysis import bounds as bb
from robustvt.analysis import enclosures as en
from robustvt.analysis import intervals as iv
from robustvt.analysis.latency import with_latency
from robustvt.analysis.region import inner_radius, sampled_scope
from robustvt.errors import InputError
from robustvt.results import SampledReason, SampledVerdict

__all__ = [
    "QuantizationProblem",
    "SampledSettings",
    "StepBound",
    "prove_sampled",
    "quantization_term",
    "step_bound",
]


@iv.jit
def _positive(a):
    """max(0, a), with the gradient a' where a > 0, 0 where a < 0, their hull between."""
    m = a.shape[1]
    r = a.copy()
    if a[1, 0] <= 0.0:
        r[:, :] = 0.0
        return r
    if a[0, 0] >= 0.0:
        return r
    r[0, 0] = 0.0
    for k in range(1, m):
        r[0, k] = min(a[0, k], 0.0)
        r[1, k] = max(a[1, k], 0.0)
    return r


@iv.jit
def _enclose_q(zlo, zhi, m, face_n, coord, constv, nom, xbar, geom):
    """Q = sum_j q_j max(0, |G_j - g_j| - |g_j|) on the box [zlo, zhi], and the box's status.

    ``geom`` = (radius^2 or -1, box lower corner (3), upper corner (3), sigma_min,
    q_wheel, q_tilt). The region's test is :func:`robustvt.analysis.bounds`' own: the
    ball, the clipping box and the image, a positive measured width, the guard at the
    controller's measurement.
    """
    S = en
    fx = S._param(S.FX, nom[0], zlo, zhi, coord, constv, m)
    fy = S._param(S.FY, nom[1], zlo, zhi, coord, constv, m)
    W = S._param(S.WW, nom[2], zlo, zhi, coord, constv, m)
    dy = S._param(S.DY, nom[3], zlo, zhi, coord, constv, m)
    phi = S._slot(S.PHI, zlo, zhi, coord, constv, m)
    rho = S._slot(S.RHO, zlo, zhi, coord, constv, m)
    n0, n1, n2 = S._face(
        face_n,
        S._slot(S.N0, zlo, zhi, coord, constv, m),
        S._slot(S.N0 + 1, zlo, zhi, coord, constv, m),
        m,
    )
    Xe = (iv.mul(rho, n0), iv.mul(rho, n1), iv.mul(rho, n2))
    X = (
        iv.sub(iv.const(xbar[0], m), Xe[0]),
        iv.sub(iv.const(xbar[1], m), Xe[1]),
        iv.sub(iv.const(xbar[2], m), Xe[2]),
    )
    # the controller's image: the delay (the latency and the hold), then the width error
    w_rel = S._slot(S.WIDTH, zlo, zhi, coord, constv, m)
    dX0 = S._slot(S.DELAY0, zlo, zhi, coord, constv, m)
    dX1 = S._slot(S.DELAY0 + 1, zlo, zhi, coord, constv, m)
    dd = S._slot(S.DELAY0 + 2, zlo, zhi, coord, constv, m)
    dm = iv.mul(iv.add(X[2], dd), iv.add(iv.const(1.0, m), w_rel))
    dm = S._plus(dm, S.WIDTH + 1, zlo, zhi, coord, constv, m)
    xm, ym = iv.add(X[0], dX0), iv.add(X[1], dX1)
    phi_h = iv.add(phi, S._slot(S.TILT, zlo, zhi, coord, constv, m))
    fxn, fyn = iv.const(nom[0], m), iv.const(nom[1], m)
    Wn, dyn = iv.const(nom[2], m), iv.const(nom[3], m)

    # as bounds._enclose: the ball, the box, d^ > 0, the guard at X^
    status = S._region(rho, (n0, n1, n2), X, geom)
    status = min(status, S._status(dm[0, 0], dm[1, 0], 0.0, 5e-324))
    Yh = iv.add(ym, iv.div(iv.mul(iv.mul(dm, fyn), dyn), iv.mul(fxn, Wn)))
    sig = iv.sub(iv.cos(phi_h), iv.div(iv.mul(Yh, iv.sin(phi_h)), fyn))
    status = min(status, S._sigma_status(sig, geom[7]))
    Bt = _true_input(X, phi, (fx, fy, W, dy), nom, zlo, zhi, coord, constv, m)
    zero = iv.const(0.0, m)
    _, _, h, _, _ = S._entries(xm, ym, dm, phi_h, zero, zero, zero, zero, fxn, fyn, Wn, dyn)
    Xh = (iv.sub(Xe[0], dX0), iv.sub(Xe[1], dX1), iv.sub(iv.const(xbar[2], m), dm))
    return _q_sum(Bt, h, Xe, Xh, nom, geom, m), status


@iv.jit
def _true_input(X, phi, params, nom, zlo, zhi, coord, constv, m):
    """The true B (with its direct perturbations) at the true image, row-major."""
    S = en
    fx, fy, W, dy = params
    zero = iv.const(0.0, m)
    # true B (with its direct perturbations) at the true image; its turn column made with
    # D^ / D, so that B' Xe in the nominal wheel map is the true channels' G
    _, _, b, _, _ = S._entries(X[0], X[1], X[2], phi, zero, zero, zero, zero, fx, fy, W, dy)
    D = S._param(S.DD, nom[4], zlo, zhi, coord, constv, m)
    turn = iv.div(iv.const(nom[4], m), D)
    Bt = []
    for k in range(9):
        e = S._scaled(b[k], S.DBR + k, S.DBA + k, zlo, zhi, coord, constv, m)
        Bt.append(iv.mul(e, turn) if k % 3 == 1 else e)
    return Bt


@iv.jit
def _q_sum(Bt, h, Xe, Xh, nom, geom, m):
    """Q from the true B and Xe, and the controller's B^ = h and its Xe^ = Xh."""
    G = []
    g = []
    for j in range(3):  # gamma_j = sum_i B_ij Xe_i, true and the controller's
        G.append(
            iv.add(iv.add(iv.mul(Bt[j], Xe[0]), iv.mul(Bt[3 + j], Xe[1])), iv.mul(Bt[6 + j], Xe[2]))
        )
        g.append(
            iv.add(iv.add(iv.mul(h[j], Xh[0]), iv.mul(h[3 + j], Xh[1])), iv.mul(h[6 + j], Xh[2]))
        )
    half, per_d = iv.const(0.5, m), iv.recip(iv.const(nom[4], m))
    q = iv.const(0.0, m)
    for j in range(3):  # the channels r, l, t: (1/2, 1/D^, 0), (1/2, -1/D^, 0), (0, 0, 1)
        if j == 2:
            Gj, gj, step = G[2], g[2], geom[9]
        else:
            turn_j = iv.mul(per_d, iv.const(1.0 if j == 0 else -1.0, m))
            Gj = iv.add(iv.mul(half, G[0]), iv.mul(turn_j, G[1]))
            gj = iv.add(iv.mul(half, g[0]), iv.mul(turn_j, g[1]))
            step = geom[8]
        term = _positive(iv.sub(iv.absolute(iv.sub(Gj, gj)), iv.absolute(gj)))
        q = iv.add(q, iv.mul(iv.const(step, m), term))
    return q


def _evaluate_loop(lo, hi, face, coord, constv, nom, xbar, geom, out, grad, where):
    """As :func:`robustvt.analysis.bounds._evaluate_loop`, for Q."""
    d = lo.shape[1]
    for b in numba.prange(lo.shape[0]):
        q, status = _enclose_q(lo[b], hi[b], d + 1, face[b, 0], coord, constv, nom, xbar, geom)
        out[b, 2] = status
        for j in range(d):
            grad[b, 0, j] = q[0, 1 + j]
            grad[b, 1, j] = q[1, 1 + j]
        if status == 0:
            out[b, 0] = -np.inf
            out[b, 1] = -np.inf
            out[b, 3] = 0
            where[b] = 0.5 * (lo[b] + hi[b])
            continue
        centre = en._baumann_centre(q, lo[b], hi[b])
        where[b] = centre
        qc, centre_status = _enclose_q(
            centre, centre, 1, face[b, 0], coord, constv, nom, xbar, geom
        )
        upper = min(q[1, 0], en._mean_value(qc[1, 0], q, lo[b], hi[b], centre))
        out[b, 0] = upper if upper == upper else np.inf
        out[b, 1] = qc[0, 0] if qc[0, 0] == qc[0, 0] else -np.inf
        out[b, 3] = centre_status


# one build: bounds.Problem.evaluate runs a small batch on one thread
_evaluate_parallel = numba.njit(parallel=True, cache=True, error_model="numpy")(_evaluate_loop)


class QuantizationProblem(bb.Problem):
    """sup Q over a study's region and uncertainty (its delay box included), px^2/s.

    The box, faces and region are :class:`robustvt.analysis.bounds.Problem`'s (of the
    ``ratio`` kind: the same coordinates); only the enclosure is Q's, so
    :func:`robustvt.analysis.bounds.bound_supremum` brackets it as any supremum.
    """

    def __init__(self, space, alpha):
        super().__init__(space, alpha, "ratio")
        q = space.study.quantizer
        geom = np.array([*self.geom[:8], q.wheel_step, q.tilt_step])
        object.__setattr__(self, "geom", geom)
        object.__setattr__(self, "kind", "quantization")

    def _kernel(self, kernel, lo, hi, face, out, grad, where):
        # bounds.Problem.evaluate checks the boxes and calls this: Q's kernel, not the kind's
        _evaluate_parallel(
            lo, hi, face, self.coord, self.constv, self.nominal_vector(),
            np.asarray(self.space.xbar, dtype=float), self.geom, out, grad, where,
        )  # fmt: skip


def quantization_term(study, samples, delay=None) -> np.ndarray:
    """Q at sample points, in plain floating point (the enclosure's reference).

    ``samples`` are :class:`robustvt.study.space.Samples` of ``study`` (true
    image X, tilt, parameters); ``delay`` (n, 3) the delay dX of the
    controller's image (default 0). Returns shape (n,), px^2/s.
    """
    from robustvt.model.interaction import interaction

    nom = study.nominal.to_nominal()
    xbar = np.asarray(study.xbar, dtype=float)
    X = samples.X
    n = len(X)
    dX = np.zeros((n, 3)) if delay is None else np.asarray(delay, dtype=float)
    val = samples.values
    Xh = X + dX
    Xh[:, 2] = Xh[:, 2] * (1 + val["width_rel"]) + val["width_abs"]
    zero = np.zeros((n, 3))
    _, B, _ = interaction(X, samples.phi, 0.0 * samples.phi, zero, fx=val["fx"], fy=val["fy"],
                          W=val["W"], dy=val["dy"])  # fmt: skip
    B = B * (1 + val["dB_rel"]) + val["dB_abs"]
    B[:, :, 1] *= (nom.D / val["D"])[:, None]
    _, Bh, _ = interaction(Xh, samples.phi + val["tilt_bias"], 0.0 * samples.phi, zero,
                           fx=nom.fx, fy=nom.fy, W=nom.W, dy=nom.dy)  # fmt: skip
    G = np.einsum("nij,ni->nj", B, xbar - X)
    g = np.einsum("nij,ni->nj", Bh, xbar - Xh)
    wheel = np.array([[0.5, 1 / nom.D, 0.0], [0.5, -1 / nom.D, 0.0], [0.0, 0.0, 1.0]])
    Gc, gc = G @ wheel.T, g @ wheel.T
    steps = np.array([study.quantizer.wheel_step, study.quantizer.wheel_step,
                      study.quantizer.tilt_step])  # fmt: skip
    return (steps * np.maximum(0.0, np.abs(Gc - gc) - np.abs(gc))).sum(axis=1)


@dataclass(frozen=True)
class SampledSettings:
    """The budget of the sampled proof.

    Attributes
    ----------
    evaluations : int or None
        Boxes per supremum (C_M, C_N, Q; the rate proof 10 times as many).
    time_limit : float or None
        Seconds for the whole sampled proof (the delay box's at most half, the suprema
        sharing the rest; the per-step method's decision all of it); none by default.
    gap : float
        Target relative gap, default 0.02.
    band : float or None
        The per-step method's band b to prove (px): V(k + 1) < V(k) on every step from
        b <= |Xe| <= r_in. Default: :func:`trial_band` (from the values found).
    step_evaluations : int
        Most boxes of the per-step method's decision, default 3,000,000 (it stops as
        soon as it is decided); the time limit, if any, also applies.
    """

    evaluations: int | None = None
    time_limit: float | None = None
    gap: float = 0.02
    band: float | None = None
    step_evaluations: int = 3_000_000


def _not_covered(study, radius, why, alpha_min) -> SampledVerdict:
    return SampledVerdict(
        sampled_scope(study, radius, None), "not covered", "not covered", alpha_min,
        not_covering=tuple(why),
    )  # fmt: skip


def prove_sampled(study, alpha, settings: SampledSettings, *, seed=None, progress=None):
    """The sampled loop's band, proved (docs/model.md §12).

    Parameters
    ----------
    study : Study
        The study as given (its own latency d, quantizer, law (17)).
    alpha : array_like, shape (3,)
        Gains, 1/s.
    settings : SampledSettings
    seed : int, optional
        The rate bound's seed (default the study's).
    progress : callable, optional
        Called as progress(kind, lower, upper, boxes, boxes_left).

    Returns
    -------
    SampledVerdict
    """
    from robustvt.study.space import Space

    alpha = np.asarray(alpha, dtype=float)
    a_min = float(np.min(alpha))
    robot, q = study.robot, study.quantizer
    radius = inner_radius(Space(study))
    why = _not_covering(robot, q)
    if why:
        return _not_covered(study, radius, why, a_min)
    if per_step_covers(study):
        return prove_step(study, alpha, settings, radius, progress=progress)
    start = time.perf_counter()
    held = study.model_copy(
        update={"robot": robot.model_copy(update={"latency": robot.latency_max + 1})}
    )
    held._text = study.text
    boxes = settings.evaluations
    limit = settings.time_limit
    derived, info = with_latency(
        held, alpha, seed=seed, prove=True, time_limit=None if limit is None else 0.5 * limit,
        progress=progress, evaluations=None if boxes is None else 10 * boxes,
    )  # fmt: skip
    scope = sampled_scope(study, radius, info["box"])
    if info["box"] != "proved":
        return SampledVerdict(scope, "undecided", "box not proved", a_min, rate=tuple(info["rate"]))
    if limit is not None:  # the three suprema share what the box's proof left
        left = max(limit - (time.perf_counter() - start), 1e-3)
        settings = replace(settings, time_limit=left)
    found = _suprema(Space(derived), alpha, settings, progress)
    upper = {k: bb.finite_or_none(b.upper) for k, b in found.items()}
    verdict = SampledVerdict(
        scope,
        "undecided",
        None,
        a_min,
        C_M_upper=upper["ratio"],
        C_N_upper=upper["c_norm"],
        Q_upper=upper["quantization"],
        rate=tuple(info["rate"]),
        delay_bound=tuple(info["delay_bound"]),
        boxes=int(sum(b.boxes for b in found.values())),
        seconds=time.perf_counter() - start,
        C_M_found=bb.finite_or_none(found["ratio"].lower),
        C_N_found=bb.finite_or_none(found["c_norm"].lower),
        Q_found=bb.finite_or_none(found["quantization"].lower),
    )
    if verdict.inside:
        return _with(verdict, "proved", None)
    return _with(verdict, "undecided", _undecided(verdict))


def _not_covering(robot, q) -> list[str]:
    """What of the robot and its quantizer the sampled proof does not cover."""
    why = []
    why += ["deadband"] if any(x > 0 for x in robot.deadband) else []
    why += ["dropout"] if robot.dropout > 0 else []
    why += ["saturation"] if q.wheel_max is not None or q.tilt_range is not None else []
    why += ["no law"] if not q.law else []
    return why


def _suprema(space, alpha, settings: SampledSettings, progress) -> dict:
    """The SupremumBound of C_M's ratio, |c| and Q over the space, by kind, the time limit
    (if any) shared: each supremum what is left over the number of those still to run."""
    limit = np.inf if settings.time_limit is None else float(settings.time_limit)
    deadline, found = time.perf_counter() + limit, {}
    problems = (
        ("ratio", bb.Problem(space, alpha, "ratio")),
        ("c_norm", bb.Problem(space, alpha, "c_norm")),
        ("quantization", QuantizationProblem(space, alpha)),
    )
    for i, (kind, problem) in enumerate(problems):
        tick = None if progress is None else (lambda *a, k=kind: progress(f"sampled {k}", *a))
        share = max(deadline - time.perf_counter(), 1e-3) / (len(problems) - i)
        found[kind] = bb.bound_supremum(
            problem,
            time_limit=share,  # inf without a limit: the deadline is then inf
            gap=settings.gap,
            evaluations=settings.evaluations,
            progress=tick,
        )
    return found


def _undecided(verdict: SampledVerdict) -> SampledReason:
    """Why a band was not proved inside the invariant ball (a key of
    :data:`robustvt.results.SAMPLED_REASONS`)."""
    reach = verdict.band_reach
    r = verdict.scope.invariant_radius
    if reach is not None and r is not None and reach >= r:
        return "band beyond reach"
    if verdict.band is None:
        return "not above"
    return "outside ball"


def _with(verdict: SampledVerdict, status: str, reason: SampledReason | None) -> SampledVerdict:
    return replace(verdict, status=status, reason=reason)


# --- the per-step bound: the sample's own image, the chatter absorbed (docs/model.md §12) ---

#: The vertices of the law's box of command errors: channel j off (0) or at its full step.
_VERTICES = np.array(
    [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [1, 0, 1], [0, 1, 1], [1, 1, 1]],
    dtype=float,
)
_PATTERNS = np.array([[a, b, c] for a in (1, -1) for b in (1, -1) for c in (1, -1)], dtype=float)


@dataclass(frozen=True)
class StepBound:
    """The per-step bound H at sample states, px^2/s (arrays of shape (n,)).

    V(k + 1) - V(k) <= T (ideal + chatter) + (T^2 / 2) r, with r the remainder
    of the image's motion within the period (docs/model.md §12).

    Attributes
    ----------
    ideal : ndarray
        -Xe' B u at the sample: the law's command, its model errors included.
    chatter : ndarray
        max over the command errors law (17) allows of -G' delta + (T / 2) |B (u + delta)|^2.
    """

    ideal: np.ndarray
    chatter: np.ndarray

    @property
    def total(self) -> np.ndarray:
        return self.ideal + self.chatter


def _channels(study, samples):
    """The true B (turn column by D^ / D, direct errors) at the true image, the controller's
    B^ at its own measurement, and the wheel map (rows r, l, t of (v, w, w_t))."""
    from robustvt.model.interaction import interaction

    nom = study.nominal.to_nominal()
    val = samples.values
    zero = np.zeros((len(samples.X), 3))
    _, B, _ = interaction(samples.X, samples.phi, 0.0 * samples.phi, zero, fx=val["fx"],
                          fy=val["fy"], W=val["W"], dy=val["dy"])  # fmt: skip
    B = B * (1 + val["dB_rel"]) + val["dB_abs"]
    B[:, :, 1] *= (nom.D / val["D"])[:, None]
    _, Bh, _ = interaction(samples.measured, samples.phi + val["tilt_bias"], 0.0 * samples.phi,
                           zero, fx=nom.fx, fy=nom.fy, W=nom.W, dy=nom.dy)  # fmt: skip
    wheel = np.array([[0.5, 1 / nom.D, 0.0], [0.5, -1 / nom.D, 0.0], [0.0, 0.0, 1.0]])
    return B, Bh, wheel


def step_bound(study, samples, alpha) -> StepBound:
    """The per-step bound H = ideal + chatter at sample states (float reference).

    For a static target and latency 0: at t_k the controller acts on the frame of t_k
    itself, so the law's command u = B^^-1 diag(alpha) Xe^ and law (17)'s channels
    g = B^' Xe^ are the sample's, and the command error delta (|delta_j| <= q_j,
    g_j delta_j >= 0) is held over the period. ``chatter`` is the largest over that box
    of -G' delta + (T / 2) |B (u + delta)|^2, a convex function of delta: its maximum
    is at one of the box's 8 vertices (channel j at 0 or at q_j sign(g_j); with g_j = 0
    both signs).

    Parameters
    ----------
    study : Study
    samples : Samples
        States (the true image X, tilt) and parameters of ``study``.
    alpha : array_like, shape (3,)
        Gains, 1/s.

    Returns
    -------
    StepBound
    """
    alpha = np.asarray(alpha, dtype=float)
    B, Bh, wheel = _channels(study, samples)
    T = study.nominal.T
    Xe = np.asarray(study.xbar, dtype=float) - samples.X
    Xeh = np.asarray(study.xbar, dtype=float) - samples.measured
    u = np.linalg.solve(Bh, (alpha * Xeh)[..., None])[..., 0]
    Bu = np.einsum("nij,nj->ni", B, u)
    ideal = -np.einsum("ni,ni->n", Xe, Bu)
    b = np.einsum("nij,kj->nki", B, wheel)  # b[n, j]: the true channel j's column
    G = np.einsum("nki,ni->nk", b, Xe)
    g = np.einsum("nij,ni->nj", Bh, Xeh) @ wheel.T
    q = study.quantizer
    steps = np.array([q.wheel_step, q.wheel_step, q.tilt_step])
    chatter = np.full(len(Xe), -np.inf)
    for sign in _PATTERNS:  # the law's signs; a channel with g_j = 0 takes both
        allowed = np.all((g == 0) | (np.sign(g) == sign), axis=1)
        for on in _VERTICES:
            delta = on * steps * sign
            moved = Bu + np.einsum("nki,k->ni", b, delta)
            value = -(G * delta).sum(axis=1) + 0.5 * T * (moved * moved).sum(axis=1)
            chatter = np.where(allowed, np.maximum(chatter, value), chatter)
    return StepBound(ideal, chatter)


# --- its enclosure: one supremum of the whole per-step bound over an annulus -------------

#: The 27 command errors whose maximum the chatter is: digit j of v in base 3 is channel j's
#: error in steps (-1, 0, +1); which of them the law allows on a box, its g decides.
_ERRORS = np.array([[v // 3**j % 3 - 1 for j in range(3)] for v in range(27)], dtype=float)


@iv.jit
def _channel(col, j, half, per_d, m):
    """Channel j's column (rows i) of a B in the nominal wheel map: (1/2, +-1/D^, 0), (0, 0, 1)."""
    out = [col[0]]
    out.pop()
    for i in range(3):
        if j == 2:
            out.append(col[3 * i + 2])
        else:
            turn = iv.mul(col[3 * i + 1], per_d)
            v = iv.mul(half, col[3 * i])
            out.append(iv.add(v, turn) if j == 0 else iv.sub(v, turn))
    return out


@iv.jit
def _enclose_h(zlo, zhi, m, face_n, coord, constv, alpha, nom, xbar, geom):
    """H = ideal + the chatter's 27 vertex values on the box, which the law allows, the status.

    ``geom`` = (r_in^2, box lower corner (3), upper corner (3), sigma_min, q_wheel,
    q_tilt, the annulus' inner radius^2, T).
    """
    S = en
    params = S._true_parameters(nom, zlo, zhi, coord, constv, m)
    phi, theta, V, rho, n, X = S._true_state(face_n, xbar, zlo, zhi, coord, constv, m)
    dX, xm, ym, dm = S._measurement(X, False, zlo, zhi, coord, constv, m)
    phi_h = iv.add(phi, S._slot(S.TILT, zlo, zhi, coord, constv, m))
    fxn, fyn = iv.const(nom[0], m), iv.const(nom[1], m)
    Wn, dyn = iv.const(nom[2], m), iv.const(nom[3], m)
    # the annulus: the ball r_in (geom[0]) and the box, |Xe|^2 >= b^2, d^ > 0, the guard
    status = S._region(rho, n, X, geom)
    r2 = iv.mul(iv.sqr(rho), iv.add(iv.add(iv.sqr(n[0]), iv.sqr(n[1])), iv.sqr(n[2])))
    status = min(status, S._status(r2[0, 0], r2[1, 0], geom[10], geom[10]))
    status = min(status, S._status(dm[0, 0], dm[1, 0], 0.0, 5e-324))
    Yh = iv.add(ym, iv.div(iv.mul(iv.mul(dm, fyn), dyn), iv.mul(fxn, Wn)))
    sig = iv.sub(iv.cos(phi_h), iv.div(iv.mul(Yh, iv.sin(phi_h)), fyn))
    status = min(status, S._sigma_status(sig, geom[7]))
    a, _, b = S._true_drift(X, phi, theta, V, params, zlo, zhi, coord, constv, m)
    Bt = S._true_input(b, params[4], nom[4], zlo, zhi, coord, constv, m)
    zero = iv.const(0.0, m)
    Ah1, Ah2, h, _, _ = S._entries(xm, ym, dm, phi_h, zero, zero, zero, zero, fxn, fyn, Wn, dyn)
    E = S._mismatch(h, Bt, dm, sig, Wn, fyn)
    Xe = (iv.mul(rho, n[0]), iv.mul(rho, n[1]), iv.mul(rho, n[2]))
    Xh = (iv.sub(Xe[0], dX[0]), iv.sub(Xe[1], dX[1]), iv.sub(Xe[2], dX[2]))
    ideal = _ideal(a, (Ah1, Ah2, Ah1), E, alpha, rho, n, Xe, dX, m)
    # B u = (I - E) diag(alpha) Xe^ (a static target: A = A^ = 0, C = C^ = 0)
    Bu = [ideal]
    Bu.pop()
    for i in range(3):
        r = iv.mul(iv.const(alpha[i], m), Xh[i])
        for j in range(3):
            r = iv.sub(r, iv.mul(E[3 * i + j], iv.mul(iv.const(alpha[j], m), Xh[j])))
        Bu.append(r)
    values, allowed, moves = _vertices(ideal, Bu, Bt, h, Xe, Xh, nom, geom, m)
    if geom[15] > 0.0:  # the state's motion within the period (off: H alone, for its checks)
        rem = iv.const(_remainder(X, phi, params, h, dm, sig, Xh, alpha, nom, xbar, geom), m)
        for v in range(27):
            values[v] = iv.add(values[v], rem)
    return (values, allowed, moves), status


@iv.jit
def _flat(a, m):
    """a's range alone (no gradient), as an interval of m columns."""
    r = np.zeros((2, m))
    r[0, 0], r[1, 0] = a[0, 0], a[1, 0]
    return r


@iv.jit
def _span(lo, hi, m):
    r = np.zeros((2, m))
    r[0, 0], r[1, 0] = lo, hi
    return r


@iv.jit
def _magnitude(a):
    return max(abs(a[0, 0]), abs(a[1, 0]))


@iv.jit
def _remainder(X, phi, params, h, dm, sig, Xh, alpha, nom, xbar, geom):
    """(T / 2) [2 R T J + T^2 J^2 + |Xe| J] over the period that starts on the box, px^2/s.

    The state's motion within the period: the command u~ = u + delta is held, the
    states lie in K = the box + T [-R', R'] (first exit: inf where B u~ leaves
    [-R', R'] somewhere on K), R = |R'|, J bounds |X''| = |(dB/dt) u~| on K (the
    derivatives of B's entries in x, y, d_x, phi as the enclosure's gradient) and |Xe|
    the largest on K (docs/model.md §12). ``geom[12:15]`` = R'.
    """
    T, m = geom[11], 5
    fyn, Wn = iv.const(nom[1], 1), iv.const(nom[2], 1)
    hf = [_flat(h[k], 1) for k in range(9)]
    adj = (
        iv.sub(iv.mul(hf[4], hf[8]), iv.mul(hf[5], hf[7])),
        iv.sub(iv.mul(hf[2], hf[7]), iv.mul(hf[1], hf[8])),
        iv.sub(iv.mul(hf[1], hf[5]), iv.mul(hf[2], hf[4])),
        iv.sub(iv.mul(hf[5], hf[6]), iv.mul(hf[3], hf[8])),
        iv.sub(iv.mul(hf[0], hf[8]), iv.mul(hf[2], hf[6])),
        iv.sub(iv.mul(hf[2], hf[3]), iv.mul(hf[0], hf[5])),
        iv.sub(iv.mul(hf[3], hf[7]), iv.mul(hf[4], hf[6])),
        iv.sub(iv.mul(hf[1], hf[6]), iv.mul(hf[0], hf[7])),
        iv.sub(iv.mul(hf[0], hf[4]), iv.mul(hf[1], hf[3])),
    )
    d1, s1 = _flat(dm, 1), _flat(sig, 1)
    inv_det = iv.recip(iv.neg(iv.mul(iv.div(iv.sqr(d1), iv.mul(Wn, fyn)), iv.sqr(iv.mul(fyn, s1)))))
    w = [iv.mul(iv.const(alpha[k], 1), _flat(Xh[k], 1)) for k in range(3)]
    qw, qt = geom[8], geom[9]
    err = (qw, 2.0 * qw / nom[4], qt)  # (v, w, w_t) of two wheels' and the tilt's errors
    ut = []
    for j in range(3):  # u~ = B^^-1 w + delta
        uj = iv.mul(iv.add(iv.add(iv.mul(adj[3 * j], w[0]), iv.mul(adj[3 * j + 1], w[1])),
                           iv.mul(adj[3 * j + 2], w[2])), inv_det)  # fmt: skip
        ut.append(_flat(iv.add(uj, _span(-err[j], err[j], 1)), m))
    # K: the box's states and tilt, widened by what a period can move them
    Ks = [iv.add(_flat(X[i], 1), _span(-T * geom[12 + i], T * geom[12 + i], 1)) for i in range(3)]
    tilt = T * _magnitude(ut[2])
    Kphi = iv.add(_flat(phi, 1), _span(-tilt, tilt, 1))
    xs = [iv.var(Ks[i][0, 0], Ks[i][1, 0], i, m) for i in range(3)]
    pk = iv.var(Kphi[0, 0], Kphi[1, 0], 3, m)
    z = iv.const(0.0, m)
    fx, fy = _flat(params[0], m), _flat(params[1], m)
    W, dy = _flat(params[2], m), _flat(params[3], m)
    _, _, b, _, _ = en._entries(xs[0], xs[1], xs[2], pk, z, z, z, z, fx, fy, W, dy)
    turn = _flat(iv.div(iv.const(nom[4], 1), _flat(params[4], 1)), m)
    B = [iv.mul(b[k], turn) if k % 3 == 1 else b[k] for k in range(9)]
    rate = []
    for i in range(3):  # X' = B u~ on K, inside [-R', R'] or no bound
        r = iv.add(iv.add(iv.mul(B[3 * i], ut[0]), iv.mul(B[3 * i + 1], ut[1])),
                   iv.mul(B[3 * i + 2], ut[2]))  # fmt: skip
        if not (r[1, 0] < geom[12 + i] and r[0, 0] > -geom[12 + i]):
            return np.inf
        rate.append(_flat(r, 1))
    J2, R2, E2 = 0.0, 0.0, 0.0
    for i in range(3):  # X''_i = sum_c (sum_l dB_ic/dX_l X'_l + dB_ic/dphi u~_t) u~_c
        acc = iv.const(0.0, 1)
        for c in range(3):
            e = B[3 * i + c]
            d = iv.mul(_span(e[0, 4], e[1, 4], 1), _flat(ut[2], 1))
            for l in range(3):
                d = iv.add(d, iv.mul(_span(e[0, 1 + l], e[1, 1 + l], 1), rate[l]))
            acc = iv.add(acc, iv.mul(d, _flat(ut[c], 1)))
        J2 = iv._up_u(J2 + iv._up_u(_magnitude(acc) ** 2))
        R2 = iv._up_u(R2 + iv._up_u(geom[12 + i] ** 2))
        E2 = iv._up_u(E2 + iv._up_u(_magnitude(iv.sub(iv.const(xbar[i], 1), Ks[i])) ** 2))
    J, R, Xe = iv._up_u(np.sqrt(J2)), iv._up_u(np.sqrt(R2)), iv._up_u(np.sqrt(E2))
    inner = iv._up_u(iv._up_u(2.0 * R * T * J) + iv._up_u(T * T * J * J))
    return iv._up_u(0.5 * T * iv._up_u(inner + iv._up_u(Xe * J)))


@iv.jit
def _ideal(a, ah, E, alpha, rho, n, Xe, dX, m):
    """-Xe' B u = rho^2 n' (M - diag(alpha)) n + Xe' (I - E) diag(alpha) dX (docs/model.md §5)."""
    M = _excess_matrix(a, ah, E, alpha, m)
    sq = (iv.sqr(n[0]), iv.sqr(n[1]), iv.sqr(n[2]))
    q = iv.add(iv.add(iv.mul(M[0], sq[0]), iv.mul(M[4], sq[1])), iv.mul(M[8], sq[2]))
    for i in range(3):
        for j in range(i + 1, 3):
            q = iv.add(q, iv.mul(iv.add(M[3 * i + j], M[3 * j + i]), iv.mul(n[i], n[j])))
    value = iv.mul(iv.sqr(rho), q)
    if iv.is_zero(dX[0]) and iv.is_zero(dX[1]) and iv.is_zero(dX[2]):
        return value
    for i in range(3):  # the width's measurement error: ((I - E) diag(alpha) dX)_i
        c = iv.mul(iv.const(alpha[i], m), dX[i])
        for j in range(3):
            c = iv.sub(c, iv.mul(E[3 * i + j], iv.mul(iv.const(alpha[j], m), dX[j])))
        value = iv.add(value, iv.mul(Xe[i], c))
    return value


@iv.jit
def _excess_matrix(a, ah, E, alpha, m):
    """M - diag(alpha), the excess's matrix."""
    return en._loop_matrix(3, a, ah, E, alpha, m)


@iv.jit
def _vertices(ideal, Bu, Bt, h, Xe, Xh, nom, geom, m):
    """ideal - G' delta + (T / 2) |B u + B delta|^2 at the 27 errors, and which the law allows."""
    half, per_d = iv.const(0.5, m), iv.recip(iv.const(nom[4], m))
    cols = _channel(Bt, 0, half, per_d, m)  # channel j's row i at 3 j + i
    cols += _channel(Bt, 1, half, per_d, m)
    cols += _channel(Bt, 2, half, per_d, m)
    allowed_up = np.zeros(3, dtype=np.bool_)
    allowed_down = np.zeros(3, dtype=np.bool_)
    # the coordinates along which the allowed vertices change (a g_j that changes sign on
    # the box depends on them): H is not monotone along them whatever the vertices' gradients
    moves = np.zeros(m - 1, dtype=np.bool_)
    G = [ideal, ideal, ideal]
    for j in range(3):
        hj = _channel(h, j, half, per_d, m)
        G[j] = iv.add(iv.add(iv.mul(cols[3 * j], Xe[0]), iv.mul(cols[3 * j + 1], Xe[1])),
                      iv.mul(cols[3 * j + 2], Xe[2]))  # fmt: skip
        gj = iv.add(iv.add(iv.mul(hj[0], Xh[0]), iv.mul(hj[1], Xh[1])), iv.mul(hj[2], Xh[2]))
        # law (17) leaves g_j delta_j >= 0: +q_j possible where g_j >= 0 somewhere, -q_j where <= 0
        allowed_up[j] = gj[1, 0] >= 0.0
        allowed_down[j] = gj[0, 0] <= 0.0
        if allowed_up[j] and allowed_down[j]:  # the law's box changes within the box
            for k in range(m - 1):
                moves[k] = moves[k] or gj[0, 1 + k] != 0.0 or gj[1, 1 + k] != 0.0
    steps = (geom[8], geom[8], geom[9])
    half_t = iv.const(0.5 * geom[11], m)
    values = [ideal]
    values.pop()
    allowed = np.zeros(27, dtype=np.bool_)
    for v in range(27):
        ok = True
        f = ideal
        moved = [Bu[0], Bu[1], Bu[2]]
        for j in range(3):
            k = v // 3**j % 3 - 1
            if k == 0:
                continue
            ok = ok and (allowed_up[j] if k > 0 else allowed_down[j])
            d = iv.const(k * steps[j], m)
            f = iv.sub(f, iv.mul(d, G[j]))
            for i in range(3):
                moved[i] = iv.add(moved[i], iv.mul(cols[3 * j + i], d))
        norm2 = iv.add(iv.add(iv.sqr(moved[0]), iv.sqr(moved[1])), iv.sqr(moved[2]))
        values.append(iv.add(f, iv.mul(half_t, norm2)))
        allowed[v] = ok
    return values, allowed, moves


def _evaluate_h_loop(lo, hi, face, coord, constv, alpha, nom, xbar, geom, out, grad, where):
    """As :func:`robustvt.analysis.bounds._evaluate_loop`, for H: the largest of the
    allowed vertices' bounds, each the tighter of its enclosure and its mean-value form."""
    d = lo.shape[1]
    for b in numba.prange(lo.shape[0]):
        (fs, allowed, moves), status = _enclose_h(lo[b], hi[b], d + 1, face[b, 0], coord, constv,
                                                  alpha, nom, xbar, geom)  # fmt: skip
        out[b, 2] = status
        top = -1
        for v in range(27):
            if allowed[v] and (top < 0 or fs[v][1, 0] > fs[top][1, 0]):
                top = v
        for j in range(d):  # the hull of the allowed vertices' gradients (Clarke's)
            grad[b, 0, j] = np.inf
            grad[b, 1, j] = -np.inf
            for v in range(27):
                if allowed[v]:
                    grad[b, 0, j] = min(grad[b, 0, j], fs[v][0, 1 + j])
                    grad[b, 1, j] = max(grad[b, 1, j], fs[v][1, 1 + j])
            if moves[j]:  # no monotone collapse along it: bounds.Search collapses only where
                # the gradient's enclosure excludes 0 (its size still guides the split)
                grad[b, 0, j] = min(grad[b, 0, j], 0.0)
                grad[b, 1, j] = max(grad[b, 1, j], 0.0)
        if status == 0:
            out[b, 0] = -np.inf
            out[b, 1] = -np.inf
            out[b, 3] = 0
            where[b] = 0.5 * (lo[b] + hi[b])
            continue
        centre = en._baumann_centre(fs[top], lo[b], hi[b])
        where[b] = centre
        (fc, allowed_c, _), centre_status = _enclose_h(centre, centre, 1, face[b, 0], coord,
                                                       constv, alpha, nom, xbar, geom)  # fmt: skip
        upper = -np.inf
        lower = -np.inf
        for v in range(27):
            if allowed[v]:
                u = min(fs[v][1, 0], en._mean_value(fc[v][1, 0], fs[v], lo[b], hi[b], centre))
                upper = max(upper, u if u == u else np.inf)
            if allowed_c[v]:
                lower = max(lower, fc[v][0, 0] if fc[v][0, 0] == fc[v][0, 0] else -np.inf)
        out[b, 0] = upper
        out[b, 1] = lower
        out[b, 3] = centre_status


_evaluate_h_parallel = numba.njit(parallel=True, cache=True, error_model="numpy")(_evaluate_h_loop)


#: The trial bound R' of |X_i'| within a period (px/s): a box where B u~ leaves it has no
#: bound (the first-exit argument needs it strictly inside).
PERIOD_RATE = (40.0, 20.0, 10.0)


class StepProblem(bb.Problem):
    """sup H over the annulus ``inner`` <= |Xe| <= ``outer`` of a study's region, px^2/s.

    The per-step bound H of :func:`step_bound`, enclosed (outward-rounded) over boxes of
    :class:`robustvt.analysis.bounds.Problem`'s coordinates (of the ``ratio`` kind), so
    that :func:`robustvt.analysis.bounds.bound_supremum` brackets it, or decides it
    against a threshold. For a static target, latency 0.
    """

    def __init__(self, space, alpha, inner, outer, rate=PERIOD_RATE, remainder=True):
        super().__init__(space, alpha, "ratio")
        direct = [en.DBR + k for k in range(9)] + [en.DBA + k for k in range(9)]
        if "theta" in self.names or any(self.coord[k] >= 0 or self.constv[k] != 0 for k in direct):
            raise InputError(
                "target: the per-step bound covers a static target (no velocity estimate) and "
                "no direct errors of B (dB)"
            )
        q = space.study.quantizer
        ball, annulus = np.nextafter(outer**2, np.inf), iv_down(inner**2)
        geom = np.array([ball, *self.geom[1:8], q.wheel_step, q.tilt_step, annulus,
                         space.nominal.T, *rate, 1.0 if remainder else 0.0])  # fmt: skip
        object.__setattr__(self, "geom", geom)
        object.__setattr__(self, "kind", "step")
        # rho = |Xe|_inf: |Xe| in [inner, outer] puts it in [inner / sqrt(3), outer]
        j = self.names.index("rho")
        lower, upper = self.lower.copy(), self.upper.copy()
        lower[j] = iv_down(inner / np.sqrt(3.0)) if inner > 0 else 0.0
        upper[j] = min(upper[j], outer)
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)

    def _kernel(self, kernel, lo, hi, face, out, grad, where):
        _evaluate_h_parallel(
            lo, hi, face, self.coord, self.constv, self.alpha, self.nominal_vector(),
            np.asarray(self.space.xbar, dtype=float), self.geom, out, grad, where,
        )  # fmt: skip


def warm(study, alpha) -> None:
    """Load the kernel the study's sampled proof calls (the per-step bound's or Q's),
    compiling it if not cached: one small batch, as :func:`robustvt.analysis.bounds.warm`."""
    from robustvt.study.space import Space

    space = Space(study)
    if per_step_covers(study):
        radius = inner_radius(space)
        problem: bb.Problem = StepProblem(space, alpha, 0.5 * radius, radius)
    else:
        problem = QuantizationProblem(bb.warm_space(space), alpha)
    problem.evaluate(*problem.initial_boxes())


def iv_down(x: float) -> float:
    """The float below x (a lower end rounded outward)."""
    return float(np.nextafter(x, -np.inf))


# --- the per-step method's proof ---------------------------------------------------------


def per_step_covers(study) -> bool:
    """Whether the per-step method applies: a static target (no velocity estimate),
    latency 0 and no direct errors of B; else the per-instant method of the delay box."""
    u = study.uncertainty.intervals()
    moving = study.target.motion != "static" or "velocity" in u or "heading_bias" in u
    return not moving and study.robot.latency_max == 0 and "dB" not in u


def trial_band(study, alpha, radius: float, samples: int = 20_000) -> float | None:
    """The band the per-step method tries to prove, px: most of the way from the band
    the values found give (the least radius from which every sample's H stays below 0 up
    to r_in, a lower bound of the method's reach) to r_in (85% of the way). None if the values found
    already reach 0 at r_in."""
    from robustvt.study.space import Space, child_seed

    drawn = Space(study).draw(samples, child_seed(study.seed, 26, 1))
    Xe = np.asarray(study.xbar, dtype=float) - drawn.X
    direction = Xe / np.linalg.norm(Xe, axis=1, keepdims=True)
    found = None
    for r in np.linspace(radius, 0.0, 31)[:-1]:
        moved = replace(drawn, X=np.asarray(study.xbar, dtype=float) - r * direction)
        if np.max(step_bound(study, moved, alpha).total) >= 0.0:
            break
        found = r
    if found is None:
        return None
    return float(found + 0.85 * (radius - found))


def prove_step(study, alpha, settings: SampledSettings, radius, *, progress=None):
    """The per-step method (docs/model.md §12): sup (H + remainder) < 0 over the annulus
    b <= |Xe| <= r_in, decided by branch and bound against 0.

    Returns a :class:`robustvt.results.SampledVerdict` of method 'per-step': 'proved'
    with ``step_band`` b where the supremum's upper bound is below 0.
    """
    from robustvt.study.space import Space

    a_min = float(np.min(alpha))
    scope = sampled_scope(study, radius, "per step")
    start = time.perf_counter()
    band = settings.band if settings.band is not None else trial_band(study, alpha, radius)
    if band is None or not 0 < band < radius:
        return SampledVerdict(scope, "undecided", "band beyond reach", a_min, method="per-step",
                              step_band=band)  # fmt: skip
    problem = StepProblem(Space(study), alpha, band, radius)
    tick = None if progress is None else (lambda *a: progress("sampled per-step", *a))
    found = bb.bound_supremum(
        problem, time_limit=np.inf if settings.time_limit is None else settings.time_limit,
        gap=1e-12, evaluations=settings.step_evaluations, target=0.0, progress=tick,
    )  # fmt: skip
    upper = bb.finite_or_none(found.upper)
    proved = bool(found.below_target) and upper is not None and upper < 0.0
    return SampledVerdict(
        scope, "proved" if proved else "undecided", None if proved else "not below",
        a_min, boxes=int(found.boxes), seconds=time.perf_counter() - start, method="per-step",
        step_band=band, step_upper=upper, step_found=bb.finite_or_none(found.lower),
        rate=tuple(PERIOD_RATE),
    )  # fmt: skip
